//! A trained policy at the wheel of the simulator, through its [`Driver`] trait: each frame
//! its state features are built from the simulated ego (speed, accelerations and yaw rate
//! from the last frame, the front vehicle among the other actors, headway and TTC from
//! them) and from what the world says of the road there ([`crate::sim::Situation`]: the
//! speed limit, the expert's target speed, junction, route target points; on a recorded
//! route from the log at the nearest place along the path, in the synthetic world from the
//! simulated ego's own situation). The same features `pdd policy train` learned from; a
//! policy with the image input sees the route's camera.

use super::error::PolicyError;
use super::load::LoadedPolicy;
use crate::ego_state::StateInputs;
use crate::kinematics::{Pedals, VehicleParams};
use crate::sim::{Driver, Episode, Observation, Runner, SimParams, WorldRoute};

pub struct PolicyDriver<'a> {
    policy: &'a LoadedPolicy,
    cond: Vec<f32>,
    prev: Option<(f64, f64)>,
    /// The residual cell chosen at every frame.
    pub cells: Vec<usize>,
    /// The first error, if a decision failed (the driver then brakes).
    pub error: Option<String>,
}

impl<'a> PolicyDriver<'a> {
    pub fn new(policy: &'a LoadedPolicy, cond: Vec<f32>) -> Self {
        PolicyDriver { policy, cond, prev: None, cells: Vec::new(), error: None }
    }
}

/// The state features of `o` (in [`crate::ego_state::STATE`] order).
pub fn state_of(o: &Observation<'_>, prev: Option<(f64, f64)>) -> [f64; 15] {
    let sit = &o.situation;
    let dt = o.dt_s;
    let (v, yaw) = (o.state.speed_mps, o.state.yaw_rad);
    let (accel, yaw_rate) = prev.map_or((0.0, 0.0), |(pv, py)| ((v - pv) / dt, (yaw - py) / dt));
    let tp = o.targets().0;
    let (dist, closing) = o.front.map_or((f64::NAN, f64::NAN), |(_, d, vf)| (d, v - vf));
    StateInputs {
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
    .row()
}

/// The features and pursuit steer of observation `o`; `prev` carries the last frame's
/// speed and yaw (for accelerations and the yaw rate) and is updated.
fn features(policy: &LoadedPolicy, o: &Observation<'_>, prev: &mut Option<(f64, f64)>) -> ([f64; 15], f64) {
    let state = state_of(o, *prev);
    *prev = Some((o.state.speed_mps, o.state.yaw_rad));
    let (t, n) = o.targets();
    (state, super::residual::pursuit_steer(&policy.controller.vehicle, t, n))
}

impl Driver for PolicyDriver<'_> {
    fn act(&mut self, o: &Observation<'_>) -> Pedals {
        let (state, pursuit) = features(self.policy, o, &mut self.prev);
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
    let mut prev = vec![None; jobs.len()];
    let mut cells = vec![Vec::new(); jobs.len()];
    loop {
        let (mut who, mut states, mut pursuits, mut conds, mut images) = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (j, r) in runners.iter().enumerate() {
            let Some(o) = r.observation() else { continue };
            let (st, pu) = features(policy, &o, &mut prev[j]);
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
