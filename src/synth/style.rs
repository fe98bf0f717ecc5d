//! Latent driving styles: the hidden parameters that make each synthetic driver drive
//! the way they do, and the fixed parameters of the expert that stands in for PDM-Lite.
//!
//! One latent factor, `aggressiveness` (standard normal across drivers), loads on most
//! parameters; each parameter also has its own independent noise, so drivers are not
//! points on a line. The values are written to `synth_truth.json` so later stages can be
//! checked against the truth.

use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// Parameters of a driver model. Units in the names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Style {
    /// The latent factor (standard normal across drivers; 0 for the expert).
    pub aggressiveness: f64,
    /// Desired speed as a fraction of the speed limit.
    pub speed_factor: f64,
    /// Desired time headway to the vehicle ahead (s).
    pub time_headway_s: f64,
    /// Standstill gap to the vehicle ahead (m).
    pub min_gap_m: f64,
    /// Largest acceleration the driver uses (m/s²).
    pub max_accel_mps2: f64,
    /// Deceleration the driver is comfortable with (m/s²).
    pub comfort_decel_mps2: f64,
    /// Smallest time gap accepted for lane changes, merges and crossing traffic (s).
    pub gap_acceptance_s: f64,
    /// Lateral acceleration accepted in curves (m/s²).
    pub lat_accel_mps2: f64,
    /// Steering preview time; short previews give sharp lane changes (s).
    pub preview_s: f64,
    /// Fraction of the steering correction applied per frame (1 = instant).
    pub steer_smoothing: f64,
    /// Perception-reaction delay (s).
    pub reaction_delay_s: f64,
    /// Standard deviation of pedal noise (m/s² equivalent).
    pub pedal_noise_mps2: f64,
    /// Standard deviation of steering noise (normalized steer).
    pub steer_noise: f64,
    /// Speed at which a stop sign counts as stopped (0 = full stop; rolling stops above).
    pub stop_speed_mps: f64,
    /// Time spent at a stop line before moving on (s).
    pub stop_dwell_s: f64,
    /// Distance kept past an obstacle before returning to the lane (m).
    pub overtake_margin_m: f64,
    /// Largest time-to-line at which the driver still runs a yellow light (s).
    pub yellow_go_s: f64,
    /// A vehicle ahead moving slower than this fraction of the driver's free speed gets
    /// overtaken where a passing lane exists (fixed obstacles always do).
    #[serde(default = "old_overtake_speed_ratio")]
    pub overtake_speed_ratio: f64,
    /// How late a required lane change (an exit, a merge) is started: 0 at the start of
    /// the stretch where it is allowed, 1 half-way to the end of the lane.
    #[serde(default)]
    pub merge_lateness: f64,
}

/// The overtaking threshold of styles written before it was a parameter.
fn old_overtake_speed_ratio() -> f64 {
    0.45
}

impl Style {
    /// Samples a human driver.
    pub fn sample(rng: &mut Rng) -> Self {
        let a = rng.normal().clamp(-2.5, 2.5);
        let mut n = || rng.normal();
        let c = |x: f64, lo: f64, hi: f64| x.clamp(lo, hi);
        Style {
            aggressiveness: a,
            speed_factor: c(0.93 + 0.09 * a + 0.025 * n(), 0.7, 1.25),
            time_headway_s: c(1.7 - 0.4 * a + 0.2 * n(), 0.6, 3.2),
            min_gap_m: c(3.0 - 0.6 * a + 0.3 * n(), 1.5, 5.0),
            max_accel_mps2: c(1.7 + 0.55 * a + 0.25 * n(), 0.7, 3.8),
            comfort_decel_mps2: c(2.5 + 0.6 * a + 0.3 * n(), 1.2, 5.0),
            gap_acceptance_s: c(4.5 - 1.1 * a + 0.5 * n(), 1.8, 8.0),
            lat_accel_mps2: c(2.0 + 0.5 * a + 0.25 * n(), 1.0, 3.8),
            preview_s: c(1.4 - 0.2 * a + 0.15 * n(), 0.8, 2.2),
            steer_smoothing: c(0.6 + 0.12 * n(), 0.35, 0.9),
            reaction_delay_s: c(0.7 + 0.2 * n(), 0.3, 1.3),
            pedal_noise_mps2: 0.08 + 0.06 * n().abs(),
            steer_noise: 0.0015 + 0.0015 * n().abs(),
            stop_speed_mps: c(0.7 * a + 0.3 * n(), 0.0, 2.5),
            stop_dwell_s: c(1.2 - 0.5 * a + 0.3 * n(), 0.2, 3.0),
            overtake_margin_m: c(9.0 - 2.0 * a + 1.5 * n(), 3.0, 16.0),
            yellow_go_s: c(1.5 + 0.8 * a + 0.3 * n(), 0.3, 3.5),
            overtake_speed_ratio: c(0.55 + 0.12 * a + 0.05 * n(), 0.35, 0.9),
            merge_lateness: c(0.4 + 0.3 * a + 0.15 * n(), 0.0, 1.0),
        }
    }

    /// The fixed-parameter expert (stand-in for PDM-Lite): drives at the limit, keeps a
    /// 1.5 s headway, brakes firmly, no noise and no delay.
    pub fn expert() -> Self {
        Style {
            aggressiveness: 0.0,
            speed_factor: 1.0,
            time_headway_s: 1.5,
            min_gap_m: 3.0,
            max_accel_mps2: 2.5,
            comfort_decel_mps2: 3.5,
            gap_acceptance_s: 3.5,
            lat_accel_mps2: 2.5,
            preview_s: 1.2,
            steer_smoothing: 1.0,
            reaction_delay_s: 0.0,
            pedal_noise_mps2: 0.0,
            steer_noise: 0.0,
            stop_speed_mps: 0.0,
            stop_dwell_s: 1.0,
            overtake_margin_m: 8.0,
            yellow_go_s: 1.5,
            overtake_speed_ratio: old_overtake_speed_ratio(),
            merge_lateness: 0.0,
        }
    }
}
