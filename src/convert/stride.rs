//! Which metric step a release `boxes/` or `images/` file holds, inferred from the files
//! themselves: carla_garage and PDM-Lite name a box file by `step // save_freq`, so file n
//! may hold step n (files named by step) or step n x k. Each candidate k is tried: it must
//! place nearly every file on a logged step, and where the files carry an ego box with a
//! speed, the ego speeds must agree with the metric log's at the placed steps (median within
//! [`SPEED_TOLERANCE_MPS`]); of the ks that fit equally well, the one whose file count
//! matches the log's length at that stride wins (then the smaller). Images carry no speed,
//! so for them placement and the count decide. No fitting k is an error naming what each k
//! gave, never a silent pairing.

use serde_json::Value;
use std::collections::BTreeMap;

/// The strides tried (carla_garage's and PDM-Lite's save frequencies at 20 Hz among them).
pub const STRIDES: [i64; 6] = [1, 2, 4, 5, 10, 20];
/// The largest median |ego box speed - metric speed| of a fitting stride (m/s).
pub const SPEED_TOLERANCE_MPS: f64 = 0.5;
/// The share of box files a stride must place on logged steps.
pub const MIN_PLACED: f64 = 0.9;
/// Ego speeds needed before they count as evidence.
const MIN_SPEED_SAMPLES: usize = 3;
/// Strides whose median speed error is within this of the best one's fit equally well.
const TIE_MPS: f64 = 0.05;

/// The classes of the ego's own box in a box file.
pub const EGO_CLASSES: [&str; 3] = ["ego_car", "ego_info", "ego"];

/// The ego box's speed in a box file's list (a box of one of [`EGO_CLASSES`]).
pub fn ego_speed(boxes: &[Value]) -> Option<f64> {
    boxes.iter().find(|b| b["class"].as_str().is_some_and(|c| EGO_CLASSES.contains(&c))).and_then(|b| b["speed"].as_f64()).filter(|v| v.is_finite())
}

/// What one stride gave.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    pub k: i64,
    /// Share of the files placed on logged steps.
    pub placed: f64,
    /// Median |ego speed difference| over the placed files with an ego speed, and their number.
    pub speed_error_mps: Option<f64>,
    pub speed_samples: usize,
}

impl Trial {
    fn describe(&self) -> String {
        let speed = match self.speed_error_mps {
            Some(e) if self.speed_samples >= MIN_SPEED_SAMPLES => format!(", ego speed off by {e:.2} m/s (median of {})", self.speed_samples),
            _ => ", no ego speeds to compare".into(),
        };
        format!("x{}: {:.0}% of the files on logged steps{speed}", self.k, 100.0 * self.placed)
    }
}

/// The chosen stride and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Stride {
    pub k: i64,
    pub reason: String,
}

/// The median of `v` (None when empty).
pub(crate) fn median(mut v: Vec<f64>) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    (!v.is_empty()).then(|| crate::quantile::quantile_sorted(&v, 0.5))
}

/// The stride of numbered files `files` ((file number, the ego speed it holds, if any))
/// against the metric log's speed by step. `total` is the number of such files (`files` may be
/// a sample of them: `pdd inspect` decodes a few); `kind` names them in the reasons (`box`,
/// `image`).
pub fn infer(kind: &str, files: &[(i64, Option<f64>)], total: usize, speed_by_step: &BTreeMap<i64, f64>) -> Result<Stride, String> {
    if files.is_empty() {
        return Ok(Stride { k: 1, reason: format!("no {kind} files") });
    }
    let trials: Vec<Trial> = STRIDES
        .iter()
        .map(|&k| {
            let placed: Vec<&(i64, Option<f64>)> = files.iter().filter(|(n, _)| speed_by_step.contains_key(&(n * k))).collect();
            let errors: Vec<f64> = placed.iter().filter_map(|(n, v)| v.map(|v| (v - speed_by_step[&(n * k)]).abs())).collect();
            Trial { k, placed: placed.len() as f64 / files.len() as f64, speed_samples: errors.len(), speed_error_mps: median(errors) }
        })
        .collect();
    let evidence = |t: &Trial| t.speed_samples >= MIN_SPEED_SAMPLES;
    let mut fits: Vec<&Trial> = trials.iter().filter(|t| t.placed >= MIN_PLACED).collect();
    if fits.iter().any(|t| evidence(t)) {
        fits.retain(|t| evidence(t) && t.speed_error_mps.is_some_and(|e| e <= SPEED_TOLERANCE_MPS));
        let best = fits.iter().filter_map(|t| t.speed_error_mps).fold(f64::INFINITY, f64::min);
        fits.retain(|t| t.speed_error_mps.is_some_and(|e| e <= best + TIE_MPS));
    }
    let steps = speed_by_step.len() as i64;
    let chosen = fits.into_iter().min_by_key(|t| ((total as i64 * t.k - steps).abs(), t.k));
    let all = trials.iter().map(Trial::describe).collect::<Vec<_>>().join("; ");
    match chosen {
        Some(t) => Ok(Stride { k: t.k, reason: format!("{kind} file n holds step n x {} ({all})", t.k) }),
        None => Err(format!("no stride places the {kind} files on the metric log's steps: {all}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn files(count: i64, speed_of_file: impl Fn(i64) -> f64) -> Vec<(i64, Vec<Value>)> {
        (0..count).map(|n| (n, vec![json!({"class": "ego_car", "speed": speed_of_file(n)}), json!({"class": "car", "speed": 1.0})])).collect()
    }

    fn run(f: &[(i64, Vec<Value>)], log: &BTreeMap<i64, f64>) -> Result<Stride, String> {
        infer("box", &f.iter().map(|(n, b)| (*n, ego_speed(b))).collect::<Vec<_>>(), f.len(), log)
    }

    #[test]
    fn the_stride_is_the_one_whose_ego_speeds_agree_with_the_log() {
        // A 20 Hz log of 100 steps from 1, accelerating; boxes every 5th step, named step / 5.
        let log: BTreeMap<i64, f64> = (1..=100).map(|s| (s, 0.1 * s as f64)).collect();
        let every5 = files(21, |n| 0.1 * (5 * n) as f64);
        assert_eq!(run(&every5, &log).unwrap().k, 5);
        // The same boxes named by their step: stride 1.
        let by_step: Vec<(i64, Vec<Value>)> = every5.iter().map(|(n, b)| (5 * n, b.clone())).collect();
        assert_eq!(run(&by_step[1..], &log).unwrap().k, 1);
        // Speeds that no stride matches: an error naming each stride's result.
        let wrong = files(20, |n| 30.0 - n as f64);
        let e = run(&wrong, &log).unwrap_err();
        assert!(e.contains("x5: 95% of the files on logged steps, ego speed off by") && e.contains("x20"), "{e}");
    }

    #[test]
    fn without_ego_speeds_the_file_count_decides() {
        let log: BTreeMap<i64, f64> = (0..60).map(|s| (s, 5.0)).collect();
        let none = |count: i64| (0..count).map(|n| (n, vec![json!({"class": "car"})])).collect::<Vec<_>>();
        assert_eq!(run(&none(12), &log).unwrap().k, 5, "12 files over 60 steps");
        assert_eq!(run(&none(60), &log).unwrap().k, 1);
        // A constant speed fits every stride equally: the count decides again.
        assert_eq!(run(&files(12, |_| 5.0), &log).unwrap().k, 5);
        assert_eq!(run(&[], &log).unwrap().k, 1);
        // A sample of 4 of the 12 files still counts as 12.
        let sample: Vec<(i64, Option<f64>)> = [0, 4, 8, 11].iter().map(|&n| (n, None)).collect();
        assert_eq!(infer("image", &sample, 12, &log).unwrap().k, 5);
        assert_eq!(infer("image", &sample, 60, &log).unwrap().k, 1);
    }
}
