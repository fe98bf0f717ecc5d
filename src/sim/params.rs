//! How the closed loop runs ([`SimParams`]: the timeout, completion, stop-sign and
//! front-vehicle rules, the reactive mode of the log replay, Bench2Drive's route criteria) and
//! how an episode ends ([`End`]).

use super::reactive::IdmParams;
use serde::{Deserialize, Serialize};

/// How the closed loop runs: the timeout, completion, stop-sign and front-vehicle rules,
/// whether the replayed vehicles react to the ego, and Bench2Drive's route criteria.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct SimParams {
    /// The episode times out after this factor times the logged duration, plus
    /// `timeout_margin_s` (log replay; the synthetic world times out at synth's time limit).
    pub timeout_factor: f64,
    /// Added to the timeout (s).
    pub timeout_margin_s: f64,
    /// The route counts as completed within this distance of the path's end (m).
    pub completion_tolerance_m: f64,
    /// A stop at a stop sign: speed at or below this (m/s; pdd stats' stop speed) within
    /// `stop_zone_m` before its line.
    pub stop_speed_mps: f64,
    /// The zone before a stop sign's line where the ego must stop (m).
    pub stop_zone_m: f64,
    /// A front vehicle: ahead along the logged path and within this offset across it of the
    /// ego (m; `pdd synth`'s rule).
    pub front_lateral_m: f64,
    /// Vehicles that find the ego ahead of them slow down for it (IDM) instead of replaying
    /// their log through it; off: nuPlan's non-reactive closed loop (log replay only: the
    /// synthetic world always reacts).
    pub reactive: bool,
    /// The car-following model of the reactive mode.
    pub idm: IdmParams,
    /// Agent blocked: slower than this (m/s) for `blocked_time_s` ends the route
    /// (Bench2Drive's `ActorBlockedTest(min_speed=0.1, max_time=60)`).
    pub blocked_speed_mps: f64,
    /// Agent blocked: how long below `blocked_speed_mps` ends the route (s).
    pub blocked_time_s: f64,
    /// Route deviation: this far from the route ends it (m; `InRouteTest(offroad_max=30)`).
    pub offroad_max_m: f64,
    /// Route deviation also when more than `offroad_max_route_pct` % of the route was driven
    /// farther than this from it (m; the leaderboard's half of offroad_max).
    pub offroad_min_m: f64,
    /// Route deviation: the share of the route (%) that may be driven beyond `offroad_min_m`
    /// (the leaderboard's 30 %).
    pub offroad_max_route_pct: f64,
    /// Minimum speed: stretches of the route compared (`MinimumSpeedRouteTest(checkpoints=20)`).
    pub min_speed_checkpoints: usize,
    /// Minimum speed: the surrounding traffic is the moving vehicles within this distance of
    /// the ego heading its way (m; the leaderboard averages all background traffic).
    pub min_speed_radius_m: f64,
    /// Minimum speed's multiplier: none (Bench2Drive marks it unused), or leaderboard 2.0's
    /// 0.7 "decreases" rule.
    #[schemars(example = 0.7)]
    pub min_speed_penalty: Option<f64>,
}

impl Default for SimParams {
    fn default() -> Self {
        SimParams {
            timeout_factor: 2.0,
            timeout_margin_s: 20.0,
            completion_tolerance_m: 1.0,
            stop_speed_mps: 0.3,
            stop_zone_m: 10.0,
            front_lateral_m: 1.75,
            reactive: false,
            idm: IdmParams::default(),
            blocked_speed_mps: 0.1,
            blocked_time_s: 60.0,
            offroad_max_m: 30.0,
            offroad_min_m: 15.0,
            offroad_max_route_pct: 30.0,
            min_speed_checkpoints: 20,
            min_speed_radius_m: 50.0,
            min_speed_penalty: None,
        }
    }
}

impl SimParams {
    /// Checks every parameter, naming the first one out of range.
    pub fn check(&self) -> Result<(), crate::error::ParamError> {
        use crate::error::ensure;
        let nonneg = |x: f64| x.is_finite() && x >= 0.0;
        ensure(nonneg(self.timeout_factor), "sim.timeout_factor", || format!("must be 0 or positive, got {:?}", self.timeout_factor))?;
        ensure(nonneg(self.timeout_margin_s), "sim.timeout_margin_s", || format!("must be 0 or positive, got {:?}", self.timeout_margin_s))?;
        ensure(nonneg(self.completion_tolerance_m), "sim.completion_tolerance_m", || {
            format!("must be 0 or positive, got {:?}", self.completion_tolerance_m)
        })?;
        ensure(nonneg(self.blocked_speed_mps), "sim.blocked_speed_mps", || format!("must be 0 or positive, got {:?}", self.blocked_speed_mps))?;
        ensure(self.blocked_time_s.is_finite() && self.blocked_time_s > 0.0, "sim.blocked_time_s", || {
            format!("must be positive, got {:?}", self.blocked_time_s)
        })?;
        ensure(self.offroad_max_m.is_finite() && self.offroad_max_m > 0.0, "sim.offroad_max_m", || {
            format!("must be positive, got {:?}", self.offroad_max_m)
        })?;
        ensure(nonneg(self.offroad_min_m) && self.offroad_min_m <= self.offroad_max_m, "sim.offroad_min_m", || {
            "must be between 0 and offroad_max_m".into()
        })?;
        ensure(nonneg(self.offroad_max_route_pct), "sim.offroad_max_route_pct", || {
            format!("must be 0 or positive, got {:?}", self.offroad_max_route_pct)
        })?;
        ensure(self.min_speed_checkpoints >= 1, "sim.min_speed_checkpoints", || format!("must be at least 1, got {:?}", self.min_speed_checkpoints))?;
        ensure(nonneg(self.min_speed_radius_m), "sim.min_speed_radius_m", || format!("must be 0 or positive, got {:?}", self.min_speed_radius_m))?;
        ensure(self.min_speed_penalty.is_none_or(|m| (0.0..=1.0).contains(&m)), "sim.min_speed_penalty", || {
            format!("must be in [0, 1], got {:?}", self.min_speed_penalty)
        })
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum End {
    Completed,
    Collision,
    Timeout,
    /// Bench2Drive's agent blocked.
    Blocked,
    /// Bench2Drive's route deviation.
    RouteDeviation,
}
