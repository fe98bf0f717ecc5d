//! The frame rate of a metric log that states none (a run without `route.json`): from the
//! log's own consistency, |Δlocation| ≈ speed x Δt between consecutive steps. The median Δt
//! over step pairs driven at [`MIN_SPEED_MPS`] or more gives a rate, taken when it lies within
//! [`TOLERANCE`] of one of [`RATES_HZ`] (the nearest where two are: CARLA's 20 Hz ticks, which
//! DMW's logger dumps, PDD's 5 Hz, 10 Hz, and the 4 Hz and 2 Hz of PDM-Lite's and carla_garage's
//! training data, saved every 5th or 10th tick).

use serde_json::Value;
use std::collections::BTreeMap;

pub const RATES_HZ: [f64; 5] = [2.0, 4.0, 5.0, 10.0, 20.0];
/// Step pairs slower than this on average say little about Δt.
pub const MIN_SPEED_MPS: f64 = 1.0;
/// Relative distance of the measured rate to a known one.
pub const TOLERANCE: f64 = 0.15;
/// Step pairs needed.
const MIN_PAIRS: usize = 5;

/// An inferred rate and its evidence.
#[derive(Debug, Clone, PartialEq)]
pub struct Inferred {
    pub fps: f64,
    pub median_dt_s: f64,
    pub pairs: usize,
}

fn location(v: &Value) -> Option<[f64; 3]> {
    let l = v.get("location")?.as_array()?;
    Some([l.first()?.as_f64()?, l.get(1)?.as_f64()?, l.get(2).and_then(Value::as_f64).unwrap_or(0.0)])
}

/// The rate of the steps (by number), or why none could be told.
pub fn infer(steps: &BTreeMap<i64, Value>) -> Result<Inferred, String> {
    let mut dts = Vec::new();
    for ((n0, a), (n1, b)) in steps.iter().zip(steps.iter().skip(1)) {
        let (Some(p), Some(q)) = (location(a), location(b)) else { continue };
        let (Some(v0), Some(v1)) = (a.get("speed").and_then(Value::as_f64), b.get("speed").and_then(Value::as_f64)) else { continue };
        let v = 0.5 * (v0 + v1);
        if n1 - n0 != 1 || !(v >= MIN_SPEED_MPS) {
            continue;
        }
        let d = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)).sqrt();
        dts.push(d / v);
    }
    if dts.len() < MIN_PAIRS {
        return Err(format!("{} consecutive steps driven at {MIN_SPEED_MPS} m/s or more, {MIN_PAIRS} needed to tell the rate", dts.len()));
    }
    dts.sort_by(f64::total_cmp);
    let dt = crate::quantile::quantile_sorted(&dts, 0.5);
    let measured = 1.0 / dt;
    let off = |r: f64| (measured / r - 1.0).abs();
    match RATES_HZ.iter().filter(|r| off(**r) <= TOLERANCE).min_by(|a, b| off(**a).total_cmp(&off(**b))) {
        Some(r) => Ok(Inferred { fps: *r, median_dt_s: dt, pairs: dts.len() }),
        None => Err(format!("|Δlocation| / speed gives {measured:.2} Hz (median over {} step pairs), not one of {RATES_HZ:?}", dts.len())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn log(hz: f64, speed: impl Fn(i64) -> f64) -> BTreeMap<i64, Value> {
        let mut x = 0.0;
        (1..=40)
            .map(|n| {
                let v = speed(n);
                x += v / hz;
                (n, json!({"location": [x, 3.0, 0.5], "speed": v}))
            })
            .collect()
    }

    #[test]
    fn the_rate_is_the_one_the_log_moves_at() {
        for hz in RATES_HZ {
            let r = infer(&log(hz, |n| 2.0 + 0.1 * n as f64)).unwrap();
            assert_eq!(r.fps, hz);
            assert!((r.median_dt_s - 1.0 / hz).abs() < 0.03 / hz, "{r:?}");
        }
        // Within the tolerance of both 4 and 5 Hz: the nearer.
        assert_eq!(infer(&log(4.4, |_| 8.0)).unwrap().fps, 4.0);
        let e = infer(&log(7.0, |_| 8.0)).unwrap_err();
        assert!(e.contains("7.00 Hz"), "{e}");
        let e = infer(&log(20.0, |_| 0.2)).unwrap_err();
        assert!(e.contains("0 consecutive steps"), "standing still says nothing: {e}");
    }
}
