//! The `dmw-metric` layout: roll-out logs of the paper's CARLA agent. A run folder holds
//! `metric/metric_info.json`, one JSON object keyed by step number whose values carry the
//! ego keys of the raw format plus lane and front-vehicle information and the other
//! vehicles. Everything but the ego kinematics is optional here.

use super::frame::{Actor, Control, ExpertControl, FrontVehicleInfo, LaneInfo, StopSign, TrafficLight};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// Path of the log inside a run folder.
pub const METRIC_FILE: &str = "metric/metric_info.json";

/// One step of `metric_info.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricStep {
    pub location: [f64; 3],
    pub rotation: [f64; 3],
    pub velocity: [f64; 3],
    pub acceleration: [f64; 3],
    pub angular_velocity: [f64; 3],
    pub speed: f64,
    #[serde(default)]
    pub timestamp: Option<f64>,
    #[serde(default)]
    pub speed_limit: Option<f64>,
    #[serde(default)]
    pub lane_info: Option<LaneInfo>,
    #[serde(default)]
    pub lane_change_count: Option<i64>,
    #[serde(default)]
    pub distance_to_front_vehicle: Option<f64>,
    #[serde(default)]
    pub front_vehicle_info: Option<FrontVehicleInfo>,
    #[serde(default)]
    pub other_vehicles: Vec<Actor>,
    #[serde(default)]
    pub walkers: Vec<Actor>,
    #[serde(default)]
    pub traffic_lights: Vec<TrafficLight>,
    #[serde(default)]
    pub stop_signs: Vec<StopSign>,
    #[serde(default)]
    pub control: Option<Control>,
    #[serde(default)]
    pub expert: Option<ExpertControl>,
    #[serde(default)]
    pub target_point: Option<[f64; 2]>,
    #[serde(default)]
    pub target_point_next: Option<[f64; 2]>,
    /// Keys this version does not know (forward_vector, right_vector, ...); kept verbatim.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}
