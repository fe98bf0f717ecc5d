//! How stable a clustering is under the route-to-route noise of the drivers' own logs: each
//! bootstrap resample draws every driver's training routes with replacement, averages them
//! into its feature vector, standardizes and weights it with the fitted scaler and clusters
//! it again at the same k; the stability of k is the mean adjusted Rand index between those
//! clusterings and the one of all routes. A k whose clusters are an artefact of a few noisy
//! routes scores low even where its silhouette is high.

use super::algorithm::{adjusted_rand, kmeans};
use super::error::ClusterError;
use super::features::FeatureTable;
use super::ClusterConfig;
use crate::dataset::clusters::Scaler;
use crate::rng::Rng;
use ndarray::Array2;

/// The rows of `table` (keyed (driver, route)) of each of `drivers`.
pub fn rows_by_driver(table: &FeatureTable, drivers: &[String]) -> Vec<Vec<usize>> {
    drivers.iter().map(|d| (0..table.keys.len()).filter(|&i| &table.keys[i][0] == d).collect()).collect()
}

/// The mean adjusted Rand index, over `c.bootstrap` resamples, between `labels` (the
/// clustering at `k` of all routes) and the clustering at `k` of each resample.
pub fn stability(
    table: &FeatureTable,
    rows: &[Vec<usize>],
    scaler: &Scaler,
    c: &ClusterConfig,
    k: usize,
    labels: &[usize],
) -> Result<f64, ClusterError> {
    let d = table.names.len();
    let mut total = 0.0;
    for b in 0..c.bootstrap {
        let mut rng = Rng::stream(c.seed, &[Rng::label("bootstrap"), b as u64]);
        let mut raw = Array2::from_elem((rows.len(), d), f64::NAN);
        for (i, idx) in rows.iter().enumerate() {
            if idx.is_empty() {
                continue;
            }
            let drawn: Vec<usize> = (0..idx.len()).map(|_| idx[rng.int(0, idx.len() as i64 - 1) as usize]).collect();
            for j in 0..d {
                let vals: Vec<f64> = drawn.iter().map(|&r| table.values[[r, j]]).filter(|v| v.is_finite()).collect();
                if !vals.is_empty() {
                    raw[[i, j]] = vals.iter().sum::<f64>() / vals.len() as f64;
                }
            }
        }
        let fit = kmeans(&scaler.transform(&raw), k, c.restarts, c.max_iterations, c.tolerance, c.seed.wrapping_add(b as u64 + 1))?;
        total += adjusted_rand(labels, &fit.labels);
    }
    Ok(total / c.bootstrap.max(1) as f64)
}
