//! The 20 PDD routes: one per CARLA scenario of the paper's appendix, grouped into the
//! four scenario types, with Bench2Drive's ability names beside them. This table is the
//! one place that knows which scenario belongs to which type.

use serde::{Deserialize, Serialize};
use std::fmt;

/// The paper's four scenario types.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScenarioType {
    Overtaking,
    Merging,
    EmergencyBrake,
    TrafficSign,
}

impl ScenarioType {
    pub const ALL: [ScenarioType; 4] = [ScenarioType::Overtaking, ScenarioType::Merging, ScenarioType::EmergencyBrake, ScenarioType::TrafficSign];

    /// The name used in `route.json` and in every output (`overtaking`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            ScenarioType::Overtaking => "overtaking",
            ScenarioType::Merging => "merging",
            ScenarioType::EmergencyBrake => "emergency_brake",
            ScenarioType::TrafficSign => "traffic_sign",
        }
    }

    /// Bench2Drive's ability name for this type.
    pub fn bench2drive_ability(self) -> &'static str {
        match self {
            ScenarioType::Overtaking => "Overtaking",
            ScenarioType::Merging => "Merging",
            ScenarioType::EmergencyBrake => "Emergency_Brake",
            ScenarioType::TrafficSign => "Traffic_Signs",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.as_str() == s)
    }
}

impl fmt::Display for ScenarioType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One PDD route.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RouteSpec {
    /// Route id used in the raw layout (`R01` ... `R20`).
    pub route_id: &'static str,
    /// CARLA scenario name.
    pub scenario: &'static str,
    pub scenario_type: ScenarioType,
    /// CARLA weather preset the route is driven in.
    pub weather: &'static str,
}

use ScenarioType::*;

/// The PDD routes, in route-id order.
pub const ROUTES: [RouteSpec; 20] = [
    RouteSpec { route_id: "R01", scenario: "Accident", scenario_type: Overtaking, weather: "ClearNoon" },
    RouteSpec { route_id: "R02", scenario: "ParkedObstacle", scenario_type: Overtaking, weather: "CloudyNoon" },
    RouteSpec { route_id: "R03", scenario: "ConstructionObstacle", scenario_type: Overtaking, weather: "WetNoon" },
    RouteSpec { route_id: "R04", scenario: "HazardAtSideLane", scenario_type: Overtaking, weather: "ClearSunset" },
    RouteSpec { route_id: "R05", scenario: "VehicleOpensDoorTwoWays", scenario_type: Overtaking, weather: "CloudySunset" },
    RouteSpec { route_id: "R06", scenario: "CrossingBicycleFlow", scenario_type: Merging, weather: "ClearNoon" },
    RouteSpec { route_id: "R07", scenario: "EnterActorFlow", scenario_type: Merging, weather: "WetCloudyNoon" },
    RouteSpec { route_id: "R08", scenario: "HighwayExit", scenario_type: Merging, weather: "ClearNoon" },
    RouteSpec { route_id: "R09", scenario: "InterurbanActorFlow", scenario_type: Merging, weather: "CloudySunset" },
    RouteSpec { route_id: "R10", scenario: "MergerIntoSlowTraffic", scenario_type: Merging, weather: "MidRainyNoon" },
    RouteSpec { route_id: "R11", scenario: "BlockedIntersection", scenario_type: EmergencyBrake, weather: "ClearNight" },
    RouteSpec { route_id: "R12", scenario: "DynamicObjectCrossing", scenario_type: EmergencyBrake, weather: "CloudyNoon" },
    RouteSpec { route_id: "R13", scenario: "ParkingCutIn", scenario_type: EmergencyBrake, weather: "ClearNoon" },
    RouteSpec { route_id: "R14", scenario: "StaticCutIn", scenario_type: EmergencyBrake, weather: "WetSunset" },
    RouteSpec { route_id: "R15", scenario: "ControlLoss", scenario_type: EmergencyBrake, weather: "HardRainNoon" },
    RouteSpec { route_id: "R16", scenario: "SignalizedJunctionLeftTurn", scenario_type: TrafficSign, weather: "ClearNoon" },
    RouteSpec { route_id: "R17", scenario: "NonSignalizedJunctionLeftTurn", scenario_type: TrafficSign, weather: "CloudyNoon" },
    RouteSpec { route_id: "R18", scenario: "NonSignalizedJunctionRightTurn", scenario_type: TrafficSign, weather: "ClearSunset" },
    RouteSpec { route_id: "R19", scenario: "SignalizedJunctionRightTurn", scenario_type: TrafficSign, weather: "CloudyNight" },
    RouteSpec { route_id: "R20", scenario: "VanillaNonSignalizedTurn", scenario_type: TrafficSign, weather: "WetNoon" },
];

/// The scenario type of a CARLA scenario name (also accepts Bench2Drive's `Name_N` form).
pub fn scenario_type_of(scenario: &str) -> Option<ScenarioType> {
    let base = scenario.rsplit_once('_').filter(|(_, n)| n.chars().all(|c| c.is_ascii_digit())).map_or(scenario, |(b, _)| b);
    ROUTES.iter().find(|r| r.scenario == base).map(|r| r.scenario_type)
}

pub fn route_by_id(route_id: &str) -> Option<&'static RouteSpec> {
    ROUTES.iter().find(|r| r.route_id == route_id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn five_routes_per_type_and_names_resolve() {
        for t in ScenarioType::ALL {
            assert_eq!(ROUTES.iter().filter(|r| r.scenario_type == t).count(), 5, "{t}");
            assert_eq!(ScenarioType::parse(t.as_str()), Some(t));
        }
        assert_eq!(scenario_type_of("SignalizedJunctionRightTurn_1"), Some(TrafficSign));
        assert_eq!(scenario_type_of("StaticCutIn"), Some(EmergencyBrake));
        assert_eq!(scenario_type_of("Unknown"), None);
    }
}
