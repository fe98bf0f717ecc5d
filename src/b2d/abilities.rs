//! Bench2Drive's five abilities and the CARLA scenario types each one scores (the lists of
//! Bench2Drive's `ability_benchmark.py`, with the scenario names spelled as in its route
//! files). A scenario can belong to two abilities.

use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
pub enum Ability {
    Overtaking,
    Merging,
    EmergencyBrake,
    GiveWay,
    TrafficSigns,
}

impl Ability {
    pub const ALL: [Ability; 5] = [Ability::Overtaking, Ability::Merging, Ability::EmergencyBrake, Ability::GiveWay, Ability::TrafficSigns];

    pub fn as_str(self) -> &'static str {
        match self {
            Ability::Overtaking => "Overtaking",
            Ability::Merging => "Merging",
            Ability::EmergencyBrake => "Emergency_Brake",
            Ability::GiveWay => "Give_Way",
            Ability::TrafficSigns => "Traffic_Signs",
        }
    }

    pub fn scenarios(self) -> &'static [&'static str] {
        match self {
            Ability::Overtaking => &[
                "Accident",
                "AccidentTwoWays",
                "ConstructionObstacle",
                "ConstructionObstacleTwoWays",
                "HazardAtSideLaneTwoWays",
                "HazardAtSideLane",
                "ParkedObstacleTwoWays",
                "ParkedObstacle",
                "VehicleOpensDoorTwoWays",
            ],
            Ability::Merging => &[
                "CrossingBicycleFlow",
                "EnterActorFlow",
                "HighwayExit",
                "InterurbanActorFlow",
                "HighwayCutIn",
                "InterurbanAdvancedActorFlow",
                "MergerIntoSlowTrafficV2",
                "MergerIntoSlowTraffic",
                "NonSignalizedJunctionLeftTurn",
                "NonSignalizedJunctionRightTurn",
                "NonSignalizedJunctionLeftTurnEnterFlow",
                "ParkingExit",
                "SequentialLaneChange",
                "SignalizedJunctionLeftTurn",
                "SignalizedJunctionRightTurn",
                "SignalizedJunctionLeftTurnEnterFlow",
            ],
            Ability::EmergencyBrake => &[
                "BlockedIntersection",
                "DynamicObjectCrossing",
                "HardBreakRoute",
                "OppositeVehicleTakingPriority",
                "OppositeVehicleRunningRedLight",
                "ParkingCutIn",
                "PedestrianCrossing",
                "ParkingCrossingPedestrian",
                "StaticCutIn",
                "VehicleTurningRoute",
                "VehicleTurningRoutePedestrian",
                "ControlLoss",
            ],
            Ability::GiveWay => &["InvadingTurn", "YieldToEmergencyVehicle"],
            Ability::TrafficSigns => &[
                "BlockedIntersection",
                "OppositeVehicleTakingPriority",
                "OppositeVehicleRunningRedLight",
                "PedestrianCrossing",
                "VehicleTurningRoute",
                "VehicleTurningRoutePedestrian",
                "EnterActorFlow",
                "CrossingBicycleFlow",
                "NonSignalizedJunctionLeftTurn",
                "NonSignalizedJunctionRightTurn",
                "NonSignalizedJunctionLeftTurnEnterFlow",
                "SignalizedJunctionLeftTurn",
                "SignalizedJunctionRightTurn",
                "SignalizedJunctionLeftTurnEnterFlow",
                "T_Junction",
                "VanillaNonSignalizedTurn",
                "VanillaSignalizedTurnEncounterGreenLight",
                "VanillaSignalizedTurnEncounterRedLight",
                "VanillaNonSignalizedTurnEncounterStopsign",
            ],
        }
    }
}

/// The abilities a scenario type counts towards.
pub fn abilities_of(scenario_type: &str) -> Vec<Ability> {
    Ability::ALL.into_iter().filter(|a| a.scenarios().contains(&scenario_type)).collect()
}
