//! `meta/stats.json` of a LeRobot export: per numeric feature and per dimension min, max,
//! mean, std, count and the quantiles q01 ... q99, with pdd's own statistics code
//! ([`Moments::merge`], count-weighted over episodes; [`quantile_of_runs`], exact over the
//! pooled frames). A frame counts for a feature when every dimension of it is finite (the
//! human controls of a log without them are NaN). Values are pooled as float32 (the dtype
//! of the exported feature groups); a feature that is constant over an episode (the user
//! embedding, the episode and task index) is pooled as one run per episode.
//!
//! The camera gets LeRobot's image statistics ([`ImageStats`]): per channel, over the pixels
//! of the frames LeRobot itself samples from an episode (`sample_indices`: all of a short
//! episode, then about n^0.75 evenly spaced, at least 100), strided down as LeRobot does
//! past 300 pixels, in [0, 1], shaped (3, 1, 1), `count` the sampled frames. Pixels are
//! pooled in per-channel histograms, so their quantiles are exact too.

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

/// LeRobot's `estimate_num_samples`: how many of an episode's `n` frames its image
/// statistics sample.
pub fn image_samples(n: usize) -> usize {
    let floor = n.min(100);
    floor.max(((n as f64).powf(0.75) as usize).min(10_000))
}

/// LeRobot's `sample_indices`: `image_samples(n)` frame indices evenly spaced over 0..n-1,
/// rounded half to even (numpy's rounding).
pub fn image_sample_indices(n: usize) -> Vec<usize> {
    let k = image_samples(n);
    match k {
        0 => Vec::new(),
        1 => vec![0],
        _ => (0..k).map(|i| (i as f64 * (n - 1) as f64 / (k - 1) as f64).round_ties_even() as usize).collect(),
    }
}

/// LeRobot's `auto_downsample_height_width`: the pixel stride of an image of `w` x `h`.
pub fn image_stride(w: usize, h: usize) -> usize {
    if w.max(h) < 300 {
        1
    } else {
        (if w > h { w / 150 } else { h / 150 }).max(1)
    }
}

/// Per-channel pixel histograms of the sampled frames of an image feature.
pub struct ImageStats {
    hist: [[u64; 256]; 3],
    images: u64,
}

impl Default for ImageStats {
    fn default() -> Self {
        ImageStats { hist: [[0; 256]; 3], images: 0 }
    }
}

impl ImageStats {
    /// One decoded RGB frame of `w` x `h` (row-major, 3 bytes a pixel), strided.
    pub fn add_frame(&mut self, rgb: &[u8], w: usize, h: usize) {
        let step = image_stride(w, h);
        for y in (0..h).step_by(step) {
            for x in (0..w).step_by(step) {
                let p = 3 * (y * w + x);
                for c in 0..3 {
                    self.hist[c][rgb[p + c] as usize] += 1;
                }
            }
        }
        self.images += 1;
    }

    fn merge(mut self, other: ImageStats) -> ImageStats {
        for (a, b) in self.hist.iter_mut().zip(&other.hist) {
            for (x, y) in a.iter_mut().zip(b) {
                *x += y;
            }
        }
        self.images += other.images;
        self
    }

    /// The sampled frames of an episode's encoded images (JPEG or PNG), decoded in parallel,
    /// each thread holding one decoded frame at a time.
    pub fn add_episode(&mut self, images: &[Vec<u8>]) -> Result<(), String> {
        use rayon::prelude::*;
        let episode = image_sample_indices(images.len())
            .into_par_iter()
            .try_fold(ImageStats::default, |mut acc, i| {
                let img = image::load_from_memory(&images[i]).map_err(|e| format!("image {i} of the episode: {e}"))?.to_rgb8();
                acc.add_frame(img.as_raw(), img.width() as usize, img.height() as usize);
                Ok::<_, String>(acc)
            })
            .try_reduce(ImageStats::default, |a, b| Ok(a.merge(b)))?;
        *self = std::mem::take(self).merge(episode);
        Ok(())
    }

    /// The feature's entry of stats.json, or None when no frame was sampled.
    pub fn finish(&self) -> Option<Value> {
        if self.images == 0 {
            return None;
        }
        let mut per: BTreeMap<&str, Vec<Value>> = BTreeMap::new();
        for hist in &self.hist {
            let runs: Vec<(f64, u64)> = (0..256).filter(|v| hist[*v] > 0).map(|v| (v as f64 / 255.0, hist[v])).collect();
            let n: u64 = runs.iter().map(|r| r.1).sum();
            let mean = runs.iter().map(|(v, c)| v * *c as f64).sum::<f64>() / n as f64;
            let var = runs.iter().map(|(v, c)| (v - mean).powi(2) * *c as f64).sum::<f64>() / n as f64;
            let mut push = |k: &'static str, v: f64| per.entry(k).or_default().push(json!([[v]]));
            push("min", runs[0].0);
            push("max", runs[runs.len() - 1].0);
            push("mean", mean);
            push("std", var.sqrt());
            for (q, tag) in FEATURE_QUANTILES {
                push(tag, quantile_of_runs(&runs, q));
            }
        }
        let mut s: Map<String, Value> = per.into_iter().map(|(k, v)| (k.to_string(), Value::Array(v))).collect();
        s.insert("count".into(), json!([self.images]));
        Some(Value::Object(s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_sampling_follows_lerobots_heuristic() {
        // LeRobot's documented points: up to ~500 frames 100 samples, 1000 -> 177, 10000 -> 1000.
        assert_eq!([image_samples(0), image_samples(40), image_samples(160), image_samples(1000), image_samples(10_000)], [0, 40, 100, 177, 1000]);
        assert_eq!(image_sample_indices(40), (0..40).collect::<Vec<_>>());
        let idx = image_sample_indices(160);
        assert_eq!((idx.len(), idx[0], idx[99]), (100, 0, 159));
        assert!(idx.windows(2).all(|w| w[1] > w[0]));
        // numpy's np.round(np.linspace(0, n - 1, k)).astype(int), computed there: k, sum, head.
        for (n, k, sum, head) in [
            (160, 100, 7950, [0, 2, 3, 5, 6, 8, 10, 11]),
            (517, 108, 27864, [0, 5, 10, 14, 19, 24, 29, 34]),
            (1000, 177, 88412, [0, 6, 11, 17, 23, 28, 34, 40]),
        ] {
            let idx = image_sample_indices(n);
            assert_eq!((idx.len(), idx.iter().sum::<usize>(), &idx[..8]), (k, sum, &head[..]), "n = {n}");
        }
        assert_eq!([image_stride(32, 16), image_stride(1024, 512), image_stride(512, 1024), image_stride(299, 10)], [1, 6, 6, 1]);
    }

    #[test]
    fn image_statistics_are_those_of_the_strided_pixels_per_channel() {
        let mut s = ImageStats::default();
        // A 2x1 image: pixels (0, 10, 255) and (255, 20, 255); then a 1x1 (0, 30, 255).
        s.add_frame(&[0, 10, 255, 255, 20, 255], 2, 1);
        s.add_frame(&[0, 30, 255], 1, 1);
        let v = s.finish().unwrap();
        assert_eq!(v["count"], json!([2]));
        let at = |k: &str, c: usize| v[k][c][0][0].as_f64().unwrap();
        assert_eq!((at("min", 0), at("max", 0), at("min", 2), at("max", 2)), (0.0, 1.0, 1.0, 1.0));
        assert!((at("mean", 0) - 1.0 / 3.0).abs() < 1e-12 && (at("mean", 1) - 20.0 / 255.0).abs() < 1e-12);
        assert!((at("std", 1) - (200.0f64 / 3.0).sqrt() / 255.0).abs() < 1e-12);
        assert_eq!(at("std", 2), 0.0);
        assert!((at("q50", 1) - 20.0 / 255.0).abs() < 1e-12);
        assert!(ImageStats::default().finish().is_none());
    }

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
