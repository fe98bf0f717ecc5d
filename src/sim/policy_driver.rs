//! A trained policy at the wheel: each frame its state features are built from the
//! simulated ego (speed, accelerations and yaw rate from the last frame, the front vehicle
//! among the replayed actors, headway and TTC from them) and from the log at the nearest
//! place along the path (speed limit, the expert's target speed, junction); route target
//! points are taken on the logged path (see [`targets_of`]). The same features `pdd policy
//! train` learned from; a policy with the image input sees the route's camera
//! ([`super::camera`]).

use super::engine::{Driver, Episode, Observation, Runner, SimParams};
use super::world::LoggedRoute;
use crate::encoders::data::StateInputs;
use crate::geometry::to_local;
use crate::kinematics::Pedals;
use crate::kinematics::VehicleParams;
use crate::policy::errors::PolicyError;
use crate::policy::load::LoadedPolicy;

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

/// Spacing of route target points (m), as in PDD's logs.
pub const TARGET_SPACING_M: f64 = 10.0;

/// The route target points of `o` in the simulated ego's frame, taken on the logged path:
/// the first waypoint of the 10 m grid at least 5 m ahead and the one after (the spacing
/// PDD's logs use). The simulated ego is thus guided along the path the driver drove, lane
/// changes and overtakes included.
pub fn targets_of(o: &Observation<'_>) -> ([f64; 2], [f64; 2]) {
    targets_at(o.route, o.s_m, o.state.pos, o.state.yaw_rad)
}

/// The route target points of an ego at `pos`, heading `yaw_rad`, at arc length `s_m` on
/// `route`'s path (see [`targets_of`]).
pub fn targets_at(route: &LoggedRoute, s_m: f64, pos: crate::geometry::P2, yaw_rad: f64) -> ([f64; 2], [f64; 2]) {
    let first = ((s_m + 5.0) / TARGET_SPACING_M).ceil() * TARGET_SPACING_M;
    let at = |s: f64| to_local(route.path.world(s, 0.0), pos, yaw_rad);
    (at(first), at(first + TARGET_SPACING_M))
}

/// The state features of `o` (in `encoders::data::STATE` order).
pub fn state_of(o: &Observation<'_>, prev: Option<(f64, f64)>) -> [f64; 15] {
    let lf = &o.route.frames[o.log_frame];
    let dt = o.route.dt_s;
    let (v, yaw) = (o.state.speed_mps, o.state.yaw_rad);
    let (accel, yaw_rate) = prev.map_or((0.0, 0.0), |(pv, py)| ((v - pv) / dt, (yaw - py) / dt));
    let tp = targets_of(o).0;
    let (dist, closing) = o.front.map_or((f64::NAN, f64::NAN), |(_, d, vf)| (d, v - vf));
    StateInputs {
        speed_mps: v,
        speed_limit_kmh: lf.speed_limit_kmh,
        expert_target_mps: lf.expert_target_mps,
        accel_lon_mps2: accel,
        accel_lat_mps2: v * yaw_rate,
        yaw_rate_dps: yaw_rate.to_degrees(),
        target_point: tp,
        front_distance_m: dist,
        headway_s: crate::record::headway_s(dist, v).unwrap_or(f64::NAN),
        ttc_s: crate::record::ttc_s(dist, closing).unwrap_or(f64::NAN),
        is_junction: lf.is_junction,
    }
    .row()
}

/// The features and pursuit steer of observation `o`; `prev` carries the last frame's
/// speed and yaw (for accelerations and the yaw rate) and is updated.
fn features(policy: &LoadedPolicy, o: &Observation<'_>, prev: &mut Option<(f64, f64)>) -> ([f64; 15], f64) {
    let state = state_of(o, *prev);
    *prev = Some((o.state.speed_mps, o.state.yaw_rad));
    let (t, n) = targets_of(o);
    (state, crate::policy::residual::pursuit_steer(&policy.controller.vehicle, t, n))
}

impl Driver for PolicyDriver<'_> {
    fn act(&mut self, o: &Observation<'_>) -> Pedals {
        let (state, pursuit) = features(self.policy, o, &mut self.prev);
        let image = o.route.camera.as_ref().map(|c| c.image(o));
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

/// Many episodes of one policy in lock step: every frame, the episodes still running share
/// one network call. `jobs` are (route, conditioning row) pairs; the result holds each
/// episode and the residual cell chosen at each of its frames, in the jobs' order. The same
/// decisions as driving each episode alone with [`PolicyDriver`].
pub fn drive_many(
    policy: &LoadedPolicy,
    jobs: &[(&LoggedRoute, Vec<f32>)],
    p: &SimParams,
    vehicle: &VehicleParams,
) -> Result<Vec<(Episode, Vec<usize>)>, PolicyError> {
    let mut runners: Vec<Runner<'_>> = jobs.iter().map(|(r, _)| Runner::new(r, p, vehicle)).collect();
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
            conds.extend_from_slice(&jobs[j].1);
            if let Some(c) = &o.route.camera {
                images.extend(c.image(&o));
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
