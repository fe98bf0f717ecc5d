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

use crate::artifact::Splits;
use crate::convert::write::write_parquet;
use crate::stats::cells::{f64_col, str_col};
use crate::stats::error::PolarsContext;
use crate::stats::scan::Dataset;
use arrow::array::{Array, ArrayRef, Float32Array, Float64Array, Int64Array, ListArray, StringArray};
use arrow::record_batch::RecordBatch;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use polars::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub const EMBEDDINGS_FILE: &str = "user_embeddings.parquet";
/// Averages below this are treated as zero: no scale is derived from them.
pub const MIN_AVERAGE: f64 = 1e-6;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Ratio {
    /// s = ā^u / ā^m: m's route means become u's (before clipping).
    #[default]
    Target,
    /// s = ā^m / ā^u, as the paper's equation is written.
    Paper,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AugmentParams {
    pub dataset: PathBuf,
    pub embeddings: PathBuf,
    pub stats: PathBuf,
    pub out: PathBuf,
    /// Restrict to in-distribution drivers and training routes of this split.
    pub splits: Option<PathBuf>,
    pub ratio: Ratio,
    pub force: bool,
}

impl Default for AugmentParams {
    fn default() -> Self {
        AugmentParams {
            dataset: PathBuf::from("pdd-dataset"),
            embeddings: PathBuf::from("pdd-embeddings"),
            stats: PathBuf::from("pdd-stats"),
            out: PathBuf::from("pdd-augment"),
            splits: None,
            ratio: Ratio::Target,
            force: false,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum AugmentError {
    #[error(transparent)]
    Dataset(#[from] crate::stats::StatsError),
    #[error(transparent)]
    Artifact(#[from] crate::artifact::ArtifactError),
    #[error(transparent)]
    Write(#[from] crate::convert::ConvertError),
    #[error("{path}: {reason}")]
    Data { path: PathBuf, reason: String },
    #[error(transparent)]
    Output(#[from] crate::staging::OutputError),
    #[error("{0}")]
    Json(#[from] serde_json::Error),
}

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

/// Reads `user_embeddings.parquet`: driver id -> z_p.
pub fn read_embeddings(dir: &Path) -> Result<BTreeMap<String, Vec<f64>>, AugmentError> {
    let path = dir.join(EMBEDDINGS_FILE);
    let bad = |reason: String| AugmentError::Data { path: path.clone(), reason };
    let f = std::fs::File::open(&path).map_err(crate::staging::io_at(&path))?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(f).map_err(|e| bad(e.to_string()))?.build().map_err(|e| bad(e.to_string()))?;
    let mut out = BTreeMap::new();
    for b in reader {
        let b = b.map_err(|e| bad(e.to_string()))?;
        let ids = b
            .column_by_name("driver_id")
            .and_then(|c| c.as_any().downcast_ref::<StringArray>())
            .ok_or_else(|| bad("no string column driver_id".into()))?;
        let z = b.column_by_name("z_p").and_then(|c| c.as_any().downcast_ref::<ListArray>()).ok_or_else(|| bad("no list column z_p".into()))?;
        for i in 0..b.num_rows() {
            let v = z.value(i);
            let v = v.as_any().downcast_ref::<Float32Array>().ok_or_else(|| bad("z_p is not a list of float32".into()))?;
            out.insert(ids.value(i).to_string(), v.values().iter().map(|x| f64::from(*x)).collect());
        }
    }
    Ok(out)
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
    let path = stats.join("route_stats.parquet");
    let df = LazyFrame::scan_parquet(PlRefPath::from(path.to_string_lossy().as_ref()), ScanArgsParquet::default()).at(&path)?.collect().at(&path)?;
    let (d, r) = (str_col(&df, "driver_id")?, str_col(&df, "route_id")?);
    let cols = [f64_col(&df, "throttle_mean")?, f64_col(&df, "brake_mean")?, f64_col(&df, "abs_steer_mean")?];
    Ok((0..df.height()).map(|i| ((d[i].clone(), r[i].clone()), [0, 1, 2].map(|c| cols[c][i].unwrap_or(f64::NAN)))).collect())
}

pub fn run(p: &AugmentParams) -> Result<AugmentReport, AugmentError> {
    if p.out.exists() && !p.force {
        return Err(crate::staging::OutputError::Exists(p.out.clone()).into());
    }
    let ds = Dataset::open(&p.dataset)?;
    let splits = p.splits.as_deref().map(Splits::read).transpose()?;
    let mut z = read_embeddings(&p.embeddings)?;
    let mut skipped = Vec::new();
    if let Some(s) = &splits {
        z.retain(|d, _| s.id_drivers.contains(d));
    }
    let pairs = counter_drivers(&z);
    let averages = route_averages(&p.stats)?;
    let frames = ds
        .table("frames")?
        .select([col("driver_id"), col("route_id"), col("frame"), col("throttle"), col("brake"), col("steer")])
        .sort(["driver_id", "route_id", "frame"], SortMultipleOptions::default())
        .collect()
        .at(&ds.root)?;
    let (fd, fr) = (str_col(&frames, "driver_id")?, str_col(&frames, "route_id")?);
    let fno = frames.column("frame").at(&ds.root)?.i64().at(&ds.root)?.iter().map(|v| v.unwrap_or(-1)).collect::<Vec<_>>();
    let acts = [f64_col(&frames, "throttle")?, f64_col(&frames, "brake")?, f64_col(&frames, "steer")?];
    let counter: BTreeMap<&str, &str> = pairs.iter().map(|c| (c.driver_id.as_str(), c.counter_driver_id.as_str())).collect();

    let mut rows: Vec<(usize, String, [f64; 3])> = Vec::new();
    let mut scales_of: BTreeMap<(String, String), ([f64; 3], [bool; 3])> = BTreeMap::new();
    for i in 0..frames.height() {
        let (d, r) = (&fd[i], &fr[i]);
        if splits.as_ref().is_some_and(|s| !s.id_drivers.contains(d) || s.is_test_route(r)) {
            continue;
        }
        let Some(u) = counter.get(d.as_str()) else { continue };
        let key = (d.clone(), r.clone());
        if !scales_of.contains_key(&key) {
            let (Some(am), Some(au)) = (averages.get(&key), averages.get(&(u.to_string(), r.clone()))) else {
                skipped.push(format!("{d}/{r}: no route statistics of {d} or {u} on {r}"));
                scales_of.insert(key.clone(), ([f64::NAN; 3], [false; 3]));
                continue;
            };
            let mut s = [1.0; 3];
            let mut g = [false; 3];
            for c in 0..3 {
                (s[c], g[c]) = scale(am[c], au[c], p.ratio);
            }
            scales_of.insert(key.clone(), (s, g));
        }
        let (s, _) = scales_of[&key];
        if s[0].is_nan() {
            continue;
        }
        rows.push((i, u.to_string(), s));
    }
    skipped.sort();
    skipped.dedup();

    // Columns: keys, then per action component the original, augmented and scale values.
    const ACTIONS: [(&str, f64, f64); 3] = [("throttle", 0.0, 1.0), ("brake", 0.0, 1.0), ("steer", -1.0, 1.0)];
    let mut clipped = 0;
    let text = |f: &dyn Fn(usize) -> String| -> ArrayRef { Arc::new(rows.iter().map(|r| Some(f(r.0))).collect::<StringArray>()) };
    let mut owned: Vec<(String, ArrayRef)> = vec![
        ("driver_id".into(), text(&|i| fd[i].clone())),
        ("counter_driver_id".into(), Arc::new(rows.iter().map(|r| Some(r.1.as_str())).collect::<StringArray>())),
        ("route_id".into(), text(&|i| fr[i].clone())),
        ("frame".into(), Arc::new(rows.iter().map(|r| fno[r.0]).collect::<Int64Array>())),
    ];
    let (mut originals, mut augmented, mut scales) = (Vec::new(), Vec::new(), Vec::new());
    for (c, (name, lo, hi)) in ACTIONS.iter().enumerate() {
        let mut aug = Vec::with_capacity(rows.len());
        for (i, _, s) in &rows {
            aug.push(acts[c][*i].map(|a| {
                let v = (s[c] * a).clamp(*lo, *hi);
                clipped += usize::from(v != s[c] * a);
                v
            }));
        }
        let col = |v: Vec<Option<f64>>| -> ArrayRef { Arc::new(v.into_iter().collect::<Float64Array>()) };
        originals.push((name.to_string(), col(rows.iter().map(|r| acts[c][r.0]).collect())));
        augmented.push((format!("aug_{name}"), col(aug)));
        scales.push((format!("scale_{name}"), col(rows.iter().map(|r| Some(r.2[c])).collect())));
    }
    owned.extend(originals.into_iter().chain(augmented).chain(scales));
    let batch = RecordBatch::try_from_iter(owned).map_err(|e| AugmentError::Data { path: p.out.clone(), reason: e.to_string() })?;

    let staging = crate::staging::Staging::begin(&p.out).map_err(crate::staging::io_at(&p.out))?;
    write_parquet(&staging.tmp, "augmented.parquet", &batch)?;
    let report = AugmentReport {
        ratio: p.ratio,
        counter_drivers: pairs,
        routes: scales_of.values().filter(|(s, _)| !s[0].is_nan()).count(),
        frames: rows.len(),
        guarded_scales: scales_of.values().filter(|(s, _)| !s[0].is_nan()).map(|(_, g)| g.iter().filter(|x| **x).count()).sum(),
        clipped_values: clipped,
        skipped,
    };
    let path = staging.tmp.join("summary.json");
    std::fs::write(&path, serde_json::to_vec_pretty(&report)?).map_err(crate::staging::io_at(&path))?;
    staging.finish().map_err(crate::staging::io_at(&p.out))?;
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
