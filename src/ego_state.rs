//! The ego-state features q_t that the route processor, the policy and the policy's
//! simulator driver share: what they are computed from ([`StateInputs`]: the logged frame, or
//! the simulated ego and its surroundings) and their order ([`STATE`]); and the action a_t.

/// State features (in this order): speed also relative to the speed limit and to the
/// expert's target speed; target points turned into the ego frame.
pub const STATE: [&str; 15] = [
    "speed_mps",
    "speed_over_limit",
    "speed_minus_expert_mps",
    "accel_lon_mps2",
    "accel_lat_mps2",
    "yaw_rate_dps",
    "speed_limit_kmh",
    "target_forward_m",
    "target_left_m",
    "expert_target_speed_mps",
    "front_vehicle_distance_m",
    "front_vehicle_present",
    "headway_s",
    "inverse_ttc_per_s",
    "is_junction",
];
pub const ACTION: [&str; 3] = ["throttle", "brake", "steer"];
/// Distances and headways beyond these caps (or without a front vehicle) read as the cap.
pub const FRONT_CAP_M: f64 = 100.0;
pub const HEADWAY_CAP_S: f64 = 10.0;
pub const INVERSE_TTC_CAP: f64 = 5.0;

/// What the state features of one frame are computed from (NaN where unknown); the
/// dataset loader and the simulator's policy driver both build them here.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateInputs {
    pub speed_mps: f64,
    pub speed_limit_kmh: f64,
    pub expert_target_mps: f64,
    pub accel_lon_mps2: f64,
    pub accel_lat_mps2: f64,
    pub yaw_rate_dps: f64,
    /// The next route target point in the ego frame (x forward, y to the right).
    pub target_point: [f64; 2],
    /// To the front vehicle (NaN: none).
    pub front_distance_m: f64,
    pub headway_s: f64,
    pub ttc_s: f64,
    /// 1 in a junction, 0 outside.
    pub is_junction: f64,
}

impl StateInputs {
    /// The [`STATE`] features, in order.
    pub fn row(&self) -> [f64; 15] {
        let present = self.front_distance_m.is_finite();
        let limit_mps = self.speed_limit_kmh / 3.6;
        [
            self.speed_mps,
            if limit_mps > 0.5 { self.speed_mps / limit_mps } else { f64::NAN },
            self.speed_mps - self.expert_target_mps,
            self.accel_lon_mps2,
            self.accel_lat_mps2,
            self.yaw_rate_dps,
            self.speed_limit_kmh,
            self.target_point[0],
            -self.target_point[1],
            self.expert_target_mps,
            if present { self.front_distance_m.min(FRONT_CAP_M) } else { FRONT_CAP_M },
            if present { 1.0 } else { 0.0 },
            if self.headway_s.is_finite() { self.headway_s.min(HEADWAY_CAP_S) } else { HEADWAY_CAP_S },
            if self.ttc_s.is_finite() && self.ttc_s > 0.0 { (1.0 / self.ttc_s).min(INVERSE_TTC_CAP) } else { 0.0 },
            self.is_junction,
        ]
    }
}
