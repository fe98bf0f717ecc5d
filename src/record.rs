//! The one normalized record of a frame, its actors and its signals, with the derived
//! quantities every later stage shares (ego-frame accelerations, headway, time to
//! collision). Built from the raw serde types; knows nothing of files or Parquet.
//!
//! Column names carry units. Headway and TTC use `distance_to_front_vehicle` as logged
//! (centre to centre, m), the convention of the paper's logger.

use crate::raw::{Actor, FrameAnno};

/// Speeds below this count as standing still for headway (m/s).
pub const MIN_HEADWAY_SPEED_MPS: f64 = 0.5;
/// Closing speeds below this mean "not closing in" for TTC (m/s).
pub const MIN_CLOSING_SPEED_MPS: f64 = 0.1;

/// One row of the `frames` table.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameRecord {
    pub driver_id: String,
    pub route_id: String,
    pub frame: i64,
    pub timestamp_s: f64,
    pub x_m: f64,
    pub y_m: f64,
    pub z_m: f64,
    pub roll_deg: f64,
    pub pitch_deg: f64,
    pub yaw_deg: f64,
    pub vx_mps: f64,
    pub vy_mps: f64,
    pub vz_mps: f64,
    pub speed_mps: f64,
    pub ax_mps2: f64,
    pub ay_mps2: f64,
    pub az_mps2: f64,
    /// Acceleration along the ego's heading.
    pub accel_lon_mps2: f64,
    /// Acceleration to the ego's right.
    pub accel_lat_mps2: f64,
    pub yaw_rate_dps: f64,
    pub throttle: Option<f64>,
    pub brake: Option<f64>,
    pub steer: Option<f64>,
    pub gear: i64,
    pub hand_brake: bool,
    pub reverse: bool,
    pub speed_limit_kmh: f64,
    pub lane_id: i64,
    pub lane_type: String,
    pub lane_width_m: f64,
    pub is_junction: bool,
    pub lane_change_count: i64,
    pub expert_throttle: Option<f64>,
    pub expert_brake: Option<f64>,
    pub expert_steer: Option<f64>,
    pub expert_target_speed_mps: Option<f64>,
    pub target_point_x_m: f64,
    pub target_point_y_m: f64,
    pub target_point_next_x_m: f64,
    pub target_point_next_y_m: f64,
    pub front_vehicle_id: Option<i64>,
    pub front_vehicle_distance_m: Option<f64>,
    pub front_vehicle_speed_mps: Option<f64>,
    /// Time headway: distance to the front vehicle over own speed (null when none or standing).
    pub headway_s: Option<f64>,
    /// Time to collision with the front vehicle (null when not closing in).
    pub ttc_s: Option<f64>,
    pub speed_minus_expert_mps: Option<f64>,
    /// Image path relative to the raw root.
    pub image_path: Option<String>,
    /// Image size from its JPEG header, and its file size.
    pub image_width: Option<i64>,
    pub image_height: Option<i64>,
    pub image_bytes: Option<i64>,
    /// The frame's unknown keys as JSON text.
    pub extra_json: String,
}

/// What an actor row is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActorKind {
    Vehicle,
    Walker,
    Static,
}

impl ActorKind {
    pub fn as_str(self) -> &'static str {
        match self {
            ActorKind::Vehicle => "vehicle",
            ActorKind::Walker => "walker",
            ActorKind::Static => "static",
        }
    }
}

/// One row of the `actors` table.
#[derive(Debug, Clone, PartialEq)]
pub struct ActorRecord {
    pub frame: i64,
    pub actor_id: i64,
    pub kind: ActorKind,
    pub type_id: String,
    pub x_m: f64,
    pub y_m: f64,
    pub z_m: f64,
    pub yaw_deg: f64,
    pub vx_mps: f64,
    pub vy_mps: f64,
    pub vz_mps: f64,
    /// From `velocity` (the logged `speed_kmh` is not trusted).
    pub speed_mps: f64,
    pub extent_x_m: f64,
    pub extent_y_m: f64,
    pub extent_z_m: f64,
    /// Position in the ego frame (x forward, y right).
    pub rel_x_m: f64,
    pub rel_y_m: f64,
    pub distance_m: f64,
}

/// One row of the `signals` table.
#[derive(Debug, Clone, PartialEq)]
pub struct SignalRecord {
    pub frame: i64,
    pub signal_id: i64,
    /// `traffic_light` or `stop_sign`.
    pub kind: &'static str,
    /// Light state; null for stop signs.
    pub state: Option<String>,
    pub x_m: f64,
    pub y_m: f64,
    pub z_m: f64,
    pub distance_m: f64,
    pub affects_ego: bool,
}

fn norm3(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Time headway (s) for a distance and own speed.
pub fn headway_s(distance_m: f64, speed_mps: f64) -> Option<f64> {
    (distance_m >= 0.0 && speed_mps > MIN_HEADWAY_SPEED_MPS).then(|| distance_m / speed_mps)
}

/// Time to collision (s) for a distance and the closing speed (own minus leader's).
pub fn ttc_s(distance_m: f64, closing_mps: f64) -> Option<f64> {
    (distance_m >= 0.0 && closing_mps > MIN_CLOSING_SPEED_MPS).then(|| distance_m / closing_mps)
}

impl FrameRecord {
    /// Normalizes one frame annotation. `image_path` is relative to the raw root.
    pub fn from_anno(driver_id: &str, route_id: &str, a: &FrameAnno, image_path: Option<String>) -> Self {
        let yaw = a.rotation[2].to_radians();
        let (fw, rt) = ([yaw.cos(), yaw.sin()], [-yaw.sin(), yaw.cos()]);
        let acc = a.acceleration;
        let front = a.front_vehicle_info.as_ref().filter(|_| a.distance_to_front_vehicle >= 0.0);
        let front_speed = front.map(|f| norm3(f.velocity));
        let dist = front.map(|_| a.distance_to_front_vehicle);
        let unit = |x: f64| (0.0..=1.0).contains(&x).then_some(x);
        let signed = |x: f64| (-1.0..=1.0).contains(&x).then_some(x);
        FrameRecord {
            driver_id: driver_id.to_string(),
            route_id: route_id.to_string(),
            frame: a.frame,
            timestamp_s: a.timestamp,
            x_m: a.location[0],
            y_m: a.location[1],
            z_m: a.location[2],
            roll_deg: a.rotation[0],
            pitch_deg: a.rotation[1],
            yaw_deg: a.rotation[2],
            vx_mps: a.velocity[0],
            vy_mps: a.velocity[1],
            vz_mps: a.velocity[2],
            speed_mps: a.speed,
            ax_mps2: acc[0],
            ay_mps2: acc[1],
            az_mps2: acc[2],
            accel_lon_mps2: acc[0] * fw[0] + acc[1] * fw[1],
            accel_lat_mps2: acc[0] * rt[0] + acc[1] * rt[1],
            yaw_rate_dps: a.angular_velocity[2],
            throttle: unit(a.control.throttle),
            brake: unit(a.control.brake),
            steer: signed(a.control.steer),
            gear: a.control.gear,
            hand_brake: a.control.hand_brake,
            reverse: a.control.reverse,
            speed_limit_kmh: a.speed_limit,
            lane_id: a.lane_info.lane_id,
            lane_type: a.lane_info.lane_type.clone(),
            lane_width_m: a.lane_info.lane_width,
            is_junction: a.lane_info.is_junction,
            lane_change_count: a.lane_change_count,
            expert_throttle: unit(a.expert.throttle),
            expert_brake: unit(a.expert.brake),
            expert_steer: signed(a.expert.steer),
            expert_target_speed_mps: (a.expert.target_speed >= 0.0).then_some(a.expert.target_speed),
            target_point_x_m: a.target_point[0],
            target_point_y_m: a.target_point[1],
            target_point_next_x_m: a.target_point_next[0],
            target_point_next_y_m: a.target_point_next[1],
            front_vehicle_id: front.map(|f| f.id),
            front_vehicle_distance_m: dist,
            front_vehicle_speed_mps: front_speed,
            headway_s: dist.and_then(|d| headway_s(d, a.speed)),
            ttc_s: dist.zip(front_speed).and_then(|(d, v)| ttc_s(d, a.speed - v)),
            speed_minus_expert_mps: (a.expert.target_speed >= 0.0).then(|| a.speed - a.expert.target_speed),
            image_path,
            image_width: None,
            image_height: None,
            image_bytes: None,
            extra_json: serde_json::to_string(&a.extra).unwrap_or_else(|_| "{}".into()),
        }
    }
}

impl ActorRecord {
    pub fn from_actor(a: &Actor, kind: ActorKind, frame: &FrameAnno) -> Self {
        let l = a.transform.location;
        let v = a.velocity;
        let yaw = frame.rotation[2].to_radians();
        let (dx, dy) = (l.x - frame.location[0], l.y - frame.location[1]);
        ActorRecord {
            frame: frame.frame,
            actor_id: a.id,
            kind,
            type_id: a.type_id.clone(),
            x_m: l.x,
            y_m: l.y,
            z_m: l.z,
            yaw_deg: a.transform.rotation.yaw,
            vx_mps: v.x,
            vy_mps: v.y,
            vz_mps: v.z,
            speed_mps: norm3([v.x, v.y, v.z]),
            extent_x_m: a.bounding_box_extent.x,
            extent_y_m: a.bounding_box_extent.y,
            extent_z_m: a.bounding_box_extent.z,
            rel_x_m: dx * yaw.cos() + dy * yaw.sin(),
            rel_y_m: -dx * yaw.sin() + dy * yaw.cos(),
            distance_m: (dx * dx + dy * dy + (l.z - frame.location[2]).powi(2)).sqrt(),
        }
    }
}

/// Every actor row of a frame: vehicles, walkers, and static objects when logged.
pub fn actors_of(frame: &FrameAnno) -> Vec<ActorRecord> {
    let mut out: Vec<ActorRecord> = frame.other_vehicles.iter().map(|a| ActorRecord::from_actor(a, ActorKind::Vehicle, frame)).collect();
    out.extend(frame.walkers.iter().map(|a| ActorRecord::from_actor(a, ActorKind::Walker, frame)));
    if let Some(list) = frame.extra.get("static_objects").and_then(|v| <Vec<Actor> as serde::Deserialize>::deserialize(v).ok()) {
        out.extend(list.iter().map(|a| ActorRecord::from_actor(a, ActorKind::Static, frame)));
    }
    out
}

/// Every signal row of a frame.
pub fn signals_of(frame: &FrameAnno) -> Vec<SignalRecord> {
    let mut out: Vec<SignalRecord> = frame
        .traffic_lights
        .iter()
        .map(|l| SignalRecord {
            frame: frame.frame,
            signal_id: l.id,
            kind: "traffic_light",
            state: Some(l.state.clone()),
            x_m: l.location.x,
            y_m: l.location.y,
            z_m: l.location.z,
            distance_m: l.distance,
            affects_ego: l.affects_ego,
        })
        .collect();
    out.extend(frame.stop_signs.iter().map(|s| SignalRecord {
        frame: frame.frame,
        signal_id: s.id,
        kind: "stop_sign",
        state: None,
        x_m: s.location.x,
        y_m: s.location.y,
        z_m: s.location.z,
        distance_m: s.distance,
        affects_ego: s.affects_ego,
    }));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headway_and_ttc_follow_their_definitions() {
        assert_eq!(headway_s(20.0, 10.0), Some(2.0));
        assert_eq!(headway_s(20.0, 0.0), None);
        assert_eq!(ttc_s(20.0, 4.0), Some(5.0));
        assert_eq!(ttc_s(20.0, -1.0), None);
        assert_eq!(ttc_s(-1.0, 3.0), None);
    }
}
