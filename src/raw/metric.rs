//! The `dmw-metric` layout: roll-out logs of the paper's CARLA agent. A run folder holds
//! `metric/metric_info.json`, one JSON object keyed by step number whose values carry the
//! ego keys of the raw format plus lane and front-vehicle information and the other
//! vehicles. Everything but the ego kinematics is optional here.

use super::extra::deserialize_with_extra;
use super::frame::{Actor, Control, ExpertControl, FrontVehicleInfo, LaneInfo, StopSign, TrafficLight};
use serde::Serialize;
use serde_json::{Map, Value};

/// Path of the log inside a run folder.
pub const METRIC_FILE: &str = "metric/metric_info.json";

/// One step of `metric_info.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MetricStep {
    pub location: [f64; 3],
    pub rotation: [f64; 3],
    pub velocity: [f64; 3],
    pub acceleration: [f64; 3],
    pub angular_velocity: [f64; 3],
    pub speed: f64,
    pub timestamp: Option<f64>,
    pub speed_limit: Option<f64>,
    pub lane_info: Option<LaneInfo>,
    pub lane_change_count: Option<i64>,
    pub distance_to_front_vehicle: Option<f64>,
    pub front_vehicle_info: Option<FrontVehicleInfo>,
    pub other_vehicles: Vec<Actor>,
    pub walkers: Vec<Actor>,
    pub traffic_lights: Vec<TrafficLight>,
    pub stop_signs: Vec<StopSign>,
    pub control: Option<Control>,
    pub expert: Option<ExpertControl>,
    pub target_point: Option<[f64; 2]>,
    pub target_point_next: Option<[f64; 2]>,
    /// Keys this version does not know (forward_vector, right_vector, ...); kept verbatim.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

deserialize_with_extra!(
    MetricStep,
    "a metric step object",
    required { location, rotation, velocity, acceleration, angular_velocity, speed },
    defaulted {
        timestamp,
        speed_limit,
        lane_info,
        lane_change_count,
        distance_to_front_vehicle,
        front_vehicle_info,
        other_vehicles,
        walkers,
        traffic_lights,
        stop_signs,
        control,
        expert,
        target_point,
        target_point_next,
    }
);
