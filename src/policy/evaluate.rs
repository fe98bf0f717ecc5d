//! Rewards of sampled residual actions, and the held-out evaluation of a policy: the motion
//! head's error against the expert beside a constant-action baseline, the residual head's
//! accuracy, the distance of its action to the driver's, and, per style instruction, the
//! expected style reward and speed scale under the residual distribution.

use super::context::{Condition, Ctx};
use super::error::PolicyError;
use super::network::PolicyNet;
use super::params::Variant;
use super::residual::{decode, Action, DriverTarget, CELLS};
use super::reward;
use crate::instructions::Style;
use candle_core::Tensor;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The style-aware reward at frame `i` under `style` of the action commanding
/// `target_mps` at speed scale `k` and `steer`, rolled out over the reward horizon, with the
/// variant's weights (DMW-Vanilla: fixed weights).
pub fn style_reward(ctx: &Ctx, v: Variant, i: usize, style: Style, (k, target_mps): (f64, f64), steer: f64) -> f64 {
    let scene = &ctx.frames.scene[i];
    let ty = ctx.frames.routes[ctx.frames.route_of[i]].scenario_type;
    let p = ctx.rewards.get(ty, style, v == Variant::Vanilla);
    let steps = (ctx.cfg.reward_horizon_s / ctx.cfg.dt_s).round().max(1.0) as usize;
    let c = ctx.controller.at_scale(k);
    let o = reward::rollout(&c.vehicle, scene, |speed| c.pedals(speed, target_mps), steer, ctx.cfg.dt_s, steps);
    reward::reward(&p, scene, &o)
}

/// The speed scale and commanded target speed, and the final action of a residual cell.
pub fn command(ctx: &Ctx, i: usize, base: (f64, f64), cell: usize) -> ((f64, f64), Action) {
    let (k, _) = decode(cell);
    ((k, (k * base.0).max(0.0)), ctx.controller.apply(ctx.frames.scene[i].speed_mps, base.0, base.1, cell))
}

/// A GRPO sample's reward: alignment -d(a, target) plus the style reward when instructed.
pub fn sample_reward(ctx: &Ctx, v: Variant, i: usize, target: Option<&DriverTarget>, style: Option<Style>, base: (f64, f64), cell: usize) -> f64 {
    let g = &ctx.cfg.grpo;
    let (command, a) = command(ctx, i, base, cell);
    let mut r = 0.0;
    if let Some(t) = target {
        r -= g.align_weight * ctx.target_distance(i, base, cell, t);
    }
    if let Some(s) = style {
        r += g.style_weight * style_reward(ctx, v, i, s, command, a.steer);
    }
    r
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StyleEval {
    /// Expected style reward under the residual distribution.
    pub reward: f64,
    /// Expected speed scale.
    pub speed_scale: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeldOut {
    /// GRPO steps done when measured (0: after behaviour cloning).
    pub step: usize,
    pub frames: usize,
    /// Motion head against the expert (m/s, steer units), and the constant baseline (the
    /// training frames' mean expert target speed and steer).
    pub speed_rmse_mps: f64,
    pub steer_rmse: f64,
    pub baseline_speed_rmse_mps: f64,
    pub baseline_steer_rmse: f64,
    /// argmax residual cell == the cell nearest the driver's target (own conditioning, no
    /// instruction; as `residual_target` measures it).
    pub residual_accuracy: f64,
    /// Mean distance of the argmax cell to the driver's target (the speed distance, or the
    /// action distance d), own conditioning, no instruction.
    pub own_action_distance: f64,
    /// The same for the identity residual (the base action alone).
    pub base_action_distance: f64,
    pub style: BTreeMap<Style, StyleEval>,
}

/// Up to `max` frames of `idx`, evenly spaced (deterministic).
pub fn subsample(idx: &[usize], max: usize) -> Vec<usize> {
    if idx.len() <= max {
        return idx.to_vec();
    }
    (0..max).map(|k| idx[k * idx.len() / max]).collect()
}

fn probs(net: &PolicyNet, h: &Tensor, ctx: &Ctx, v: Variant, idx: &[usize], conds: &[Condition]) -> Result<Vec<Vec<f32>>, PolicyError> {
    let cond = Tensor::from_vec(ctx.cond_rows(v, conds)?, (idx.len(), ctx.cond_dim(v)), &ctx.device)?;
    Ok(candle_nn::ops::softmax_last_dim(&net.residual_logits(h, &cond)?)?.to_vec2::<f32>()?)
}

pub fn heldout(ctx: &Ctx, v: Variant, net: &PolicyNet, idx: &[usize], step: usize) -> Result<HeldOut, PolicyError> {
    let f = ctx.frames;
    let n = idx.len().max(1) as f64;
    let own = ctx.own_conditions(idx);
    let obs = ctx.obs(idx, ctx.cond_rows(v, &own)?, ctx.cond_dim(v))?;
    let (h, base) = ctx.base_of(net, idx, &obs)?;
    let p_own = probs(net, &h, ctx, v, idx, &own)?;
    let ms = ctx.speed_norm.0;
    let mean_steer = ctx.train.iter().map(|&i| f.expert[i][1]).sum::<f64>() / ctx.train.len().max(1) as f64;
    let (mut se_v, mut se_s, mut be_v, mut be_s, mut hit, mut d_own, mut d_base) = (0.0, 0.0, 0.0, 0.0, 0usize, 0.0, 0.0);
    for (k, &i) in idx.iter().enumerate() {
        let (ev, es) = (f.base_speed[i], f.expert[i][1]);
        let (bv, bs) = base[k];
        se_v += (bv - ev).powi(2);
        se_s += (bs - es).powi(2);
        be_v += (ms - ev).powi(2);
        be_s += (mean_steer - es).powi(2);
        let t = ctx.driver_target(i);
        let best = ctx.target_cell(i, (bv, bs), &t);
        let arg = argmax(&p_own[k]);
        hit += usize::from(arg == best);
        d_own += ctx.target_distance(i, (bv, bs), arg, &t);
        d_base += ctx.target_distance(i, (bv, bs), super::residual::IDENTITY, &t);
    }
    let mut style = BTreeMap::new();
    for s in Style::ALL {
        let conds: Vec<Condition> =
            idx.iter().enumerate().map(|(k, &i)| Condition { driver: f.driver(i).to_string(), instruction: ctx.instruction(i, s, k) }).collect();
        let p = probs(net, &h, ctx, v, idx, &conds)?;
        let (mut r, mut scale) = (0.0, 0.0);
        for (k, &i) in idx.iter().enumerate() {
            let (bv, bs) = base[k];
            for c in 0..CELLS {
                let pc = p[k][c] as f64;
                if pc < 1e-6 {
                    continue;
                }
                let (command, a) = command(ctx, i, (bv, bs), c);
                r += pc * style_reward(ctx, v, i, s, command, a.steer);
                scale += pc * decode(c).0;
            }
        }
        style.insert(s, StyleEval { reward: r / n, speed_scale: scale / n });
    }
    Ok(HeldOut {
        step,
        frames: idx.len(),
        speed_rmse_mps: (se_v / n).sqrt(),
        steer_rmse: (se_s / n).sqrt(),
        baseline_speed_rmse_mps: (be_v / n).sqrt(),
        baseline_steer_rmse: (be_s / n).sqrt(),
        residual_accuracy: hit as f64 / n,
        own_action_distance: d_own / n,
        base_action_distance: d_base / n,
        style,
    })
}

pub fn argmax(p: &[f32]) -> usize {
    (0..p.len()).fold(0, |b, c| if p[c] > p[b] { c } else { b })
}
