//! Bench2Drive's Comfort ("Driving Smoothness") from per-frame ego signals.
//!
//! An episode is cut into chunks of [`CHUNK_FRAMES`] frames (an incomplete last chunk is
//! dropped; an episode of at most that many frames is one chunk). In each chunk the
//! longitudinal and lateral accelerations, the acceleration magnitude and the yaw rate are
//! smoothed with a Savitzky–Golay filter (window 7, order 2) and jerks are its derivative.
//! A chunk is comfortable when every smoothed signal stays strictly inside the nuPlan
//! limits below; the score is the share of comfortable chunks.
//!
//! Two modes:
//! - [`ComfortMode::Corrected`] (default): yaw rate in rad/s, yaw acceleration the derivative
//!   of the yaw rate, derivatives over the episode's real frame interval.
//! - [`ComfortMode::B2dCompatible`]: what Bench2Drive's `efficiency_smoothness_benchmark.py`
//!   computes: CARLA's angular velocity (deg/s) compared with the rad/s limits, the smoothed
//!   yaw rate used as "yaw acceleration", derivatives over 0.1 s whatever the frame rate.

use super::savgol::SavGol;
use serde::{Deserialize, Serialize};

/// Frames per chunk.
pub const CHUNK_FRAMES: usize = 20;
/// Sample spacing Bench2Drive's tool assumes for its derivatives.
pub const B2D_DELTA_S: f64 = 0.1;

pub const MAX_ABS_MAG_JERK_MPS3: f64 = 8.37;
pub const MAX_ABS_LAT_ACCEL_MPS2: f64 = 4.89;
pub const MAX_LON_ACCEL_MPS2: f64 = 2.40;
pub const MIN_LON_ACCEL_MPS2: f64 = -4.05;
pub const MAX_ABS_YAW_ACCEL_RADPS2: f64 = 1.93;
pub const MAX_ABS_LON_JERK_MPS3: f64 = 4.13;
pub const MAX_ABS_YAW_RATE_RADPS: f64 = 0.95;

const SMOOTH: SavGol = SavGol { window: 7, order: 2, deriv: 0, delta: 1.0 };

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum ComfortMode {
    /// The corrected computation (yaw rate and its derivative in consistent units).
    #[default]
    Corrected,
    /// As Bench2Drive's tool computes it, quirks included (deg/s yaw rate against rad/s
    /// limits, the smoothed yaw rate taken as yaw acceleration, a 0.1 s derivative step).
    B2dCompatible,
}

/// Per-frame ego signals of one episode, in frame order.
#[derive(Debug, Clone, Copy)]
pub struct ComfortSignals<'a> {
    /// World-frame acceleration x and y (m/s²), for the magnitude.
    pub ax_mps2: &'a [f64],
    pub ay_mps2: &'a [f64],
    /// Acceleration along the forward and right vectors (m/s²).
    pub accel_lon_mps2: &'a [f64],
    pub accel_lat_mps2: &'a [f64],
    /// Angular velocity about z as CARLA logs it (deg/s).
    pub yaw_rate_dps: &'a [f64],
    /// Frame interval (s), used for derivatives in the corrected mode.
    pub dt_s: f64,
}

/// How many chunks broke each limit (a chunk can break several).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Violations {
    pub lon_accel: usize,
    pub lat_accel: usize,
    pub mag_jerk: usize,
    pub lon_jerk: usize,
    pub yaw_accel: usize,
    pub yaw_rate: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ComfortScore {
    pub chunks: usize,
    pub comfortable: usize,
    /// comfortable / chunks, in [0, 1].
    pub score: f64,
    pub violations: Violations,
}

/// Scores an episode; `None` when it has fewer frames than a quadratic fit needs (3), or
/// the signals disagree in length.
pub fn comfort(s: &ComfortSignals<'_>, mode: ComfortMode) -> Option<ComfortScore> {
    let n = s.yaw_rate_dps.len();
    let lens = [s.ax_mps2.len(), s.ay_mps2.len(), s.accel_lon_mps2.len(), s.accel_lat_mps2.len()];
    if lens.iter().any(|&l| l != n) || n <= SMOOTH.order {
        return None;
    }
    let ranges: Vec<(usize, usize)> =
        if n <= CHUNK_FRAMES { vec![(0, n)] } else { (0..n / CHUNK_FRAMES).map(|c| (c * CHUNK_FRAMES, (c + 1) * CHUNK_FRAMES)).collect() };
    let mut out = ComfortScore { chunks: 0, comfortable: 0, score: 0.0, violations: Violations::default() };
    for (a, b) in ranges {
        let v = chunk_violations(s, a, b, mode)?;
        out.chunks += 1;
        let flags = [v.lon_accel, v.lat_accel, v.mag_jerk, v.lon_jerk, v.yaw_accel, v.yaw_rate];
        if flags.iter().all(|&f| f == 0) {
            out.comfortable += 1;
        }
        let t = &mut out.violations;
        t.lon_accel += v.lon_accel;
        t.lat_accel += v.lat_accel;
        t.mag_jerk += v.mag_jerk;
        t.lon_jerk += v.lon_jerk;
        t.yaw_accel += v.yaw_accel;
        t.yaw_rate += v.yaw_rate;
    }
    out.score = out.comfortable as f64 / out.chunks as f64;
    Some(out)
}

/// The limits one chunk breaks (each 0 or 1).
fn chunk_violations(s: &ComfortSignals<'_>, a: usize, b: usize, mode: ComfortMode) -> Option<Violations> {
    let (to_unit, delta) = match mode {
        ComfortMode::Corrected => (std::f64::consts::PI / 180.0, s.dt_s),
        ComfortMode::B2dCompatible => (1.0, B2D_DELTA_S),
    };
    let yaw_rate_raw: Vec<f64> = s.yaw_rate_dps[a..b].iter().map(|v| v * to_unit).collect();
    let yaw_rate_raw = phase_unwrap(&yaw_rate_raw);
    let mag: Vec<f64> = (a..b).map(|i| s.ax_mps2[i].hypot(s.ay_mps2[i])).collect();
    let deriv = SavGol { deriv: 1, delta, ..SMOOTH };

    let yaw_rate = SMOOTH.apply(&yaw_rate_raw)?;
    let yaw_accel = match mode {
        ComfortMode::Corrected => deriv.apply(&yaw_rate_raw)?,
        ComfortMode::B2dCompatible => yaw_rate.clone(),
    };
    let lon = SMOOTH.apply(&s.accel_lon_mps2[a..b])?;
    let lat = SMOOTH.apply(&s.accel_lat_mps2[a..b])?;
    let mag = SMOOTH.apply(&mag)?;
    let mag_jerk = deriv.apply(&mag)?;
    let lon_jerk = deriv.apply(&lon)?;

    let outside = |xs: &[f64], lo: f64, hi: f64| usize::from(!xs.iter().all(|&x| x > lo && x < hi));
    Some(Violations {
        lon_accel: outside(&lon, MIN_LON_ACCEL_MPS2, MAX_LON_ACCEL_MPS2),
        lat_accel: outside(&lat, -MAX_ABS_LAT_ACCEL_MPS2, MAX_ABS_LAT_ACCEL_MPS2),
        mag_jerk: outside(&mag_jerk, -MAX_ABS_MAG_JERK_MPS3, MAX_ABS_MAG_JERK_MPS3),
        lon_jerk: outside(&lon_jerk, -MAX_ABS_LON_JERK_MPS3, MAX_ABS_LON_JERK_MPS3),
        yaw_accel: outside(&yaw_accel, -MAX_ABS_YAW_ACCEL_RADPS2, MAX_ABS_YAW_ACCEL_RADPS2),
        yaw_rate: outside(&yaw_rate, -MAX_ABS_YAW_RATE_RADPS, MAX_ABS_YAW_RATE_RADPS),
    })
}

/// Adds multiples of 2π so that successive values differ by at most π (NumPy's rounding,
/// half to even), as nuPlan and Bench2Drive do to the angular rate.
pub fn phase_unwrap(xs: &[f64]) -> Vec<f64> {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut adjust = 0.0;
    let mut out = Vec::with_capacity(xs.len());
    for (i, &x) in xs.iter().enumerate() {
        if i > 0 {
            adjust += ((x - xs[i - 1]) / two_pi).round_ties_even();
        }
        out.push(x - two_pi * adjust);
    }
    out
}
