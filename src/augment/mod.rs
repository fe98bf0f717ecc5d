//! `pdd augment`: counter-driver trajectory augmentation (the paper's "Preference
//! Alignment"). For each driver m, the counter-driver u is the driver whose user embedding
//! is least similar to m's (cosine). Per route, m's actions are scaled towards u's
//! route-level average actions: ã_t = clip(s · a_t) with s = ā^u / ā^m per component
//! (default, [`Ratio::Target`]), or the paper's literal ā^m / ā^u ([`Ratio::Paper`]).
//! Steering scales by mean |steer| and keeps its sign. A near-zero denominator gives s = 1
//! (nothing to scale), counted in the summary.
//!
//! Embeddings are read from `EMB_DIR/user_embeddings.parquet` (`driver_id`, `z_p`: list of
//! float32), the file the encoders' `embed` writes; route averages from `pdd stats`.

pub mod error;
pub mod params;

pub use error::AugmentError;
pub use params::{AugmentConfig, AugmentParams, Ratio};

use crate::dataset::augmented::{AugmentedRow, ACTIONS};
use crate::dataset::columns::{f64_col, str_col};
use crate::dataset::{embeddings, stats_tables, Dataset, PolarsContext, Splits};
use polars::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Averages below this are treated as zero: no scale is derived from them.
pub const MIN_AVERAGE: f64 = 1e-6;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CounterDriver {
    pub driver_id: String,
    pub counter_driver_id: String,
    pub cosine_similarity: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AugmentReport {
    pub ratio: Ratio,
    pub counter_drivers: Vec<CounterDriver>,
    pub routes: usize,
    pub frames: usize,
    /// (route, component) scales set to 1 because an average was near zero.
    pub guarded_scales: usize,
    /// Augmented values that clipping changed.
    pub clipped_values: usize,
    /// What was left out, and why.
    pub skipped: Vec<String>,
}

fn cosine(a: &[f64], b: &[f64]) -> f64 {
    let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    let nb = b.iter().map(|x| x * x).sum::<f64>().sqrt();
    if na == 0.0 || nb == 0.0 {
        0.0
    } else {
        dot / (na * nb)
    }
}

/// For each driver, the other driver of lowest cosine similarity (ties: the first id).
pub fn counter_drivers(z: &BTreeMap<String, Vec<f64>>) -> Vec<CounterDriver> {
    z.iter()
        .filter_map(|(m, zm)| {
            z.iter()
                .filter(|(x, _)| *x != m)
                .map(|(x, zx)| (x, cosine(zm, zx)))
                .fold(None, |best: Option<(&String, f64)>, (x, s)| match best {
                    Some((_, bs)) if bs <= s => best,
                    _ => Some((x, s)),
                })
                .map(|(u, s)| CounterDriver { driver_id: m.clone(), counter_driver_id: u.clone(), cosine_similarity: s })
        })
        .collect()
}

/// The scale of one component, and whether it was guarded.
pub fn scale(mine: f64, theirs: f64, ratio: Ratio) -> (f64, bool) {
    let (num, den) = match ratio {
        Ratio::Target => (theirs, mine),
        Ratio::Paper => (mine, theirs),
    };
    if den.abs() < MIN_AVERAGE || !num.is_finite() || !den.is_finite() {
        (1.0, true)
    } else {
        (num / den, false)
    }
}

/// Route averages: (driver, route) -> [throttle, brake, |steer|].
fn route_averages(stats: &Path) -> Result<BTreeMap<(String, String), [f64; 3]>, AugmentError> {
    let rows = stats_tables::route_values(stats, &["throttle_mean", "brake_mean", "abs_steer_mean"])?;
    Ok(rows.into_iter().map(|(k, v)| (k, [0, 1, 2].map(|c| v[c].unwrap_or(f64::NAN)))).collect())
}

/// The frames to augment, in (driver, route, frame) order: keys, frame numbers, and the
/// throttle, brake and steer columns.
struct Frames {
    drivers: Vec<String>,
    routes: Vec<String>,
    frames: Vec<i64>,
    actions: [Vec<Option<f64>>; 3],
}

fn read_frames(ds: &Dataset) -> Result<Frames, AugmentError> {
    let df = ds
        .table("frames")?
        .select([col("driver_id"), col("route_id"), col("frame"), col("throttle"), col("brake"), col("steer")])
        .sort(["driver_id", "route_id", "frame"], SortMultipleOptions::default())
        .collect()
        .at(&ds.root)?;
    let frames = df.column("frame").at(&ds.root)?.i64().at(&ds.root)?.iter().map(|v| v.unwrap_or(-1)).collect();
    Ok(Frames {
        drivers: str_col(&df, "driver_id")?,
        routes: str_col(&df, "route_id")?,
        frames,
        actions: [f64_col(&df, "throttle")?, f64_col(&df, "brake")?, f64_col(&df, "steer")?],
    })
}

/// Per (driver, route): the scales towards its counter-driver and which were guarded, or
/// None where route statistics are missing (noted in `skipped`).
type Scales = BTreeMap<(String, String), Option<([f64; 3], [bool; 3])>>;

pub fn run(p: &AugmentParams, progress: &indicatif::ProgressBar) -> Result<AugmentReport, AugmentError> {
    crate::staging::refuse_existing(&p.out, p.force)?;
    let ds = Dataset::open(&p.dataset)?;
    ds.require_actions("pdd augment")?;
    let splits = p.splits.as_deref().map(Splits::read_given).transpose()?;
    let averages = route_averages(&p.stats)?;
    let mut z = embeddings::read(&p.embeddings)?;
    if let Some(s) = &splits {
        z.retain(|d, _| s.id_drivers.contains(d));
    }
    let pairs = counter_drivers(&z);
    progress.set_message("reading frames");
    let f = read_frames(&ds)?;
    let counter: BTreeMap<&str, &str> = pairs.iter().map(|c| (c.driver_id.as_str(), c.counter_driver_id.as_str())).collect();

    let mut skipped = Vec::new();
    let mut scales: Scales = BTreeMap::new();
    let mut rows: Vec<AugmentedRow> = Vec::new();
    let mut clipped = 0;
    for i in 0..f.frames.len() {
        let (d, r) = (&f.drivers[i], &f.routes[i]);
        if splits.as_ref().is_some_and(|s| !s.id_drivers.contains(d) || s.is_test_route(r)) {
            continue;
        }
        let Some(u) = counter.get(d.as_str()) else { continue };
        let scale = scales.entry((d.clone(), r.clone())).or_insert_with(|| {
            match (averages.get(&(d.clone(), r.clone())), averages.get(&(u.to_string(), r.clone()))) {
                (Some(am), Some(au)) => {
                    let (mut s, mut g) = ([1.0; 3], [false; 3]);
                    for c in 0..3 {
                        (s[c], g[c]) = scale(am[c], au[c], p.config.ratio);
                    }
                    Some((s, g))
                }
                _ => {
                    skipped.push(format!("{d}/{r}: no route statistics of {d} or {u} on {r}"));
                    None
                }
            }
        });
        let Some((s, _)) = *scale else { continue };
        let original = [0, 1, 2].map(|c| f.actions[c][i]);
        let augmented = [0, 1, 2].map(|c| {
            let (lo, hi) = (ACTIONS[c].1, ACTIONS[c].2);
            original[c].map(|a| {
                let v = (s[c] * a).clamp(lo, hi);
                clipped += usize::from(v != s[c] * a);
                v
            })
        });
        rows.push(AugmentedRow {
            driver_id: d.clone(),
            counter_driver_id: u.to_string(),
            route_id: r.clone(),
            frame: f.frames[i],
            original,
            augmented,
            scale: s,
        });
    }
    skipped.sort();
    skipped.dedup();

    let staging = crate::staging::Staging::start(&p.out, p.force, crate::staging::Resume::No)?;
    crate::dataset::augmented::write(&staging.tmp, &rows)?;
    let done: Vec<&([f64; 3], [bool; 3])> = scales.values().flatten().collect();
    let report = AugmentReport {
        ratio: p.config.ratio,
        counter_drivers: pairs,
        routes: done.len(),
        frames: rows.len(),
        guarded_scales: done.iter().map(|(_, g)| g.iter().filter(|x| **x).count()).sum(),
        clipped_values: clipped,
        skipped,
    };
    crate::files::write_json(&staging.tmp.join("summary.json"), &report)?;
    staging.finish()?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counter_driver_minimizes_cosine_similarity() {
        let z: BTreeMap<String, Vec<f64>> = [("A", vec![1.0, 0.0]), ("B", vec![0.9, 0.1]), ("C", vec![-1.0, 0.2]), ("D", vec![0.0, 1.0])]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect();
        let c = counter_drivers(&z);
        let of = |m: &str| c.iter().find(|x| x.driver_id == m).unwrap().counter_driver_id.clone();
        assert_eq!((of("A"), of("B"), of("C"), of("D")), ("C".into(), "C".into(), "A".into(), "A".into()));
        for x in &c {
            assert_ne!(x.driver_id, x.counter_driver_id);
            let min = z.keys().filter(|k| **k != x.driver_id).map(|k| cosine(&z[&x.driver_id], &z[k])).fold(f64::INFINITY, f64::min);
            assert_eq!(x.cosine_similarity, min);
        }
    }

    #[test]
    fn scales_are_guarded_and_follow_the_ratio() {
        assert_eq!(scale(0.2, 0.4, Ratio::Target), (2.0, false));
        assert_eq!(scale(0.2, 0.4, Ratio::Paper), (0.5, false));
        assert_eq!(scale(0.0, 0.4, Ratio::Target), (1.0, true));
        assert_eq!(scale(0.3, 0.0, Ratio::Paper), (1.0, true));
    }
}
