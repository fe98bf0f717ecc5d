//! `anno/NNNN.json`: the annotation of one frame, with the keys of the paper's logging
//! code. Vectors are `[x, y, z]` lists in the CARLA world frame, rotations
//! `[roll, pitch, yaw]` in degrees. Actor entries use CARLA's dict form
//! (`{"x","y","z"}`), as the original logger writes them.

use super::extra::deserialize_with_extra;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// A CARLA `Vector3D` / `Location` in dict form.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Xyz {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// A CARLA `Rotation` in dict form (degrees).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rotation {
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActorTransform {
    pub location: Xyz,
    pub rotation: Rotation,
}

/// One entry of `other_vehicles`, `walkers` (and the pdd extension `static_objects`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Actor {
    pub id: i64,
    /// CARLA blueprint id, e.g. `vehicle.lincoln.mkz_2020`, `walker.pedestrian.0012`.
    #[serde(rename = "type")]
    pub type_id: String,
    /// Named km/h, but the original logger stores m/s here for vehicles: never trust it,
    /// derive speeds from `velocity`.
    pub speed_kmh: f64,
    pub transform: ActorTransform,
    /// m/s, world frame.
    pub velocity: Xyz,
    /// Half sizes of the bounding box (m).
    pub bounding_box_extent: Xyz,
    /// Keys this version does not know; kept verbatim.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

deserialize_with_extra!(Actor, "an actor object", required { id, speed_kmh, transform, velocity, bounding_box_extent }, defaulted {}, renamed { type_id = "type" });

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrontVehicleInfo {
    pub id: i64,
    #[serde(rename = "type")]
    pub type_id: String,
    pub location: [f64; 3],
    pub velocity: [f64; 3],
    pub speed_kmh: f64,
    /// CARLA color attribute, `"r,g,b"`.
    pub color: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaneInfo {
    /// OpenDRIVE lane id (sign gives the direction relative to the road reference line).
    pub lane_id: i64,
    /// OpenDRIVE lane type, e.g. `Driving`.
    pub lane_type: String,
    /// Lane width (m).
    pub lane_width: f64,
    pub is_junction: bool,
}

/// The human's control (CARLA `VehicleControl`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Control {
    /// [0, 1]
    pub throttle: f64,
    /// [0, 1]
    pub brake: f64,
    /// [-1, 1], positive steers right.
    pub steer: f64,
    pub gear: i64,
    pub hand_brake: bool,
    pub reverse: bool,
}

/// PDM-Lite's privileged control and target speed (m/s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExpertControl {
    pub throttle: f64,
    pub brake: f64,
    pub steer: f64,
    pub target_speed: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrafficLight {
    pub id: i64,
    /// `Red`, `Yellow`, `Green`, `Off` or `Unknown`.
    pub state: String,
    pub location: Xyz,
    /// Distance from the ego (m).
    pub distance: f64,
    pub affects_ego: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StopSign {
    pub id: i64,
    pub location: Xyz,
    pub distance: f64,
    pub affects_ego: bool,
}

/// One frame's annotation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameAnno {
    pub frame: i64,
    /// Seconds since the start of the route.
    pub timestamp: f64,
    /// m, world frame.
    pub location: [f64; 3],
    /// `[roll, pitch, yaw]`, degrees.
    pub rotation: [f64; 3],
    /// m/s, world frame.
    pub velocity: [f64; 3],
    /// m/s², world frame.
    pub acceleration: [f64; 3],
    /// deg/s, as CARLA reports it.
    pub angular_velocity: [f64; 3],
    pub forward_vector: [f64; 3],
    pub right_vector: [f64; 3],
    /// m/s.
    pub speed: f64,
    /// km/h, as CARLA's `get_speed_limit` returns it.
    pub speed_limit: f64,
    pub lane_info: LaneInfo,
    /// Lane changes since the start of the route.
    pub lane_change_count: i64,
    pub control: Control,
    pub expert: ExpertControl,
    /// Next route target point `[x, y]` in the ego frame (x forward, y right), m.
    pub target_point: [f64; 2],
    /// The one after it.
    pub target_point_next: [f64; 2],
    /// m, -1.0 when there is no front vehicle.
    pub distance_to_front_vehicle: f64,
    pub front_vehicle_info: Option<FrontVehicleInfo>,
    pub other_vehicles: Vec<Actor>,
    pub walkers: Vec<Actor>,
    pub traffic_lights: Vec<TrafficLight>,
    pub stop_signs: Vec<StopSign>,
    /// Keys this version does not know; kept verbatim.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

deserialize_with_extra!(
    FrameAnno,
    "a frame annotation object",
    required {
        frame,
        timestamp,
        location,
        rotation,
        velocity,
        acceleration,
        angular_velocity,
        forward_vector,
        right_vector,
        speed,
        speed_limit,
        lane_info,
        lane_change_count,
        control,
        expert,
        target_point,
        target_point_next,
        distance_to_front_vehicle,
        other_vehicles,
        walkers,
        traffic_lights,
        stop_signs,
    },
    defaulted { front_vehicle_info }
);
