//! The one normalized record of a frame, its actors and its signals, with the derived
//! quantities every later stage shares (ego-frame accelerations, headway, time to
//! collision). Built from the raw serde types; knows nothing of files or Parquet.
//!
//! Column names carry units. Headway and TTC use `distance_to_front_vehicle` as logged
//! (centre to centre, m), the convention of the paper's logger.

use crate::raw::{Actor, Control, ExpertControl, FrameAnno, FrontVehicleInfo, LaneInfo, StopSign, TrafficLight};

/// Speeds below this count as standing still for headway (m/s).
pub const MIN_HEADWAY_SPEED_MPS: f64 = 0.5;
/// Closing speeds below this mean "not closing in" for TTC (m/s).
pub const MIN_CLOSING_SPEED_MPS: f64 = 0.1;

/// One row of the `frames` table (its driver and route are the partition it is written to).
#[derive(Debug, Clone, PartialEq)]
pub struct FrameRecord {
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
    pub gear: Option<i64>,
    pub hand_brake: Option<bool>,
    pub reverse: Option<bool>,
    pub speed_limit_kmh: Option<f64>,
    pub lane_id: Option<i64>,
    pub lane_type: Option<String>,
    pub lane_width_m: Option<f64>,
    pub is_junction: Option<bool>,
    pub lane_change_count: Option<i64>,
    pub expert_throttle: Option<f64>,
    pub expert_brake: Option<f64>,
    pub expert_steer: Option<f64>,
    pub expert_target_speed_mps: Option<f64>,
    pub target_point_x_m: Option<f64>,
    pub target_point_y_m: Option<f64>,
    pub target_point_next_x_m: Option<f64>,
    pub target_point_next_y_m: Option<f64>,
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

/// What an actor is: the list it is logged in (`other_vehicles`, `walkers`, the
/// `static_objects` extra), the `kind` column of the actors table, and what the simulator
/// collides with. The one actor category type of pdd.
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

    /// The kind of an actors-table row: its `kind` column, except that a CARLA `static.*`
    /// blueprint is static whichever list a logger put it in.
    pub fn of_row(kind: &str, type_id: &str) -> ActorKind {
        match kind {
            "walker" => ActorKind::Walker,
            "static" => ActorKind::Static,
            _ if type_id.starts_with("static.") => ActorKind::Static,
            _ => ActorKind::Vehicle,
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

/// Everything a source may know about one frame; what it lacks stays `None` and becomes null.
#[derive(Debug, Clone, Copy)]
pub struct FrameParts<'a> {
    pub frame: i64,
    pub timestamp_s: f64,
    pub location: [f64; 3],
    pub rotation: [f64; 3],
    pub velocity: [f64; 3],
    pub acceleration: [f64; 3],
    pub angular_velocity: [f64; 3],
    pub speed_mps: f64,
    pub speed_limit_kmh: Option<f64>,
    pub lane: Option<&'a LaneInfo>,
    pub lane_change_count: Option<i64>,
    pub control: Option<&'a Control>,
    pub expert: Option<&'a ExpertControl>,
    pub targets: Option<([f64; 2], [f64; 2])>,
    pub distance_to_front_vehicle: Option<f64>,
    pub front_vehicle: Option<&'a FrontVehicleInfo>,
    pub extra: &'a serde_json::Map<String, serde_json::Value>,
}

impl FrameRecord {
    /// Normalizes one frame annotation. `image_path` is relative to the raw root.
    pub fn from_anno(a: &FrameAnno, image_path: Option<String>) -> Self {
        let parts = FrameParts {
            frame: a.frame,
            timestamp_s: a.timestamp,
            location: a.location,
            rotation: a.rotation,
            velocity: a.velocity,
            acceleration: a.acceleration,
            angular_velocity: a.angular_velocity,
            speed_mps: a.speed,
            speed_limit_kmh: Some(a.speed_limit),
            lane: Some(&a.lane_info),
            lane_change_count: Some(a.lane_change_count),
            control: Some(&a.control),
            expert: Some(&a.expert),
            targets: Some((a.target_point, a.target_point_next)),
            distance_to_front_vehicle: Some(a.distance_to_front_vehicle),
            front_vehicle: a.front_vehicle_info.as_ref(),
            extra: &a.extra,
        };
        Self::from_parts(&parts, image_path)
    }

    /// Normalizes what a source knows of a frame, deriving ego-frame accelerations,
    /// headway and time to collision.
    pub fn from_parts(p: &FrameParts, image_path: Option<String>) -> Self {
        let yaw = p.rotation[2].to_radians();
        let (fw, rt) = ([yaw.cos(), yaw.sin()], [-yaw.sin(), yaw.cos()]);
        let acc = p.acceleration;
        let dist = p.distance_to_front_vehicle.filter(|d| *d >= 0.0);
        let front = p.front_vehicle.filter(|_| dist.is_some());
        let front_speed = front.map(|f| norm3(f.velocity));
        let dist = front.and(dist);
        let unit = |x: f64| (0.0..=1.0).contains(&x).then_some(x);
        let signed = |x: f64| (-1.0..=1.0).contains(&x).then_some(x);
        let target = p.expert.map(|e| e.target_speed).filter(|t| *t >= 0.0);
        FrameRecord {
            frame: p.frame,
            timestamp_s: p.timestamp_s,
            x_m: p.location[0],
            y_m: p.location[1],
            z_m: p.location[2],
            roll_deg: p.rotation[0],
            pitch_deg: p.rotation[1],
            yaw_deg: p.rotation[2],
            vx_mps: p.velocity[0],
            vy_mps: p.velocity[1],
            vz_mps: p.velocity[2],
            speed_mps: p.speed_mps,
            ax_mps2: acc[0],
            ay_mps2: acc[1],
            az_mps2: acc[2],
            accel_lon_mps2: acc[0] * fw[0] + acc[1] * fw[1],
            accel_lat_mps2: acc[0] * rt[0] + acc[1] * rt[1],
            yaw_rate_dps: p.angular_velocity[2],
            throttle: p.control.and_then(|c| unit(c.throttle)),
            brake: p.control.and_then(|c| unit(c.brake)),
            steer: p.control.and_then(|c| signed(c.steer)),
            gear: p.control.map(|c| c.gear),
            hand_brake: p.control.map(|c| c.hand_brake),
            reverse: p.control.map(|c| c.reverse),
            speed_limit_kmh: p.speed_limit_kmh,
            lane_id: p.lane.map(|l| l.lane_id),
            lane_type: p.lane.map(|l| l.lane_type.clone()),
            lane_width_m: p.lane.map(|l| l.lane_width),
            is_junction: p.lane.map(|l| l.is_junction),
            lane_change_count: p.lane_change_count,
            expert_throttle: p.expert.and_then(|e| unit(e.throttle)),
            expert_brake: p.expert.and_then(|e| unit(e.brake)),
            expert_steer: p.expert.and_then(|e| signed(e.steer)),
            expert_target_speed_mps: target,
            target_point_x_m: p.targets.map(|t| t.0[0]),
            target_point_y_m: p.targets.map(|t| t.0[1]),
            target_point_next_x_m: p.targets.map(|t| t.1[0]),
            target_point_next_y_m: p.targets.map(|t| t.1[1]),
            front_vehicle_id: front.map(|f| f.id),
            front_vehicle_distance_m: dist,
            front_vehicle_speed_mps: front_speed,
            headway_s: dist.and_then(|d| headway_s(d, p.speed_mps)),
            ttc_s: dist.zip(front_speed).and_then(|(d, v)| ttc_s(d, p.speed_mps - v)),
            speed_minus_expert_mps: target.map(|t| p.speed_mps - t),
            image_path,
            image_width: None,
            image_height: None,
            image_bytes: None,
            extra_json: serde_json::to_string(p.extra).unwrap_or_else(|_| "{}".into()),
        }
    }
}

impl ActorRecord {
    /// An actor row; `ego` is the ego's `(frame, location, yaw_deg)`.
    pub fn from_actor(a: &Actor, kind: ActorKind, ego: (i64, [f64; 3], f64)) -> Self {
        let (frame, loc, yaw_deg) = ego;
        let l = a.transform.location;
        let v = a.velocity;
        let yaw = yaw_deg.to_radians();
        let (dx, dy) = (l.x - loc[0], l.y - loc[1]);
        ActorRecord {
            frame,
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
            distance_m: (dx * dx + dy * dy + (l.z - loc[2]).powi(2)).sqrt(),
        }
    }
}

/// Every actor row of a frame: vehicles, walkers, and static objects when logged.
pub fn actors_of(frame: &FrameAnno) -> Vec<ActorRecord> {
    actor_rows((frame.frame, frame.location, frame.rotation[2]), &frame.other_vehicles, &frame.walkers, &frame.extra)
}

/// Actor rows from the lists a source logs; `static_objects` is read from `extra` when present.
pub fn actor_rows(
    ego: (i64, [f64; 3], f64),
    vehicles: &[Actor],
    walkers: &[Actor],
    extra: &serde_json::Map<String, serde_json::Value>,
) -> Vec<ActorRecord> {
    let mut out: Vec<ActorRecord> = vehicles.iter().map(|a| ActorRecord::from_actor(a, ActorKind::Vehicle, ego)).collect();
    out.extend(walkers.iter().map(|a| ActorRecord::from_actor(a, ActorKind::Walker, ego)));
    if let Some(list) = extra.get("static_objects").and_then(|v| <Vec<Actor> as serde::Deserialize>::deserialize(v).ok()) {
        out.extend(list.iter().map(|a| ActorRecord::from_actor(a, ActorKind::Static, ego)));
    }
    out
}

/// Every signal row of a frame.
pub fn signals_of(frame: &FrameAnno) -> Vec<SignalRecord> {
    signal_rows(frame.frame, &frame.traffic_lights, &frame.stop_signs)
}

/// Signal rows from the lists a source logs.
pub fn signal_rows(frame: i64, lights: &[TrafficLight], stops: &[StopSign]) -> Vec<SignalRecord> {
    let mut out: Vec<SignalRecord> = lights
        .iter()
        .map(|l| SignalRecord {
            frame,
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
    out.extend(stops.iter().map(|s| SignalRecord {
        frame,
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
