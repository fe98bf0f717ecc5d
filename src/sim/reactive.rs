//! The reactive mode: a logged vehicle that finds the ego ahead of it in its lane follows
//! it with the Intelligent Driver Model instead of replaying its log through it. Each
//! vehicle moves along its own logged track; its desired speed is its logged speed at the
//! current time of the log, and it never gets ahead of where its log puts it then. So a
//! vehicle nobody blocks replays its log exactly, and one held up by the ego falls behind
//! its log and catches up (at IDM's rates) once the way is clear. Walkers and static
//! objects replay their logs.

use super::obb::Obb;
use super::world::{ActorState, LoggedRoute};
use crate::geometry::{to_local, P2};
use crate::kinematics::VehicleState;
use crate::record::ActorKind;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The car-following model (IDM) of the reactive vehicles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct IdmParams {
    /// Maximum acceleration a (m/s²).
    pub max_accel_mps2: f64,
    /// Comfortable deceleration b (m/s²).
    pub comfortable_decel_mps2: f64,
    /// Desired time headway T (s).
    pub time_headway_s: f64,
    /// Minimum bumper-to-bumper gap s0 (m).
    pub min_gap_m: f64,
    /// Acceleration exponent δ.
    pub exponent: f64,
    /// The ego is the vehicle's leader when ahead of it within this lateral offset in its
    /// frame (m) and within `lookahead_m`.
    pub lateral_m: f64,
    /// How far ahead a vehicle looks for the ego (m).
    pub lookahead_m: f64,
}

impl Default for IdmParams {
    fn default() -> Self {
        IdmParams {
            max_accel_mps2: 1.5,
            comfortable_decel_mps2: 2.0,
            time_headway_s: 1.5,
            min_gap_m: 2.0,
            exponent: 4.0,
            lateral_m: 2.0,
            lookahead_m: 50.0,
        }
    }
}

impl IdmParams {
    /// IDM's acceleration at speed `v` with desired speed `v0`, behind a leader `gap_m` ahead
    /// (bumper to bumper) approached at `closing_mps` (None: a free road).
    pub fn accel(&self, v: f64, v0: f64, leader: Option<(f64, f64)>) -> f64 {
        let free = 1.0 - (v / v0.max(0.1)).powf(self.exponent);
        let interaction = leader.map_or(0.0, |(gap, closing)| {
            let wanted = self.min_gap_m
                + (v * self.time_headway_s + v * closing / (2.0 * (self.max_accel_mps2 * self.comfortable_decel_mps2).sqrt())).max(0.0);
            (wanted / gap.max(0.1)).powi(2)
        });
        self.max_accel_mps2 * (free - interaction)
    }
}

/// One vehicle's logged track: the frames it was logged at, its positions, headings,
/// speeds and the arc length along them.
#[derive(Debug, Clone)]
struct Track {
    id: i64,
    half: [f64; 2],
    frames: Vec<usize>,
    pos: Vec<P2>,
    yaw_rad: Vec<f64>,
    speed_mps: Vec<f64>,
    arc_m: Vec<f64>,
    parked: bool,
}

impl Track {
    /// Index into the track at log frame `k` (the last logged frame at or before it).
    fn at_frame(&self, k: usize) -> Option<usize> {
        match self.frames.binary_search(&k) {
            Ok(i) => Some(i),
            Err(0) => None,
            Err(i) => Some(i - 1),
        }
    }

    /// Position and heading at arc length `s`.
    fn pose(&self, s: f64) -> (P2, f64) {
        let i = self.arc_m.partition_point(|&a| a <= s).clamp(1, self.arc_m.len().max(2) - 1);
        if self.arc_m.len() < 2 {
            return (self.pos[0], self.yaw_rad[0]);
        }
        let (a0, a1) = (self.arc_m[i - 1], self.arc_m[i]);
        let w = if a1 > a0 { ((s - a0) / (a1 - a0)).clamp(0.0, 1.0) } else { 1.0 };
        let (p0, p1) = (self.pos[i - 1], self.pos[i]);
        let yaw = if w < 0.5 { self.yaw_rad[i - 1] } else { self.yaw_rad[i] };
        ([p0[0] + w * (p1[0] - p0[0]), p0[1] + w * (p1[1] - p0[1])], yaw)
    }
}

/// The reactive vehicles and the actors' states now.
#[derive(Debug, Clone)]
pub struct ReactiveActors {
    tracks: Vec<Track>,
    /// Arc length and speed of each track's vehicle.
    state: Vec<(f64, f64)>,
    /// Every actor now: reactive vehicles where they are, the others as logged.
    pub now: Vec<ActorState>,
}

impl ReactiveActors {
    pub fn new(route: &LoggedRoute) -> Self {
        let mut by_id: BTreeMap<i64, Track> = BTreeMap::new();
        for (k, actors) in route.actors.iter().enumerate() {
            for a in actors.iter().filter(|a| a.kind == ActorKind::Vehicle) {
                let t = by_id.entry(a.id).or_insert_with(|| Track {
                    id: a.id,
                    half: a.obb.half,
                    frames: Vec::new(),
                    pos: Vec::new(),
                    yaw_rad: Vec::new(),
                    speed_mps: Vec::new(),
                    arc_m: Vec::new(),
                    parked: a.parked,
                });
                let arc = match t.pos.last() {
                    Some(p) => t.arc_m.last().copied().unwrap_or(0.0) + ((a.obb.center[0] - p[0]).powi(2) + (a.obb.center[1] - p[1]).powi(2)).sqrt(),
                    None => 0.0,
                };
                t.frames.push(k);
                t.pos.push(a.obb.center);
                t.yaw_rad.push(a.obb.yaw_rad);
                t.speed_mps.push(a.speed_mps);
                t.arc_m.push(arc);
            }
        }
        let tracks: Vec<Track> = by_id.into_values().collect();
        let state = tracks.iter().map(|t| (0.0, t.speed_mps[0])).collect();
        let mut me = ReactiveActors { tracks, state, now: Vec::new() };
        me.now = me.compose(route, 0, |_, t| Some(t.at_frame(0).map_or(0.0, |i| t.arc_m[i])));
        me.state = me.tracks.iter().map(|t| (t.at_frame(0).map_or(0.0, |i| t.arc_m[i]), t.speed_mps[0])).collect();
        me
    }

    /// The actors at log frame `k`: the non-vehicles as logged, each vehicle logged at `k`
    /// at the arc length `s_of` gives it.
    fn compose(&self, route: &LoggedRoute, k: usize, s_of: impl Fn(usize, &Track) -> Option<f64>) -> Vec<ActorState> {
        let mut out: Vec<ActorState> = route.actors[k].iter().filter(|a| a.kind != ActorKind::Vehicle).copied().collect();
        for (j, t) in self.tracks.iter().enumerate() {
            if t.frames.binary_search(&k).is_err() {
                continue;
            }
            let Some(s) = s_of(j, t) else { continue };
            let (center, yaw_rad) = t.pose(s);
            out.push(ActorState {
                id: t.id,
                kind: ActorKind::Vehicle,
                obb: Obb { center, yaw_rad, half: t.half },
                speed_mps: self.state.get(j).map_or(0.0, |x| x.1),
                parked: t.parked,
            });
        }
        out
    }

    /// Moves every vehicle to log frame `k` given the ego `ego` (half length `ego_half_m`).
    pub fn update(&mut self, route: &LoggedRoute, k: usize, ego: &VehicleState, ego_half_m: f64, dt: f64, p: &IdmParams) {
        for (j, t) in self.tracks.iter().enumerate() {
            let Some(i) = t.at_frame(k) else { continue };
            let (s_log, v0) = (t.arc_m[i], t.speed_mps[i].max(0.0));
            let (s, v) = self.state[j];
            let (pos, yaw) = t.pose(s);
            let e = to_local(ego.pos, pos, yaw);
            let leader = (e[0] > 0.0 && e[0] < p.lookahead_m && e[1].abs() < p.lateral_m).then(|| (e[0] - t.half[0] - ego_half_m, v - ego.speed_mps));
            let v_new = (v + p.accel(v, v0, leader) * dt).max(0.0);
            let s_new = (s + v_new * dt).min(s_log);
            // Where nothing holds it back the vehicle is where (and as fast as) its log says.
            let v_new = if s_new >= s_log && leader.is_none() { v0 } else { v_new };
            self.state[j] = (s_new, v_new);
        }
        let state = self.state.clone();
        self.now = self.compose(route, k, |j, _| Some(state[j].0));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn idm_is_free_acceleration_on_an_empty_road_and_brakes_close_behind() {
        let p = IdmParams::default();
        assert!((p.accel(0.0, 10.0, None) - 1.5).abs() < 1e-12);
        assert!(p.accel(10.0, 10.0, None).abs() < 1e-12);
        // At the desired speed, 2 m behind a stopped leader: s* = 2 + 15 + 10*10/(2*sqrt(3)).
        let want: f64 = 2.0 + 15.0 + 100.0 / (2.0 * 3f64.sqrt());
        assert!((p.accel(10.0, 10.0, Some((2.0, 10.0))) - 1.5 * (0.0 - (want / 2.0).powi(2))).abs() < 1e-9);
        // At equilibrium spacing s* with no closing speed the acceleration is zero.
        let s_star = 2.0 + 5.0 * 1.5;
        assert!(p.accel(5.0, 1e9, Some((s_star, 0.0))).abs() < 1e-9);
    }
}
