//! Infractions and the Bench2Drive route scores of a simulated episode: Driving Score =
//! route completion x the product of the penalty multipliers of its infractions
//! (pedestrian collision 0.5, vehicle 0.6, static 0.65, red light 0.7, stop sign 0.8,
//! timeout 0.7); success = the route completed without any infraction.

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
}

impl InfractionKind {
    /// Bench2Drive's penalty multiplier.
    pub fn penalty(self) -> f64 {
        match self {
            InfractionKind::CollisionPedestrian => 0.5,
            InfractionKind::CollisionVehicle => 0.6,
            InfractionKind::CollisionStatic => 0.65,
            InfractionKind::RedLight => 0.7,
            InfractionKind::StopSign => 0.8,
            InfractionKind::Timeout => 0.7,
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
}

/// Route completion in [0, 1] times the penalty of every infraction.
pub fn driving_score(route_completion: f64, infractions: &[Infraction]) -> f64 {
    route_completion.clamp(0.0, 1.0) * infractions.iter().map(|i| i.kind.penalty()).product::<f64>()
}

/// Completed (to `tolerance`) and free of infractions.
pub fn success(route_completion: f64, infractions: &[Infraction], tolerance: f64) -> bool {
    route_completion >= 1.0 - tolerance && infractions.is_empty()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inf(kind: InfractionKind) -> Infraction {
        Infraction { kind, time_s: 1.0, with_id: None }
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
}
