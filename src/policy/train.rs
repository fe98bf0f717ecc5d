//! Training of one variant: behaviour cloning (the motion head on the base's speed label,
//! MSE, over the drivers' frames and the expert's demonstrations; the residual head on the
//! cell nearest the driver's own action around the base it drives with, label-smoothed
//! cross-entropy), then GRPO on the residual decoder only. A checkpoint
//! (weights, optimizer moments, state) is written after every BC epoch and every
//! `eval_every` GRPO steps, so `--resume` continues exactly where a run stopped.

use super::context::{Condition, Ctx};
use super::data::Frames;
use super::error::PolicyError;
use super::evaluate::{self, HeldOut};
use super::grpo;
use super::network::{log_softmax, PolicyNet};
use super::params::Variant;
use super::residual::{DriverTarget, CELLS};
use crate::encoders::optim::AdamW;
use crate::encoders::params::TrainConfig;
use crate::instructions::Style;
use crate::rng::Rng;
use candle_core::{Tensor, D};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

pub const MODEL: &str = "model.safetensors";
pub const BC_MODEL: &str = "bc.safetensors";
const CHECKPOINT: &str = "checkpoint.safetensors";
const OPTIMIZER: &str = "optimizer.safetensors";
/// The base's optimizer in behaviour cloning (its own, so that the residual's gradients do
/// not reach the base through the global gradient-norm clipping).
pub const BASE_OPTIMIZER: &str = "optimizer-base.safetensors";
const STATE: &str = "state.json";
/// Held-out frames evaluated per measurement.
pub const HELDOUT_FRAMES: usize = 1500;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BcEpoch {
    pub epoch: usize,
    pub motion_loss: f64,
    pub residual_loss: f64,
    pub heldout: HeldOut,
    pub seconds: f64,
    pub steps_per_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GrpoChunk {
    /// GRPO steps done at the end of this chunk.
    pub step: usize,
    pub mean_reward: f64,
    pub kl: f64,
    pub clip_fraction: f64,
    pub heldout: HeldOut,
    pub seconds: f64,
    pub steps_per_s: f64,
}

/// What a variant's training did, in order (also the state of an interrupted run).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct History {
    pub bc: Vec<BcEpoch>,
    pub grpo: Vec<GrpoChunk>,
}

impl History {
    pub fn done(&self, ctx: &Ctx, v: Variant) -> bool {
        let steps = ctx.cfg.grpo.steps;
        self.bc.len() == ctx.cfg.bc.epochs && (!v.grpo() || steps == 0 || self.grpo.last().is_some_and(|c| c.step == steps))
    }
}

pub(super) fn adamw(lr: f64, wd: f64) -> TrainConfig {
    TrainConfig { lr, weight_decay: wd, warmup_steps: 0, schedule: crate::encoders::params::Schedule::Constant, ..TrainConfig::default() }
}

fn save_state(dir: &Path, h: &History) -> Result<(), PolicyError> {
    Ok(crate::files::write_atomic(&dir.join(STATE), &serde_json::to_vec_pretty(h).expect("the history serializes"))?)
}

/// Trains variant `v` in `dir` for at most `budget` more checkpoints; returns the history
/// (complete when [`History::done`]).
pub fn run(
    ctx: &Ctx,
    v: Variant,
    net: &PolicyNet,
    dir: &Path,
    resume: bool,
    budget: &mut Option<usize>,
    progress: &indicatif::ProgressBar,
) -> Result<History, PolicyError> {
    let mut h = History::default();
    if resume && dir.join(STATE).is_file() {
        let text = std::fs::read_to_string(dir.join(STATE)).map_err(crate::error::io_at(&dir.join(STATE)))?;
        h = serde_json::from_str(&text).map_err(|e| PolicyError::NotAPolicy { path: dir.join(STATE), reason: e.to_string() })?;
        net.weights.load(&dir.join(CHECKPOINT))?;
    }
    let run = Run { ctx, v, net, dir, heldout: evaluate::subsample(&ctx.heldout, HELDOUT_FRAMES) };
    if h.bc.len() < ctx.cfg.bc.epochs {
        run.behaviour_cloning(&mut h, budget, progress)?;
    }
    if h.bc.len() < ctx.cfg.bc.epochs || !v.grpo() {
        return Ok(h);
    }
    run.grpo(&mut h, budget, progress)?;
    Ok(h)
}

/// Takes one checkpoint from the budget (None: unlimited); false when it is spent.
fn spend(b: &mut Option<usize>) -> bool {
    match b {
        Some(0) => false,
        Some(n) => {
            *n -= 1;
            true
        }
        None => true,
    }
}

/// One variant's training in its folder, evaluated on a subsample of the held-out frames.
struct Run<'a> {
    ctx: &'a Ctx<'a>,
    v: Variant,
    net: &'a PolicyNet,
    dir: &'a Path,
    heldout: Vec<usize>,
}

impl Run<'_> {
    /// Behaviour-cloning epochs, a checkpoint after each, until done or the budget is spent.
    fn behaviour_cloning(&self, h: &mut History, budget: &mut Option<usize>, progress: &indicatif::ProgressBar) -> Result<(), PolicyError> {
        let Run { ctx, v, net, dir, .. } = *self;
        let heldout = &self.heldout;
        let cfg = ctx.cfg;
        let base_vars: Vec<_> = net.weights.trainable(None).into_iter().filter(|(n, _)| n.starts_with("base.")).collect();
        let mut opt_base = AdamW::new(base_vars, &adamw(cfg.bc.lr, cfg.bc.weight_decay))?;
        let mut opt = AdamW::new(net.weights.trainable(Some("base.")), &adamw(cfg.bc.lr, cfg.bc.weight_decay))?;
        let per_epoch = ctx.train.len().div_ceil(cfg.bc.batch_size);
        if !h.bc.is_empty() {
            opt.load(&dir.join(OPTIMIZER), h.bc.len() * per_epoch)?;
            opt_base.load(&dir.join(BASE_OPTIMIZER), h.bc.len() * per_epoch)?;
        }
        while h.bc.len() < cfg.bc.epochs && spend(budget) {
            let epoch = h.bc.len();
            let started = Instant::now();
            let mut order: Vec<usize> = (0..ctx.train.len()).collect();
            // The same batches for every variant: their bases are cloned alike.
            let mut rng = Rng::stream(cfg.seed, &[Rng::label("policy-bc"), epoch as u64]);
            rng.shuffle(&mut order);
            // The demonstrations, shuffled, one batch beside each batch of driver frames.
            let mut demos = ctx.demos.clone();
            rng.shuffle(&mut demos);
            let mut demo_batches = demos.chunks(cfg.bc.batch_size.max(1)).cycle();
            let (mut lm, mut lr_, mut n) = (0.0, 0.0, 0usize);
            for chunk in order.chunks(cfg.bc.batch_size) {
                let idx: Vec<usize> = chunk.iter().map(|&k| ctx.train[k]).collect();
                let demo = demo_batches.next().unwrap_or(&[]);
                let (m, r) = bc_step(ctx, v, net, &idx, demo, [&mut opt_base, &mut opt])?;
                lm += m * idx.len() as f64;
                lr_ += r * idx.len() as f64;
                n += idx.len();
                progress.inc(1);
                progress.set_message(format!("{} BC epoch {}/{} loss {:.3}", v.as_str(), epoch + 1, cfg.bc.epochs, m + r));
            }
            let seconds = started.elapsed().as_secs_f64();
            let ho = evaluate::heldout(ctx, v, net, heldout, 0)?;
            h.bc.push(BcEpoch {
                epoch: epoch + 1,
                motion_loss: lm / n.max(1) as f64,
                residual_loss: lr_ / n.max(1) as f64,
                heldout: ho,
                seconds,
                steps_per_s: per_epoch as f64 / seconds,
            });
            net.weights.save(&dir.join(CHECKPOINT))?;
            opt.save(&dir.join(OPTIMIZER))?;
            opt_base.save(&dir.join(BASE_OPTIMIZER))?;
            if h.bc.len() == cfg.bc.epochs {
                net.weights.save(&dir.join(BC_MODEL))?;
            }
            save_state(dir, h)?;
        }
        Ok(())
    }

    /// GRPO on the residual decoder, against the behaviour-cloned reference: chunks of
    /// `eval_every` steps, a checkpoint after each, until done or the budget is spent.
    fn grpo(&self, h: &mut History, budget: &mut Option<usize>, progress: &indicatif::ProgressBar) -> Result<(), PolicyError> {
        let Run { ctx, v, net, dir, .. } = *self;
        let heldout = &self.heldout;
        let cfg = ctx.cfg;
        let reference = PolicyNet::new(crate::policy::data::N_STATE, net.has_image(), cfg.hidden, net.cond_dim, cfg.seed, &ctx.device)?;
        reference.weights.load(&dir.join(BC_MODEL))?;
        let reference = reference.residual.frozen_copy()?;
        let g = &cfg.grpo;
        let mut opt = AdamW::new(net.weights.trainable(Some("base.")), &adamw(g.lr, g.weight_decay))?;
        let done = h.grpo.last().map_or(0, |c| c.step);
        if done > 0 {
            opt.load(&dir.join(OPTIMIZER), done * g.inner_epochs)?;
        }
        let mut step = done;
        while step < g.steps && spend(budget) {
            let started = Instant::now();
            let end = (step + g.eval_every).min(g.steps);
            let (mut rs, mut kl, mut clip, mut k) = (0.0, 0.0, 0.0, 0usize);
            while step < end {
                let s = grpo_step(ctx, v, net, &reference, step, &mut opt)?;
                rs += s.0;
                kl += s.1;
                clip += s.2;
                k += 1;
                step += 1;
                progress.inc(1);
                progress.set_message(format!("{} GRPO step {step}/{} reward {:.3}", v.as_str(), g.steps, s.0));
            }
            let seconds = started.elapsed().as_secs_f64();
            let ho = evaluate::heldout(ctx, v, net, heldout, step)?;
            let kf = k.max(1) as f64;
            h.grpo.push(GrpoChunk {
                step,
                mean_reward: rs / kf,
                kl: kl / kf,
                clip_fraction: clip / kf,
                heldout: ho,
                seconds,
                steps_per_s: kf / seconds,
            });
            net.weights.save(&dir.join(CHECKPOINT))?;
            opt.save(&dir.join(OPTIMIZER))?;
            save_state(dir, h)?;
        }
        Ok(())
    }
}

/// The scale of the base's steer correction in its loss.
const STEER_SCALE: f64 = 0.1;

/// The motion head's labels of frames `ix`: the base speed standardised with `speed_norm`,
/// and the steer correction (the expert's steer minus the pursuit steer) in units of
/// [`STEER_SCALE`], so both terms weigh alike.
pub(super) fn motion_target(f: &Frames, speed_norm: (f64, f64), ix: &[usize], device: &candle_core::Device) -> Result<Tensor, PolicyError> {
    let (m, s) = speed_norm;
    let y: Vec<f32> = ix.iter().flat_map(|&i| [((f.base_speed[i] - m) / s) as f32, ((f.expert[i][1] - f.pursuit[i]) / STEER_SCALE) as f32]).collect();
    Ok(Tensor::from_vec(y, (ix.len(), 2), device)?)
}

/// The motion loss: mean squared error of the motion head's outputs against
/// [`motion_target`]'s labels.
pub(super) fn motion_loss(predicted: &Tensor, y: &Tensor) -> Result<Tensor, PolicyError> {
    let scale = Tensor::from_vec(vec![1f32, (1.0 / STEER_SCALE) as f32], (1, 2), predicted.device())?;
    Ok((predicted.broadcast_mul(&scale)? - y)?.sqr()?.mean_all()?)
}

/// One behaviour-cloning step: the motion head on the base labels of the driver frames `idx`
/// and the demonstration frames `demo`; the residual head on the cell nearest each driver's
/// action around the base the network gives now (the base it drives with in closed loop).
fn bc_step(ctx: &Ctx, v: Variant, net: &PolicyNet, idx: &[usize], demo: &[usize], opts: [&mut AdamW; 2]) -> Result<(f64, f64), PolicyError> {
    let f = ctx.frames;
    let obs = ctx.obs(idx, ctx.cond_rows(v, &ctx.own_conditions(idx))?, ctx.cond_dim(v))?;
    let hidden = net.hidden(&obs)?;
    let base = ctx.decode_base(&net.motion(&hidden)?.detach(), idx)?;
    let labels: Vec<usize> = idx.iter().zip(&base).map(|(&i, &b)| ctx.target_cell(i, b, &ctx.driver_target(i))).collect();
    let mut predicted = net.motion(&hidden)?;
    let mut y = motion_target(f, ctx.speed_norm, idx, &ctx.device)?;
    if !demo.is_empty() {
        // No profile conditions the expert's frames (the motion head does not read it).
        let d_obs = ctx.obs(demo, vec![0.0; demo.len() * ctx.cond_dim(v)], ctx.cond_dim(v))?;
        predicted = Tensor::cat(&[predicted, net.motion(&net.hidden(&d_obs)?)?], 0)?;
        y = Tensor::cat(&[y, motion_target(f, ctx.speed_norm, demo, &ctx.device)?], 0)?;
    }
    let motion = motion_loss(&predicted, &y)?;
    let ls = ctx.cfg.bc.label_smoothing;
    let mut q = vec![(ls / CELLS as f64) as f32; idx.len() * CELLS];
    for (k, &l) in labels.iter().enumerate() {
        q[k * CELLS + l] += (1.0 - ls) as f32;
    }
    let q = Tensor::from_vec(q, (idx.len(), CELLS), &ctx.device)?;
    // The residual loss stays out of the base: every variant's base is cloned alike.
    let logp = log_softmax(&net.residual_logits(&hidden.detach(), &obs.cond)?)?;
    let residual = (q * logp)?.sum(D::Minus1)?.mean_all()?.neg()?;
    let loss = (&motion + &residual)?;
    let grads = loss.backward()?;
    for opt in opts {
        opt.step(&grads, ctx.cfg.bc.lr)?;
    }
    Ok((motion.to_scalar::<f32>()? as f64, residual.to_scalar::<f32>()? as f64))
}

/// One GRPO step: sample states, conditions and G cells each; rewards; group advantages;
/// `inner_epochs` updates of the clipped objective with the KL penalty. Returns (mean
/// reward, KL, clip fraction).
fn grpo_step(
    ctx: &Ctx,
    v: Variant,
    net: &PolicyNet,
    reference: &super::network::ResidualHead,
    step: usize,
    opt: &mut AdamW,
) -> Result<(f64, f64, f64), PolicyError> {
    let (cfg, g, f) = (ctx.cfg, &ctx.cfg.grpo, ctx.frames);
    let mut rng = Rng::stream(cfg.seed, &[Rng::label("policy-grpo"), Rng::label(v.as_str()), step as u64]);
    let idx: Vec<usize> = (0..g.batch_states).map(|_| ctx.train[rng.int(0, ctx.train.len() as i64 - 1) as usize]).collect();
    // Conditioning and the alignment target of each state.
    let mut conds = Vec::with_capacity(idx.len());
    let mut targets: Vec<Option<DriverTarget>> = Vec::with_capacity(idx.len());
    for &i in &idx {
        let own = f.driver(i).to_string();
        let route = &f.routes[f.route_of[i]].route;
        let counter =
            if v.driver_conditioned() && rng.bool(g.p_counter) { ctx.augmented.get(&(own.clone(), route.clone(), f.frame[i])) } else { None };
        let (driver, target) = match counter {
            Some((u, a)) => (u.clone(), Some(ctx.counter_target(i, *a))),
            None => (own, if v.driver_conditioned() || v == Variant::StyleLabel { Some(ctx.driver_target(i)) } else { None }),
        };
        let instruction = if v.instructed() && rng.bool(g.p_instruction) {
            let s = Style::ALL[rng.int(0, 2) as usize];
            ctx.instruction(i, s, rng.int(0, 2) as usize)
        } else {
            None
        };
        conds.push(Condition { driver, instruction });
        targets.push(target);
    }
    let obs = ctx.obs(&idx, ctx.cond_rows(v, &conds)?, ctx.cond_dim(v))?;
    let (hidden, base) = ctx.base_of(net, &idx, &obs)?;
    let logp_old = log_softmax(&net.residual_logits(&hidden, &obs.cond)?)?.detach();
    let logp_ref = log_softmax(&reference.forward(&hidden, &obs.cond)?)?.detach();
    let p_old = logp_old.exp()?.to_vec2::<f32>()?;
    let gs = g.group;
    let mut cells = Vec::with_capacity(idx.len() * gs);
    let mut rewards = Vec::with_capacity(idx.len() * gs);
    for (k, &i) in idx.iter().enumerate() {
        let (bv, bs) = base[k];
        for _ in 0..gs {
            let c = grpo::sample(&p_old[k], &mut rng);
            rewards.push(evaluate::sample_reward(ctx, v, i, targets[k].as_ref(), conds[k].instruction.as_ref().map(|x| x.0), (bv, bs), c));
            cells.push((k * CELLS + c) as u32);
        }
    }
    let adv = grpo::group_advantages(&rewards, gs, g.advantage_eps);
    let adv = Tensor::from_vec(adv.iter().map(|a| *a as f32).collect::<Vec<_>>(), adv.len(), &ctx.device)?;
    let cells = Tensor::from_vec(cells, rewards.len(), &ctx.device)?;
    let old = logp_old.flatten_all()?.index_select(&cells, 0)?;
    // Without an instruction the alignment reward alone moves a state, and the driver's own
    // behaviour, which behaviour cloning learned, is kept nearer.
    let beta = |c: &Condition| if c.instruction.is_some() { g.kl_beta } else { g.kl_beta_uninstructed } as f32;
    let kl_weights = Tensor::from_vec(conds.iter().map(beta).collect::<Vec<f32>>(), conds.len(), &ctx.device)?;
    let (mut kl_last, mut clip_last) = (0.0, 0.0);
    for _ in 0..g.inner_epochs {
        let logp = log_softmax(&net.residual_logits(&hidden, &obs.cond)?)?;
        let new = logp.flatten_all()?.index_select(&cells, 0)?;
        let (obj, clip) = grpo::clipped_objective(&new, &old, &adv, g.clip_eps)?;
        let (kl, penalty) = grpo::weighted_kl(&logp, &logp_ref, &kl_weights)?;
        let loss = (penalty - obj)?;
        let grads = loss.backward()?;
        opt.step(&grads, g.lr)?;
        kl_last = kl.to_scalar::<f32>()? as f64;
        clip_last = clip;
    }
    Ok((rewards.iter().sum::<f64>() / rewards.len() as f64, kl_last, clip_last))
}
