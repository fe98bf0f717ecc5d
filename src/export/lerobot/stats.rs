//! `meta/stats.json` of a LeRobot export: per numeric feature and per dimension min, max,
//! mean, std, count and the quantiles q01 ... q99, with pdd's own statistics code
//! ([`Moments::merge`], count-weighted over episodes; [`quantile_of_runs`], exact over the
//! pooled frames). A frame counts for a feature when every dimension of it is finite (the
//! human controls of a log without them are NaN). Values are pooled as float32 (the dtype
//! of the exported feature groups); a feature that is constant over an episode (the user
//! embedding, the episode and task index) is pooled as one run per episode.

use crate::quantile::quantile_of_runs;
use crate::stats::features::{Moments, FEATURE_QUANTILES};
use serde_json::{json, Map, Value};
use std::collections::BTreeMap;

#[derive(Default)]
struct Pool {
    dim: usize,
    /// Per episode, per dimension.
    moments: Vec<Vec<Moments>>,
    /// Per dimension: frame values, and (value, frames) runs.
    values: Vec<Vec<f32>>,
    runs: Vec<Vec<(f32, u64)>>,
}

fn moments(xs: impl Iterator<Item = f64> + Clone) -> Moments {
    let (mut n, mut sum, mut min, mut max) = (0u64, 0.0, f64::INFINITY, f64::NEG_INFINITY);
    for x in xs.clone() {
        n += 1;
        sum += x;
        min = min.min(x);
        max = max.max(x);
    }
    let mean = if n > 0 { sum / n as f64 } else { f64::NAN };
    let var = if n > 0 { xs.map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64 } else { 0.0 };
    Moments { count: n, min, max, mean, std: var.sqrt() }
}

/// Accumulates the statistics of every feature, episode by episode.
#[derive(Default)]
pub struct StatsPool {
    pools: BTreeMap<String, Pool>,
}

impl StatsPool {
    fn pool(&mut self, key: &str, dim: usize) -> &mut Pool {
        let p = self.pools.entry(key.to_string()).or_insert_with(|| Pool {
            dim,
            values: vec![Vec::new(); dim],
            runs: vec![Vec::new(); dim],
            ..Default::default()
        });
        debug_assert_eq!(p.dim, dim, "feature {key} changed its dimension");
        p
    }

    /// An episode's values of a feature of `dim` dimensions, row-major (frame, dim).
    pub fn add(&mut self, key: &str, dim: usize, rows: &[f64]) {
        let kept: Vec<&[f64]> = rows.chunks(dim).filter(|r| r.iter().all(|v| v.is_finite())).collect();
        let p = self.pool(key, dim);
        p.moments.push((0..dim).map(|d| moments(kept.iter().map(|r| r[d]))).collect());
        for d in 0..dim {
            p.values[d].extend(kept.iter().map(|r| r[d] as f32));
        }
    }

    /// A feature that holds `value` on each of an episode's `frames` frames.
    pub fn add_constant(&mut self, key: &str, value: &[f64], frames: u64) {
        if frames == 0 || !value.iter().all(|v| v.is_finite()) {
            return;
        }
        let p = self.pool(key, value.len());
        p.moments.push(value.iter().map(|v| Moments { count: frames, min: *v, max: *v, mean: *v, std: 0.0 }).collect());
        for (d, v) in value.iter().enumerate() {
            p.runs[d].push((*v as f32, frames));
        }
    }

    /// stats.json: feature -> statistic -> one value per dimension (`count` a single value);
    /// features without a counted frame are left out.
    pub fn finish(self) -> Value {
        let mut out = Map::new();
        for (key, mut p) in self.pools {
            let merged: Vec<Option<Moments>> = (0..p.dim).map(|d| Moments::merge(&p.moments.iter().map(|m| m[d]).collect::<Vec<_>>())).collect();
            let Some(count) = merged.first().copied().flatten().map(|m| m.count) else { continue };
            let mut quantiles: Vec<Vec<f64>> = vec![Vec::new(); FEATURE_QUANTILES.len()];
            for d in 0..p.dim {
                let mut runs: Vec<(f64, u64)> = std::mem::take(&mut p.values[d]).into_iter().map(|v| (v as f64, 1)).collect();
                runs.extend(p.runs[d].iter().map(|(v, c)| (*v as f64, *c)));
                runs.sort_by(|a, b| a.0.total_cmp(&b.0));
                for (i, (q, _)) in FEATURE_QUANTILES.iter().enumerate() {
                    quantiles[i].push(quantile_of_runs(&runs, *q));
                }
            }
            let m = |f: fn(&Moments) -> f64| -> Vec<f64> { merged.iter().map(|x| x.as_ref().map_or(f64::NAN, f)).collect() };
            let mut s = Map::new();
            s.insert("min".into(), json!(m(|x| x.min)));
            s.insert("max".into(), json!(m(|x| x.max)));
            s.insert("mean".into(), json!(m(|x| x.mean)));
            s.insert("std".into(), json!(m(|x| x.std)));
            s.insert("count".into(), json!([count]));
            for ((_, tag), v) in FEATURE_QUANTILES.iter().zip(quantiles) {
                s.insert(tag.to_string(), json!(v));
            }
            out.insert(key, Value::Object(s));
        }
        Value::Object(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pooled_statistics_equal_those_of_all_frames_and_skip_incomplete_frames() {
        let mut s = StatsPool::default();
        // Two episodes of a 2-d feature; the frame with a NaN is not counted.
        s.add("f", 2, &[1.0, 10.0, 3.0, f64::NAN, 5.0, 30.0]);
        s.add("f", 2, &[7.0, 40.0]);
        s.add_constant("z", &[2.0], 3);
        s.add_constant("z", &[4.0], 1);
        let v = s.finish();
        let f = &v["f"];
        assert_eq!(f["count"], json!([3]));
        assert_eq!(f["min"], json!([1.0, 10.0]));
        assert_eq!(f["max"], json!([7.0, 40.0]));
        let mean = f["mean"][0].as_f64().unwrap();
        assert!((mean - 13.0 / 3.0).abs() < 1e-12);
        let std = f["std"][1].as_f64().unwrap();
        let want = ((100.0f64 + 900.0 + 1600.0) / 3.0 - (80.0f64 / 3.0).powi(2)).sqrt();
        assert!((std - want).abs() < 1e-9);
        assert_eq!(f["q50"], json!([5.0, 30.0]));
        let z = &v["z"];
        assert_eq!(z["count"], json!([4]));
        assert_eq!(z["mean"], json!([2.5]));
        assert_eq!(z["q50"], json!([2.0]));
        assert_eq!(z["q99"].as_array().unwrap()[0].as_f64().unwrap(), 2.0 + 2.0 * (0.99 * 3.0 - 2.0));
    }
}
