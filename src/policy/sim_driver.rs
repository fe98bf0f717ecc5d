//! A trained policy at the wheel of the simulator, through its [`Driver`] trait: each frame
//! its state features are built from the simulated ego (speed, accelerations and yaw rate
//! from the last frame, the front vehicle among the other actors, headway and TTC from
//! them), from what the world says of the road there ([`crate::sim::Situation`]: the
//! speed limit, the expert's target speed, junction, route target points; on a recorded
//! route from the log at the nearest place along the path, in the synthetic world from the
//! simulated ego's own situation) and from the scene around the simulated ego (the other
//! actors by sector, the governing light, the pending stop sign: [`super::surroundings`]).
//! The same features `pdd policy train` learned from; a policy with the image input sees
//! the route's camera.

use super::data::N_STATE;
use super::error::PolicyError;
use super::load::LoadedPolicy;
use super::surroundings::{self, ActorView, StopMemory};
use crate::ego_state::{StateInputs, STATE};
use crate::geometry::{forward, to_local};
use crate::kinematics::{Pedals, VehicleParams};
use crate::sim::{Driver, Episode, Observation, Runner, SimParams, WorldRoute};
use crate::synth::scene::LightState;

pub struct PolicyDriver<'a> {
    policy: &'a LoadedPolicy,
    cond: Vec<f32>,
    memory: Memory,
    /// The residual cell chosen at every frame.
    pub cells: Vec<usize>,
    /// The first error, if a decision failed (the driver then brakes).
    pub error: Option<String>,
}

impl<'a> PolicyDriver<'a> {
    pub fn new(policy: &'a LoadedPolicy, cond: Vec<f32>) -> Self {
        PolicyDriver { policy, cond, memory: Memory::default(), cells: Vec::new(), error: None }
    }
}

/// What the features carry from frame to frame: the last speed and yaw (accelerations, yaw
/// rate) and the stop signs the ego has stopped for.
#[derive(Debug, Clone, Default)]
pub struct Memory {
    prev: Option<(f64, f64)>,
    stops: StopMemory,
}

/// The state features of `o` (in [`super::data::state_names`] order); `memory` is updated.
pub fn state_of(o: &Observation<'_>, memory: &mut Memory) -> [f64; N_STATE] {
    let sit = &o.situation;
    let dt = o.dt_s;
    let (v, yaw) = (o.state.speed_mps, o.state.yaw_rad);
    let (accel, yaw_rate) = memory.prev.map_or((0.0, 0.0), |(pv, py)| ((v - pv) / dt, (yaw - py) / dt));
    memory.prev = Some((v, yaw));
    let tp = o.targets().0;
    let (dist, closing) = o.front.map_or((f64::NAN, f64::NAN), |(_, d, vf)| (d, v - vf));
    let ego = StateInputs {
        speed_mps: v,
        speed_limit_kmh: sit.speed_limit_kmh,
        expert_target_mps: sit.expert_target_mps,
        accel_lon_mps2: accel,
        accel_lat_mps2: v * yaw_rate,
        yaw_rate_dps: yaw_rate.to_degrees(),
        target_point: tp,
        front_distance_m: dist,
        headway_s: crate::record::headway_s(dist, v).unwrap_or(f64::NAN),
        ttc_s: crate::record::ttc_s(dist, closing).unwrap_or(f64::NAN),
        is_junction: sit.is_junction,
    }
    .row();
    let (actors, light, stop) = around(o);
    let pending = memory.stops.pending(stop, v);
    let mut out = [0.0; N_STATE];
    out[..STATE.len()].copy_from_slice(&ego);
    out[STATE.len()..].copy_from_slice(&surroundings::row(v, yaw, &actors, light, pending));
    out
}

/// The other actors, the governing light (distance to its stop line, state) and the stop sign
/// ahead (id, distance) around the simulated ego, as the logger records them: signals whose
/// line is still ahead of the ego's front, distances from its centre to the line's point on
/// the route.
fn around(o: &Observation<'_>) -> (Vec<ActorView>, Option<(f64, LightState)>, Option<(i64, f64)>) {
    let ego = &o.state;
    let actors = o
        .scene
        .actors()
        .iter()
        .map(|a| ActorView {
            kind: a.kind,
            rel: to_local(a.obb.center, ego.pos, ego.yaw_rad),
            vel: forward(a.obb.yaw_rad).map(|c| c * a.speed_mps),
            length_m: 2.0 * a.obb.half[0],
        })
        .collect();
    let path = o.scene.path();
    let front_s = o.s_m + crate::kinematics::VehicleParams::default().half_length_m;
    let line = |s_stop: f64| {
        let p = path.world(s_stop, 0.0);
        ((p[0] - ego.pos[0]).powi(2) + (p[1] - ego.pos[1]).powi(2)).sqrt()
    };
    let ahead = |s_stop: f64| front_s < s_stop + 0.5 && line(s_stop) <= crate::synth::logger::SIGNAL_RADIUS_M;
    let light = o.scene.lights().into_iter().filter(|l| ahead(l.1)).map(|l| (line(l.1), l.2)).min_by(|a, b| a.0.total_cmp(&b.0));
    let stop = o.scene.stop_signs().into_iter().filter(|s| ahead(s.1)).map(|s| (s.0, line(s.1))).min_by(|a, b| a.1.total_cmp(&b.1));
    (actors, light, stop)
}

/// The features and pursuit steer of observation `o`; `memory` is updated.
fn features(policy: &LoadedPolicy, o: &Observation<'_>, memory: &mut Memory) -> ([f64; N_STATE], f64) {
    let state = state_of(o, memory);
    let (t, n) = o.targets();
    (state, super::residual::pursuit_steer(&policy.controller.vehicle, t, n))
}

impl Driver for PolicyDriver<'_> {
    fn act(&mut self, o: &Observation<'_>) -> Pedals {
        let (state, pursuit) = features(self.policy, o, &mut self.memory);
        let image = o.image();
        match self.policy.decide(&state, pursuit, &self.cond, image.as_deref()) {
            Ok(d) => {
                self.cells.push(d.cell);
                Pedals { throttle: d.action.throttle, brake: d.action.brake, steer: d.action.steer }
            }
            Err(e) => {
                self.error.get_or_insert_with(|| e.to_string());
                Pedals { throttle: 0.0, brake: 1.0, steer: 0.0 }
            }
        }
    }
}

/// One episode of a batch: the route in its world (with the camera of image policies), the
/// driver whose route it is, and the conditioning row.
pub struct Job<'a> {
    pub world: WorldRoute<'a>,
    pub driver: String,
    pub cond: Vec<f32>,
}

/// Many episodes of one policy in lock step: every frame, the episodes still running share
/// one network call. The result holds each episode and the residual cell chosen at each of
/// its frames, in the jobs' order. The same decisions as driving each episode alone with
/// [`PolicyDriver`].
pub fn drive_many(
    policy: &LoadedPolicy,
    jobs: &[Job<'_>],
    p: &SimParams,
    vehicle: &VehicleParams,
) -> Result<Vec<(Episode, Vec<usize>)>, PolicyError> {
    let mut runners: Vec<Runner<'_>> = jobs.iter().map(|j| Runner::new(j.world.scene(p), &j.driver, p, vehicle)).collect();
    let mut memory = vec![Memory::default(); jobs.len()];
    let mut cells = vec![Vec::new(); jobs.len()];
    loop {
        let (mut who, mut states, mut pursuits, mut conds, mut images) = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (j, r) in runners.iter().enumerate() {
            let Some(o) = r.observation() else { continue };
            let (st, pu) = features(policy, &o, &mut memory[j]);
            who.push(j);
            states.push(st);
            pursuits.push(pu);
            conds.extend_from_slice(&jobs[j].cond);
            if let Some(img) = o.image() {
                images.extend(img);
            }
        }
        if who.is_empty() {
            break;
        }
        let images = (!images.is_empty()).then_some(images.as_slice());
        for (j, d) in who.into_iter().zip(policy.decide_batch(&states, &pursuits, &conds, images)?) {
            cells[j].push(d.cell);
            runners[j].advance(Pedals { throttle: d.action.throttle, brake: d.action.brake, steer: d.action.steer });
        }
    }
    Ok(runners.into_iter().map(Runner::finish).zip(cells).collect())
}
