//! DAgger-style relabelling of the base's own roll-outs (synthetic PDD only). Behaviour
//! cloning alone trains the base on the states the expert and the drivers reach; in closed
//! loop its small errors take it to states neither reached (swung out of the lane, too close
//! behind a slow car) where it has no label, and errors compound. Each round a base is cloned
//! on the frames so far (the motion head alone, the same loss as in training), drives every
//! demonstration route in the synthetic world at each speed factor (its target speed scaled,
//! as the residual grid scales it) through the closed loop's safety layer ([`super::shield`],
//! as `pdd policy eval` drives it: the states it reaches are those the evaluation reaches,
//! waiting behind an obstacle for a gap included), and every state it reaches is labelled
//! with the expert's plan at that state ([`super::demonstrations::record`]); the frames join
//! the demonstrations the variants' base is then cloned on. Deterministic.

use super::context::{decode_base, frames_obs, states_tensor};
use super::data::{Frames, N_STATE};
use super::demonstrations::{open_route, record, DEMO_DRIVER};
use super::error::PolicyError;
use super::network::{Obs, PolicyNet};
use super::observation::{observation_of, Memory};
use super::params::PolicyConfig;
use super::residual::Controller;
use super::scale_response::ScaleResponse;
use super::shield::Shield;
use super::train::{adamw, motion_loss, motion_target};
use super::PolicyNormalization;
use crate::dataset::Dataset;
use crate::encoders::optim::AdamW;
use crate::kinematics::{Pedals, VehicleParams};
use crate::rng::Rng;
use crate::sim::synthetic::SyntheticSource;
use crate::sim::{Runner, SimParams, WorldRoute};
use candle_core::{Device, Tensor};

/// Runs `cfg.demonstrations.dagger_rounds` rounds on `routes`, the base of each cloned on
/// the driver frames `drivers` and every demonstration frame so far; returns the frames
/// added (0 on recorded data) and how the last round's closed-loop speed answered the speed
/// factors ([`ScaleResponse`]; empty without a round).
pub fn relabel(
    ds: &Dataset,
    cfg: &PolicyConfig,
    routes: &[String],
    drivers: &[usize],
    frames: &mut Frames,
    device: &Device,
) -> Result<(usize, ScaleResponse), PolicyError> {
    let Some(source) = SyntheticSource::of(ds)? else { return Ok((0, ScaleResponse::default())) };
    let before = frames.len();
    let mut response = ScaleResponse::default();
    for round in 0..cfg.demonstrations.dagger_rounds {
        let idx: Vec<usize> =
            drivers.iter().copied().chain((0..frames.len()).filter(|&i| frames.demo[i] && frames.base_speed[i].is_finite())).collect();
        let norm = PolicyNormalization::fit(frames, &idx);
        let net = clone_base(cfg, frames, &norm, &idx, round, device)?;
        response = drive(ds, &source, cfg, routes, frames, &net, &norm, device)?;
    }
    Ok((frames.len() - before, response))
}

/// The motion head cloned on frames `idx` for `cfg.bc.epochs` epochs.
fn clone_base(
    cfg: &PolicyConfig,
    frames: &Frames,
    norm: &PolicyNormalization,
    idx: &[usize],
    round: usize,
    device: &Device,
) -> Result<PolicyNet, PolicyError> {
    let net = PolicyNet::new(N_STATE, frames.thumbs.is_some(), cfg.hidden, 0, super::init_seed(cfg.seed), device)?;
    let vars: Vec<_> = net.weights.trainable(None).into_iter().filter(|(n, _)| n.starts_with("base.")).collect();
    let mut opt = AdamW::new(vars, &adamw(cfg.bc.lr, cfg.bc.weight_decay))?;
    let speed_norm = norm.speed_norm();
    for epoch in 0..cfg.bc.epochs {
        let mut order = idx.to_vec();
        Rng::stream(cfg.seed, &[Rng::label("policy-dagger"), round as u64, epoch as u64]).shuffle(&mut order);
        for chunk in order.chunks(cfg.bc.batch_size.max(1)) {
            let obs = frames_obs(frames, &norm.state, cfg, device, chunk, Vec::new(), 0)?;
            let loss = motion_loss(&net.motion(&net.hidden(&obs)?)?, &motion_target(frames, speed_norm, chunk, device)?)?;
            opt.step(&loss.backward()?, cfg.bc.lr)?;
        }
    }
    Ok(net)
}

/// The base `net` drives every route at every speed factor, all episodes in lock step; every
/// frame is recorded with the expert's labels, and its speed and label join the response.
#[allow(clippy::too_many_arguments)]
fn drive(
    ds: &Dataset,
    source: &SyntheticSource,
    cfg: &PolicyConfig,
    routes: &[String],
    frames: &mut Frames,
    net: &PolicyNet,
    norm: &PolicyNormalization,
    device: &Device,
) -> Result<ScaleResponse, PolicyError> {
    let (p, vehicle) = (SimParams::default(), VehicleParams::default());
    let controller = Controller::of(cfg);
    let shield = Shield::of(cfg);
    let camera = frames.thumbs.is_some().then_some(cfg.image_size);
    let loaded = routes.iter().map(|r| source.route(r)).collect::<Result<Vec<_>, _>>()?;
    let mut jobs = Vec::new();
    for (r, route_id) in routes.iter().enumerate() {
        for &factor in &cfg.demonstrations.speed_factors {
            jobs.push((r, factor, open_route(frames, route_id)));
        }
    }
    let worlds: Vec<WorldRoute<'_>> = jobs.iter().map(|&(r, _, _)| WorldRoute::Synthetic { route: &loaded[r], log: None, camera }).collect();
    let mut runners: Vec<Runner<'_>> = worlds.into_iter().map(|w| Runner::new(w.scene(&p), DEMO_DRIVER, &p, &vehicle)).collect();
    let mut memory = vec![Memory::default(); jobs.len()];
    let mut response = ScaleResponse::default();
    loop {
        let (mut who, mut states, mut pursuits, mut holds, mut images) = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (j, runner) in runners.iter().enumerate() {
            let Some(o) = runner.observation() else { continue };
            let observed = observation_of(&o, &mut memory[j]);
            let state = observed.state();
            holds.push(observed.pursuit(&vehicle));
            let (_, label) = record(ds, cfg, frames, jobs[j].2, &o, &state)?;
            response.add(&routes[jobs[j].0], jobs[j].1, o.state.speed_mps, label);
            who.push(j);
            states.push(state);
            // The pursuit steer the recorded frame holds.
            pursuits.push(frames.pursuit[frames.len() - 1]);
            if let Some(img) = o.image() {
                images.extend(img);
            }
        }
        if who.is_empty() {
            return Ok(response);
        }
        let n = who.len();
        let obs = Obs {
            state: states_tensor(&norm.state, &states, cfg.expert_target_input, device)?,
            images: if images.is_empty() { None } else { Some(super::network::image_tensor(images.into_iter(), n, cfg.image_size, device)?) },
            cond: Tensor::zeros((n, 0), candle_core::DType::F32, device)?,
        };
        let base = decode_base(&net.motion(&net.hidden(&obs)?)?, &pursuits, norm.speed_norm(), cfg.steer_correction_limit)?;
        for (((j, (speed, steer)), st), hold) in who.into_iter().zip(base).zip(&states).zip(holds) {
            let (steer, limit) = shield.as_ref().map_or((steer, f64::INFINITY), |sh| sh.bound(st, &vehicle, &hold, steer, jobs[j].1 * speed));
            let (throttle, brake) = controller.at_scale(jobs[j].1).pedals(st[0], (jobs[j].1 * speed).min(limit));
            runners[j].advance(Pedals { throttle, brake, steer });
        }
    }
}
