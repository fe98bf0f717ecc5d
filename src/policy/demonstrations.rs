//! The base's own demonstrations on a synthetic PDD: synth's expert drives the routes in the
//! synthetic world, at the speed factors of the configuration (the expert's plan scaled as
//! the residual grid scales the base, so the demonstrations also cover the states a
//! personalized policy reaches: DAgger-style coverage), and every frame is labelled with the
//! expert's plan at that state (its target speed and pedals, as [`super::data::BaseLabel`]
//! turns them into the base's speed, and its steer). The features come from the same code
//! as in closed loop ([`super::sim_driver::state_of`]). On recorded data (no
//! `synth_truth.json`) there are none and the base is cloned on the logged expert alone.

use super::data::{base_label, Frames, RouteInfo, N_STATE};
use super::error::PolicyError;
use super::params::PolicyConfig;
use super::residual::{pursuit_steer, Action, Controller};
use super::reward::Scene;
use super::sim_driver::{state_of, Memory};
use crate::dataset::Dataset;
use crate::kinematics::{Pedals, VehicleParams};
use crate::sim::models::ExpertDriver;
use crate::sim::synthetic::SyntheticSource;
use crate::sim::{Driver, Observation, Runner, SimParams, WorldRoute};

/// The driver id demonstration frames carry (no driver's profile conditions them).
pub const DEMO_DRIVER: &str = "<expert>";

/// Appends the demonstrations on `routes` to `frames` (with thumbnails when `frames` holds
/// them); returns how many frames were added (0 on recorded data or without speed factors).
pub fn append(ds: &Dataset, cfg: &PolicyConfig, routes: &[String], frames: &mut Frames) -> Result<usize, PolicyError> {
    let Some(source) = SyntheticSource::of(ds)? else { return Ok(0) };
    let (p, vehicle) = (SimParams::default(), VehicleParams::default());
    let controller = Controller::of(cfg);
    let camera = frames.thumbs.is_some().then_some(cfg.image_size);
    let before = frames.len();
    for route_id in routes {
        let route = source.route(route_id)?;
        for &factor in &cfg.demonstrations.speed_factors {
            let k = open_route(frames, route_id);
            let world = WorldRoute::Synthetic { route: &route, log: None, camera };
            let mut runner = Runner::new(world.scene(&p), DEMO_DRIVER, &p, &vehicle);
            let mut memory = Memory::default();
            while let Some(o) = runner.observation() {
                let state = state_of(&o, &mut memory);
                let (plan, label) = record(ds, cfg, frames, k, &o, &state)?;
                let v = o.state.speed_mps;
                let pedals = if factor == 1.0 || !label.is_finite() {
                    plan
                } else {
                    let (throttle, brake) = controller.at_scale(factor).pedals(v, factor * label);
                    Pedals { throttle, brake, steer: plan.steer }
                };
                runner.advance(pedals);
            }
        }
    }
    Ok(frames.len() - before)
}

/// A new route of demonstration frames in `frames` (its index).
pub(super) fn open_route(frames: &mut Frames, route_id: &str) -> usize {
    let spec = crate::scenarios::ROUTES.iter().find(|r| r.route_id == route_id).expect("a synthetic route is one of synth's");
    frames.routes.push(RouteInfo {
        driver: DEMO_DRIVER.into(),
        route: route_id.into(),
        scenario: spec.scenario.into(),
        scenario_type: spec.scenario_type,
    });
    frames.routes.len() - 1
}

/// Appends observation `o` (state features `state`) to `frames` as a frame of route `k`,
/// labelled with the expert's plan at that state: returns the plan and its base speed label.
pub(super) fn record(
    ds: &Dataset,
    cfg: &PolicyConfig,
    frames: &mut Frames,
    k: usize,
    o: &Observation<'_>,
    state: &[f64; N_STATE],
) -> Result<(Pedals, f64), PolicyError> {
    let vehicle = VehicleParams::default();
    let plan = ExpertDriver.act(o);
    let v = o.state.speed_mps;
    let target = o.situation.expert_target_mps;
    let label = base_label(cfg.base_label, &vehicle, cfg.controller_time_constant_s, v, [target, plan.throttle, plan.brake]);
    let (t, n) = o.targets();
    frames.route_of.push(k);
    frames.frame.push(o.step as i64);
    frames.raw_state.extend(state.iter().map(|&x| x as f32));
    frames.scene.push(Scene {
        speed_mps: v,
        reference_speed_mps: if target.is_finite() { target.max(0.0) } else { 0.0 },
        front: o.front.map(|(_, d, vf)| (d, vf)),
    });
    frames.expert.push([target, plan.steer]);
    frames.base_speed.push(label);
    frames.pursuit.push(pursuit_steer(&vehicle, t, n));
    frames.human.push(Action { throttle: plan.throttle, brake: plan.brake, steer: plan.steer });
    frames.demo.push(true);
    if let Some(all) = frames.thumbs.as_mut() {
        match o.image() {
            Some(img) => all.extend(img),
            None => {
                return Err(PolicyError::Data {
                    path: ds.root.clone(),
                    reason: format!("no camera frame for the demonstration of {}", frames.routes[k].route),
                })
            }
        }
    }
    Ok((plan, label))
}
