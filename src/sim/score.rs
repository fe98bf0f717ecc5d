//! Infractions and the Bench2Drive route scores of a simulated episode, as Bench2Drive's
//! leaderboard (its fork of leaderboard 2.0, `statistics_manager.py` and the route
//! criteria of `route_scenario.py`) counts them: Driving Score = route completion × the
//! product of the penalty multipliers (pedestrian collision 0.5, vehicle 0.6, static 0.65,
//! red light 0.7, stop sign 0.8, timeout 0.7; outside route lanes 1 − the share of the
//! completed route driven outside them; minimum speed: no penalty, Bench2Drive marks it
//! `unused`, leaderboard 2.0's `decreases` rule with multiplier 0.7 on request; agent blocked
//! and route deviation end the route without a multiplier); success = the route completed
//! without any infraction other than minimum speed.
//!
//! The multipliers of outside route lanes and of minimum speed are the ones
//! `tests/fixtures/bench2drive/pdm_lite/merged.json` shows for PDM-Lite's records:
//! 4.2775 % outside lanes gives `score_penalty` 0.957225, and minimum-speed events alone
//! leave it at 1.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InfractionKind {
    CollisionPedestrian,
    CollisionVehicle,
    CollisionStatic,
    RedLight,
    StopSign,
    Timeout,
    /// Below the minimum speed for too long (leaderboard's `ActorBlockedTest`); ends the route.
    AgentBlocked,
    /// Left the route's corridor (leaderboard's `InRouteTest`); ends the route.
    RouteDeviation,
    /// Part of the completed route driven outside its lanes (`OutsideRouteLanesTest`).
    OutsideRouteLanes,
    /// A stretch of the route driven slower than the surrounding traffic (`MinimumSpeedRouteTest`).
    MinSpeed,
}

impl InfractionKind {
    /// Bench2Drive's fixed penalty multiplier (1 for the infractions that end the route or
    /// have a percentage instead: [`Infraction::penalty`]).
    pub fn penalty(self) -> f64 {
        match self {
            InfractionKind::CollisionPedestrian => 0.5,
            InfractionKind::CollisionVehicle => 0.6,
            InfractionKind::CollisionStatic => 0.65,
            InfractionKind::RedLight => 0.7,
            InfractionKind::StopSign => 0.8,
            InfractionKind::Timeout => 0.7,
            InfractionKind::AgentBlocked | InfractionKind::RouteDeviation | InfractionKind::OutsideRouteLanes | InfractionKind::MinSpeed => 1.0,
        }
    }

    pub fn is_collision(self) -> bool {
        matches!(self, InfractionKind::CollisionPedestrian | InfractionKind::CollisionVehicle | InfractionKind::CollisionStatic)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Infraction {
    pub kind: InfractionKind,
    pub time_s: f64,
    /// The actor hit, the light or the stop sign.
    pub with_id: Option<i64>,
    /// Outside route lanes: the share of the completed route (%); minimum speed: the ego's
    /// mean speed over the stretch as a percentage of the surrounding traffic's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub percentage: Option<f64>,
    /// The multiplier this infraction applies to the Driving Score.
    #[serde(default = "one")]
    pub penalty: f64,
}

fn one() -> f64 {
    1.0
}

impl Infraction {
    /// An infraction with its kind's fixed multiplier.
    pub fn new(kind: InfractionKind, time_s: f64, with_id: Option<i64>) -> Self {
        Infraction { kind, time_s, with_id, percentage: None, penalty: kind.penalty() }
    }

    /// Outside route lanes for `percentage` % of the completed route: multiplier 1 − % / 100.
    pub fn outside_lanes(time_s: f64, percentage: f64) -> Self {
        let pct = percentage.clamp(0.0, 100.0);
        Infraction { kind: InfractionKind::OutsideRouteLanes, time_s, with_id: None, percentage: Some(pct), penalty: 1.0 - pct / 100.0 }
    }

    /// A stretch at `percentage` % of the traffic's speed; with `multiplier` (leaderboard 2.0:
    /// 0.7) the penalty is 1 − (1 − multiplier) × (100 − %) / 100, without it 1 (Bench2Drive).
    pub fn min_speed(time_s: f64, percentage: f64, multiplier: Option<f64>) -> Self {
        let penalty = multiplier.map_or(1.0, |m| 1.0 - (1.0 - m) * (100.0 - percentage.clamp(0.0, 100.0)) / 100.0);
        Infraction { kind: InfractionKind::MinSpeed, time_s, with_id: None, percentage: Some(percentage), penalty }
    }
}

/// Route completion in [0, 1] times the penalty of every infraction.
pub fn driving_score(route_completion: f64, infractions: &[Infraction]) -> f64 {
    route_completion.clamp(0.0, 1.0) * infractions.iter().map(|i| i.penalty).product::<f64>()
}

/// Completed (to `tolerance`) and free of infractions other than minimum speed (as
/// Bench2Drive counts success).
pub fn success(route_completion: f64, infractions: &[Infraction], tolerance: f64) -> bool {
    route_completion >= 1.0 - tolerance && infractions.iter().all(|i| i.kind == InfractionKind::MinSpeed)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inf(kind: InfractionKind) -> Infraction {
        Infraction::new(kind, 1.0, None)
    }

    #[test]
    fn driving_score_and_success_on_hand_made_episodes() {
        assert_eq!(driving_score(1.0, &[]), 1.0);
        assert!(success(1.0, &[], 0.01));
        // Completed, but ran a red light and a stop sign: 0.7 * 0.8.
        let two = [inf(InfractionKind::RedLight), inf(InfractionKind::StopSign)];
        assert!((driving_score(1.0, &two) - 0.56).abs() < 1e-12);
        assert!(!success(1.0, &two, 0.01));
        // Hit a pedestrian at 40 % of the route: 0.4 * 0.5.
        assert!((driving_score(0.4, &[inf(InfractionKind::CollisionPedestrian)]) - 0.2).abs() < 1e-12);
        // Timed out at 75 %: 0.75 * 0.7, and no success even without other infractions.
        assert!((driving_score(0.75, &[inf(InfractionKind::Timeout)]) - 0.525).abs() < 1e-12);
        assert!(!success(0.75, &[], 0.01));
        for (k, p) in [(InfractionKind::CollisionVehicle, 0.6), (InfractionKind::CollisionStatic, 0.65), (InfractionKind::Timeout, 0.7)] {
            assert_eq!(k.penalty(), p);
        }
    }

    #[test]
    fn percentage_infractions_follow_bench2drive_records() {
        // PDM-Lite's record in the Bench2Drive fixture: 4.2775 % outside route lanes -> 0.957225.
        let i = Infraction::outside_lanes(3.0, 4.2775);
        assert!((driving_score(1.0, &[i.clone()]) - 0.957225).abs() < 1e-9);
        assert!(!success(1.0, &[i], 0.01));
        // Minimum speed: no penalty and still a success (Bench2Drive); 0.7 'decreases' on request.
        let slow = Infraction::min_speed(3.0, 51.42, None);
        assert_eq!(driving_score(1.0, &[slow.clone()]), 1.0);
        assert!(success(1.0, &[slow], 0.01));
        let lb2 = Infraction::min_speed(3.0, 50.0, Some(0.7));
        assert!((lb2.penalty - 0.85).abs() < 1e-12);
        assert_eq!(Infraction::min_speed(3.0, 120.0, Some(0.7)).penalty, 1.0);
        for k in [InfractionKind::AgentBlocked, InfractionKind::RouteDeviation] {
            assert_eq!(driving_score(0.5, &[inf(k)]), 0.5);
            assert!(!success(1.0, &[inf(k)], 0.01));
        }
    }
}
