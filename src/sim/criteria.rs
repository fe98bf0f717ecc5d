//! The route criteria of Bench2Drive's leaderboard beyond collisions, lights and stop signs
//! (`route_scenario.py` of Bench2Drive's leaderboard fork, and scenario_runner's atomic
//! criteria), checked frame by frame:
//! - agent blocked (`ActorBlockedTest(min_speed=0.1, max_time=60)`): slower than the
//!   minimum speed for that long ends the route;
//! - route deviation (`InRouteTest(offroad_max=30)`): farther than `offroad_max_m` from the
//!   route, or, counted along the route, more than `offroad_max_route_pct` % of it driven
//!   farther than `offroad_min_m` (half of offroad_max), ends the route;
//! - outside route lanes (`OutsideRouteLanesTest`): the share of the completed route driven
//!   outside its lanes, one infraction at the end;
//! - minimum speed (`MinimumSpeedRouteTest(checkpoints=20)`): at every twentieth of the route,
//!   the ego's mean speed over the stretch against the mean speed of the surrounding traffic
//!   (vehicles that are not parked, within `min_speed_radius_m`, heading the ego's way), an
//!   infraction when below 100 %.

use super::params::{End, SimParams};
use super::score::{Infraction, InfractionKind};
use super::world::ActorState;
use crate::kinematics::VehicleState;
use crate::record::ActorKind;

/// The criteria's memory over an episode.
#[derive(Debug, Clone)]
pub struct Criteria {
    length_m: f64,
    /// Time spent below the blocked speed (s).
    slow_s: f64,
    /// Route progress made while farther than offroad_min from the route (m).
    far_m: f64,
    /// Route progress made in all, and outside the route's lanes (m).
    progress_m: f64,
    outside_m: f64,
    /// Start of the current minimum-speed stretch (m), and the speeds summed over it.
    stretch_from_m: f64,
    ego_sum: f64,
    traffic_sum: f64,
    points: usize,
}

impl Criteria {
    pub fn new(length_m: f64, start_s: f64) -> Self {
        Criteria {
            length_m,
            slow_s: 0.0,
            far_m: 0.0,
            progress_m: 0.0,
            outside_m: 0.0,
            stretch_from_m: start_s.max(0.0),
            ego_sum: 0.0,
            traffic_sum: 0.0,
            points: 0,
        }
    }

    /// One frame after the ego moved to `ego` at `d_m` across the route, the route's
    /// progress going from `best_before` to `best_now`, `outside` its lanes or not, among
    /// `actors`. Pushes what fired to `out` and says whether the route ends.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        p: &SimParams,
        t_s: f64,
        dt_s: f64,
        ego: &VehicleState,
        d_m: f64,
        best_before: f64,
        best_now: f64,
        outside: bool,
        actors: &[ActorState],
        out: &mut Vec<Infraction>,
    ) -> Option<End> {
        let gained = (best_now - best_before).max(0.0);
        self.progress_m += gained;
        if outside {
            self.outside_m += gained;
        }
        if let Some(v) = traffic_speed(ego, actors, p.min_speed_radius_m) {
            self.ego_sum += ego.speed_mps;
            self.traffic_sum += v;
            self.points += 1;
        }
        if best_now - self.stretch_from_m > self.length_m / p.min_speed_checkpoints as f64 {
            self.close_stretch(p, t_s, out);
            self.stretch_from_m = best_now;
        }
        self.slow_s = if ego.speed_mps < p.blocked_speed_mps { self.slow_s + dt_s } else { 0.0 };
        if self.slow_s >= p.blocked_time_s {
            out.push(Infraction::new(InfractionKind::AgentBlocked, t_s, None));
            return Some(End::Blocked);
        }
        if d_m.abs() > p.offroad_min_m {
            self.far_m += gained;
        }
        if d_m.abs() >= p.offroad_max_m || 100.0 * self.far_m / self.length_m.max(1e-9) > p.offroad_max_route_pct {
            out.push(Infraction::new(InfractionKind::RouteDeviation, t_s, None));
            return Some(End::RouteDeviation);
        }
        None
    }

    /// The minimum-speed verdict on the stretch just driven.
    fn close_stretch(&mut self, p: &SimParams, t_s: f64, out: &mut Vec<Infraction>) {
        if self.points > 0 && self.traffic_sum > 0.0 {
            let pct = (10000.0 * self.ego_sum / self.traffic_sum).round() / 100.0;
            if pct < 100.0 {
                out.push(Infraction::min_speed(t_s, pct, p.min_speed_penalty));
            }
        }
        (self.ego_sum, self.traffic_sum, self.points) = (0.0, 0.0, 0);
    }

    /// At the episode's end (at `t_s`, the route's progress at `best_s`): the last stretch
    /// once the route is nearly done (over 95 %, as the leaderboard does), and the share of
    /// the route driven outside its lanes.
    pub fn finish(&mut self, p: &SimParams, t_s: f64, best_s: f64, out: &mut Vec<Infraction>) {
        if best_s / self.length_m.max(1e-9) > 0.95 {
            self.close_stretch(p, t_s, out);
        }
        if self.outside_m > 0.0 && self.progress_m > 0.0 {
            out.push(Infraction::outside_lanes(t_s, 100.0 * self.outside_m / self.progress_m));
        }
    }
}

/// The mean speed of the traffic around `ego`: vehicles that are not parked, within
/// `radius_m` of it, heading within 90° of its heading; None without any.
fn traffic_speed(ego: &VehicleState, actors: &[ActorState], radius_m: f64) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0usize);
    for a in actors.iter().filter(|a| a.kind == ActorKind::Vehicle && !a.parked) {
        let (dx, dy) = (a.obb.center[0] - ego.pos[0], a.obb.center[1] - ego.pos[1]);
        if dx * dx + dy * dy <= radius_m * radius_m && (a.obb.yaw_rad - ego.yaw_rad).cos() > 0.0 {
            sum += a.speed_mps;
            n += 1;
        }
    }
    (n > 0).then(|| sum / n as f64)
}
