//! The vehicle model shared by `synth` and the simulator: a kinematic bicycle model with
//! a simple longitudinal powertrain, plus IDM car following and the curvature-to-steer
//! mapping that driver models build on.
//!
//! Conventions: CARLA world frame, yaw in radians internally, positive steer turns right
//! (yaw grows), speeds in m/s, accelerations in m/s².

use crate::geometry::{forward, right, P2};

/// Physics substeps per 5 Hz frame, in `pdd synth` and `pdd sim` alike.
pub const SUBSTEPS_PER_FRAME: usize = 4;

/// Physical parameters of the ego vehicle (defaults: a mid-size sedan like CARLA's Lincoln MKZ).
#[derive(Debug, Clone, Copy)]
pub struct VehicleParams {
    pub wheelbase_m: f64,
    /// Front wheel angle at steer = 1 (degrees).
    pub max_wheel_angle_deg: f64,
    /// Acceleration at full throttle and low speed.
    pub max_accel_mps2: f64,
    /// Deceleration at full brake.
    pub max_decel_mps2: f64,
    /// Aerodynamic drag per speed squared (1/m).
    pub drag_per_m: f64,
    /// Rolling resistance while moving (m/s²).
    pub rolling_mps2: f64,
    /// Half length / half width of the body (m).
    pub half_length_m: f64,
    pub half_width_m: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            wheelbase_m: 2.875,
            max_wheel_angle_deg: 70.0,
            max_accel_mps2: 4.0,
            max_decel_mps2: 8.0,
            drag_per_m: 0.0004,
            rolling_mps2: 0.08,
            half_length_m: 2.45,
            half_width_m: 1.05,
        }
    }
}

/// Planar state of the ego vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleState {
    pub pos: P2,
    pub yaw_rad: f64,
    /// Forward speed (m/s), never negative.
    pub speed_mps: f64,
}

/// Pedal commands held over one control interval.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pedals {
    pub throttle: f64,
    pub brake: f64,
    pub steer: f64,
}

impl VehicleParams {
    /// Resistance (drag + rolling) at speed `v`.
    fn resistance(&self, v: f64) -> f64 {
        self.drag_per_m * v * v + if v > 0.05 { self.rolling_mps2 } else { 0.0 }
    }

    /// Full-throttle acceleration falls off with speed like a real powertrain.
    fn throttle_gain(&self, v: f64) -> f64 {
        self.max_accel_mps2 * (1.0 - v / 60.0).max(0.2)
    }

    /// Longitudinal acceleration that the pedals produce at speed `v` (before the v >= 0 clamp).
    pub fn accel_from_pedals(&self, throttle: f64, brake: f64, v: f64) -> f64 {
        let a = throttle * self.throttle_gain(v) - brake * self.max_decel_mps2 - self.resistance(v);
        if v <= 0.0 {
            a.max(0.0)
        } else {
            a
        }
    }

    /// Pedals (throttle, brake) that produce acceleration `a` at speed `v`, clamped to [0, 1].
    pub fn pedals_for_accel(&self, a: f64, v: f64) -> (f64, f64) {
        let need = a + self.resistance(v);
        if need >= 0.0 {
            ((need / self.throttle_gain(v)).clamp(0.0, 1.0), 0.0)
        } else {
            (0.0, (-need / self.max_decel_mps2).clamp(0.0, 1.0))
        }
    }

    /// Front wheel angle (rad) for a normalized steer command.
    pub fn wheel_angle(&self, steer: f64) -> f64 {
        steer.clamp(-1.0, 1.0) * self.max_wheel_angle_deg.to_radians()
    }

    /// Yaw rate (rad/s) of the bicycle model.
    pub fn yaw_rate(&self, steer: f64, v: f64) -> f64 {
        v / self.wheelbase_m * self.wheel_angle(steer).tan()
    }

    /// Curvature (1/m, positive to the right) the bicycle model follows at a normalized steer
    /// command: the inverse of [`Self::steer_for_curvature`].
    pub fn curvature(&self, steer: f64) -> f64 {
        self.wheel_angle(steer).tan() / self.wheelbase_m
    }

    /// Normalized steer that makes the bicycle model follow curvature `k` (1/m).
    pub fn steer_for_curvature(&self, k: f64) -> f64 {
        ((k * self.wheelbase_m).atan() / self.max_wheel_angle_deg.to_radians()).clamp(-1.0, 1.0)
    }

    /// Advances the state by `dt` with pedals held, plus an external yaw-rate disturbance
    /// (rad/s, e.g. a slippery road). Semi-implicit: speed first, then pose with the mean speed.
    pub fn step(&self, s: VehicleState, p: Pedals, yaw_disturbance: f64, dt: f64) -> VehicleState {
        let a = self.accel_from_pedals(p.throttle, p.brake, s.speed_mps);
        let v1 = (s.speed_mps + a * dt).max(0.0);
        let vm = 0.5 * (s.speed_mps + v1);
        let w = self.yaw_rate(p.steer, vm) + yaw_disturbance * (vm / (vm + 1.0));
        let ym = s.yaw_rad + 0.5 * w * dt;
        VehicleState { pos: [s.pos[0] + vm * dt * ym.cos(), s.pos[1] + vm * dt * ym.sin()], yaw_rad: s.yaw_rad + w * dt, speed_mps: v1 }
    }

    /// Advances the state by one frame interval `dt` with pedals held, in
    /// [`SUBSTEPS_PER_FRAME`] substeps, as the simulator does.
    pub fn step_frame(&self, s: VehicleState, p: Pedals, dt: f64) -> VehicleState {
        (0..SUBSTEPS_PER_FRAME).fold(s, |s, _| self.step(s, p, 0.0, dt / SUBSTEPS_PER_FRAME as f64))
    }

    /// World-frame velocity vector.
    pub fn velocity(&self, s: &VehicleState) -> P2 {
        let f = forward(s.yaw_rad);
        [f[0] * s.speed_mps, f[1] * s.speed_mps]
    }

    /// Instantaneous world-frame acceleration: longitudinal plus centripetal (v·ω to the right).
    pub fn acceleration(&self, s: &VehicleState, a_lon: f64, yaw_rate: f64) -> P2 {
        let (f, r) = (forward(s.yaw_rad), right(s.yaw_rad));
        let a_lat = s.speed_mps * yaw_rate;
        [f[0] * a_lon + r[0] * a_lat, f[1] * a_lon + r[1] * a_lat]
    }
}

/// The time (s) to cover `x_m` from speed `u_mps`, accelerating at `accel_mps2`:
/// the root of x = u·t + a·t²/2, that is (√(u² + 2ax) − u) / a. Negative speeds and
/// distances count as 0; without a positive acceleration, the time at constant speed.
pub fn time_to_cover(u_mps: f64, accel_mps2: f64, x_m: f64) -> f64 {
    let (u, x) = (u_mps.max(0.0), x_m.max(0.0));
    if accel_mps2 > 0.0 {
        ((u * u + 2.0 * accel_mps2 * x).sqrt() - u) / accel_mps2
    } else {
        x / u
    }
}

/// Intelligent Driver Model parameters.
#[derive(Debug, Clone, Copy)]
pub struct Idm {
    pub desired_speed_mps: f64,
    pub time_headway_s: f64,
    pub max_accel_mps2: f64,
    pub comfort_decel_mps2: f64,
    pub min_gap_m: f64,
}

impl Idm {
    /// IDM acceleration at speed `v`; `leader` is `(gap_m, closing_speed_mps)` when present.
    pub fn accel(&self, v: f64, leader: Option<(f64, f64)>) -> f64 {
        let v0 = self.desired_speed_mps.max(0.1);
        let free = 1.0 - (v / v0).powi(4);
        let interact = match leader {
            None => 0.0,
            Some((gap, dv)) => {
                let s_star =
                    self.min_gap_m + (v * self.time_headway_s + v * dv / (2.0 * (self.max_accel_mps2 * self.comfort_decel_mps2).sqrt())).max(0.0);
                (s_star / gap.max(0.1)).powi(2)
            }
        };
        self.max_accel_mps2 * (free - interact)
    }

    /// The speed after `horizon_s` seconds of driving this IDM from speed `v`, integrated
    /// with classic Runge-Kutta in steps of at most 10 ms; `leader` is `(gap_m, speed_mps)`
    /// of a leader that keeps its speed. Speeds stay at or above 0.
    pub fn speed_after(&self, v: f64, leader: Option<(f64, f64)>, horizon_s: f64) -> f64 {
        let n = (horizon_s / 0.01).ceil().max(1.0) as usize;
        let h = horizon_s / n as f64;
        // State: distance driven and speed; the leader's gap shrinks by what the ego drives
        // beyond what the leader drives.
        let accel = |t: f64, x: f64, v: f64| {
            let v = v.max(0.0);
            self.accel(v, leader.map(|(gap, vl)| (gap + vl * t - x, v - vl)))
        };
        let (mut x, mut v) = (0.0, v.max(0.0));
        for k in 0..n {
            let t = k as f64 * h;
            let (k1x, k1v) = (v, accel(t, x, v));
            let (k2x, k2v) = (v + 0.5 * h * k1v, accel(t + 0.5 * h, x + 0.5 * h * k1x, v + 0.5 * h * k1v));
            let (k3x, k3v) = (v + 0.5 * h * k2v, accel(t + 0.5 * h, x + 0.5 * h * k2x, v + 0.5 * h * k2v));
            let (k4x, k4v) = (v + h * k3v, accel(t + h, x + h * k3x, v + h * k3v));
            x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
            v = (v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)).max(0.0);
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_to_cover_solves_the_distance_under_constant_acceleration() {
        for &(u, a, x) in &[(0.0, 1.4, 10.0), (4.0, 1.4, 25.0), (12.0, 3.0, 0.5), (7.0, 0.8, 100.0)] {
            let t = time_to_cover(u, a, x);
            assert!(t > 0.0);
            assert!((u * t + 0.5 * a * t * t - x).abs() < 1e-9, "u {u}, a {a}, x {x}: t {t}");
        }
        // Nothing to cover, a negative speed counted as a standstill, no acceleration.
        assert_eq!(time_to_cover(5.0, 1.4, -3.0), 0.0);
        assert_eq!(time_to_cover(-2.0, 2.0, 4.0), time_to_cover(0.0, 2.0, 4.0));
        assert!((time_to_cover(4.0, 0.0, 20.0) - 5.0).abs() < 1e-12);
        assert!(time_to_cover(0.0, 0.0, 1.0).is_infinite());
    }

    #[test]
    fn pedals_invert_acceleration() {
        let vp = VehicleParams::default();
        for &(a, v) in &[(1.5, 5.0), (-3.0, 12.0), (0.0, 20.0), (-0.05, 8.0)] {
            let (t, b) = vp.pedals_for_accel(a, v);
            assert!((vp.accel_from_pedals(t, b, v) - a).abs() < 1e-9, "a={a} v={v}");
        }
    }

    #[test]
    fn constant_steer_drives_a_circle_of_the_bicycle_radius() {
        let vp = VehicleParams::default();
        let k = 1.0 / 20.0;
        let steer = vp.steer_for_curvature(k);
        let mut s = VehicleState { pos: [0.0, 0.0], yaw_rad: 0.0, speed_mps: 5.0 };
        let (throttle, _) = vp.pedals_for_accel(0.0, 5.0);
        for _ in 0..400 {
            s = vp.step(s, Pedals { throttle, brake: 0.0, steer }, 0.0, 0.01);
        }
        // 20 m travelled on a radius-20 m circle turning right: centre at (0, 20).
        let r = ((s.pos[0]).powi(2) + (s.pos[1] - 20.0).powi(2)).sqrt();
        assert!((r - 20.0).abs() < 0.05, "radius {r}");
        assert!((s.yaw_rad - 1.0).abs() < 0.02, "yaw {}", s.yaw_rad);
    }

    #[test]
    fn idm_brakes_for_a_close_leader() {
        let idm = Idm { desired_speed_mps: 15.0, time_headway_s: 1.5, max_accel_mps2: 2.0, comfort_decel_mps2: 3.0, min_gap_m: 2.0 };
        assert!(idm.accel(10.0, None) > 0.0);
        assert!(idm.accel(10.0, Some((8.0, 5.0))) < -2.0);
    }

    #[test]
    fn idm_speed_after_follows_the_closed_form_of_free_driving_and_stops_behind_a_wall() {
        // Free road with exponent 4 far below v0: dv/dt = a, so v grows by a * t.
        let idm = Idm { desired_speed_mps: 1000.0, time_headway_s: 1.0, max_accel_mps2: 2.0, comfort_decel_mps2: 3.0, min_gap_m: 2.0 };
        assert!((idm.speed_after(5.0, None, 0.5) - 6.0).abs() < 1e-6);
        // Approaching a standing obstacle: slower over time, never below 0, never past it.
        let idm = Idm { desired_speed_mps: 15.0, time_headway_s: 1.0, max_accel_mps2: 2.0, comfort_decel_mps2: 3.0, min_gap_m: 2.0 };
        let (a, b) = (idm.speed_after(10.0, Some((30.0, 0.0)), 0.5), idm.speed_after(10.0, Some((30.0, 0.0)), 2.0));
        assert!(b < a && a < 10.0, "{a} {b}");
        assert_eq!(idm.speed_after(0.0, Some((0.5, 0.0)), 1.0), 0.0);
        // One step equals the Euler step for a tiny horizon.
        let h = 1e-4;
        let euler = 10.0 + h * idm.accel(10.0, Some((30.0, 10.0)));
        assert!((idm.speed_after(10.0, Some((30.0, 0.0)), h) - euler).abs() < 1e-6);
    }
}
