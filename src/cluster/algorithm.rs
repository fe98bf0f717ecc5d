//! The clustering algorithms: standardization (with mean imputation), k-means from
//! linfa-clustering with seeded k-means++ restarts, the silhouette score, nearest-centroid
//! assignment, and a two-component PCA for the plot (Jacobi eigen-decomposition of the
//! covariance of the standardized features).

use super::error::ClusterError;
pub use crate::dataset::clusters::{nearest, Scaler};
use linfa::prelude::*;
use linfa_clustering::KMeans;
use ndarray::{Array1, Array2, ArrayView1, Axis};
use rand_xoshiro::rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256Plus;

/// A fitted k-means model.
#[derive(Debug, Clone)]
pub struct Fitted {
    pub centroids: Array2<f64>,
    pub labels: Vec<usize>,
    pub inertia: f64,
}

pub fn kmeans(x: &Array2<f64>, k: usize, restarts: usize, max_iterations: u64, tolerance: f64, seed: u64) -> Result<Fitted, ClusterError> {
    let data = DatasetBase::from(x.clone());
    let model = KMeans::params_with_rng(k, Xoshiro256Plus::seed_from_u64(seed))
        .n_runs(restarts)
        .max_n_iterations(max_iterations)
        .tolerance(tolerance)
        .fit(&data)
        .map_err(|e| ClusterError::KMeans(e.to_string()))?;
    let centroids = model.centroids().clone();
    let labels: Vec<usize> = x.rows().into_iter().map(|r| nearest(&centroids, r).0).collect();
    let inertia = x.rows().into_iter().map(|r| nearest(&centroids, r).1.powi(2)).sum();
    Ok(Fitted { centroids, labels, inertia })
}

fn dist(a: ArrayView1<'_, f64>, b: ArrayView1<'_, f64>) -> f64 {
    a.iter().zip(b.iter()).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
}

/// The adjusted Rand index of two labelings of the same items (1: the same partition up to
/// label names; about 0: as alike as chance; 1 when both put everything in one cluster).
pub fn adjusted_rand(a: &[usize], b: &[usize]) -> f64 {
    let n = a.len();
    let choose2 = |x: f64| x * (x - 1.0) / 2.0;
    let (ka, kb) = (a.iter().max().map_or(0, |m| m + 1), b.iter().max().map_or(0, |m| m + 1));
    let mut table = vec![vec![0.0f64; kb]; ka];
    for (&x, &y) in a.iter().zip(b) {
        table[x][y] += 1.0;
    }
    let index: f64 = table.iter().flatten().map(|&c| choose2(c)).sum();
    let rows: f64 = table.iter().map(|r| choose2(r.iter().sum())).sum();
    let cols: f64 = (0..kb).map(|j| choose2(table.iter().map(|r| r[j]).sum())).sum();
    let expected = rows * cols / choose2(n as f64).max(1.0);
    let max = (rows + cols) / 2.0;
    if (max - expected).abs() < 1e-12 {
        return 1.0;
    }
    (index - expected) / (max - expected)
}

/// Mean silhouette coefficient (Euclidean); a point alone in its cluster scores 0.
pub fn silhouette(x: &Array2<f64>, labels: &[usize]) -> f64 {
    let n = x.nrows();
    let k = labels.iter().copied().max().map_or(0, |m| m + 1);
    let mut total = 0.0;
    for i in 0..n {
        let mut sums = vec![0.0; k];
        let mut counts = vec![0usize; k];
        for j in 0..n {
            if i != j {
                sums[labels[j]] += dist(x.row(i), x.row(j));
                counts[labels[j]] += 1;
            }
        }
        let own = labels[i];
        if counts[own] == 0 {
            continue;
        }
        let a = sums[own] / counts[own] as f64;
        let b = (0..k).filter(|&c| c != own && counts[c] > 0).map(|c| sums[c] / counts[c] as f64).fold(f64::INFINITY, f64::min);
        if b.is_finite() {
            total += (b - a) / a.max(b);
        }
    }
    total / n as f64
}

/// The first two principal components of standardized rows: (components 2×d, projections
/// n×2, explained variance ratios). Signs are fixed so that each component's largest
/// loading is positive.
pub fn pca2(x: &Array2<f64>) -> (Array2<f64>, Array2<f64>, [f64; 2]) {
    let (comps, proj, ratio) = pca(x, 2);
    (comps, proj, [ratio[0], ratio[1]])
}

/// The first `m` principal components of rows `x`: (components m×d, the centred rows'
/// projections n×m, explained variance ratios; rows beyond the width d are 0). Signs are
/// fixed so that each component's largest loading is positive.
pub fn pca(x: &Array2<f64>, m: usize) -> (Array2<f64>, Array2<f64>, Vec<f64>) {
    let (n, d) = x.dim();
    let mean = x.mean_axis(Axis(0)).unwrap_or_else(|| Array1::zeros(d));
    let centred = x - &mean;
    let cov = centred.t().dot(&centred) / (n.max(2) - 1) as f64;
    let (vals, vecs) = jacobi_eigen(cov);
    let mut order: Vec<usize> = (0..d).collect();
    order.sort_by(|&a, &b| vals[b].total_cmp(&vals[a]));
    let total: f64 = vals.iter().sum::<f64>().max(1e-300);
    let mut comps = Array2::zeros((m, d));
    let mut ratio = vec![0.0; m];
    for (r, &i) in order.iter().take(m).enumerate() {
        let mut v = vecs.column(i).to_owned();
        let big = v.iter().copied().fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
        if big < 0.0 {
            v.mapv_inplace(|x| -x);
        }
        comps.row_mut(r).assign(&v);
        ratio[r] = vals[i] / total;
    }
    let proj = centred.dot(&comps.t());
    (comps, proj, ratio)
}

/// Eigenvalues and eigenvectors (columns) of a symmetric matrix, cyclic Jacobi rotations.
pub fn jacobi_eigen(mut a: Array2<f64>) -> (Vec<f64>, Array2<f64>) {
    let d = a.nrows();
    let mut v = Array2::<f64>::eye(d);
    for _sweep in 0..100 {
        let off: f64 = (0..d).flat_map(|i| (0..d).filter(move |&j| j != i).map(move |j| (i, j))).map(|(i, j)| a[[i, j]].powi(2)).sum();
        if off < 1e-24 {
            break;
        }
        for p in 0..d {
            for q in p + 1..d {
                if a[[p, q]].abs() < 1e-300 {
                    continue;
                }
                // The rotation that zeroes a[p][q].
                let theta = (a[[q, q]] - a[[p, p]]) / (2.0 * a[[p, q]]);
                let t = if theta >= 0.0 { 1.0 } else { -1.0 } / (theta.abs() + (theta * theta + 1.0).sqrt());
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..d {
                    let (akp, akq) = (a[[k, p]], a[[k, q]]);
                    a[[k, p]] = c * akp - s * akq;
                    a[[k, q]] = s * akp + c * akq;
                }
                for k in 0..d {
                    let (apk, aqk) = (a[[p, k]], a[[q, k]]);
                    a[[p, k]] = c * apk - s * aqk;
                    a[[q, k]] = s * apk + c * aqk;
                }
                for k in 0..d {
                    let (vkp, vkq) = (v[[k, p]], v[[k, q]]);
                    v[[k, p]] = c * vkp - s * vkq;
                    v[[k, q]] = s * vkp + c * vkq;
                }
            }
        }
    }
    ((0..d).map(|i| a[[i, i]]).collect(), v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// Three well-separated blobs of 10 points in 4-D.
    fn blobs() -> (Array2<f64>, Vec<usize>) {
        let centres = [[0.0, 0.0, 0.0, 0.0], [6.0, 0.0, 3.0, 0.0], [0.0, 6.0, -3.0, 2.0]];
        let mut rng = Rng::stream(3, &[]);
        let mut x = Array2::zeros((30, 4));
        let mut truth = Vec::new();
        for i in 0..30 {
            let c = i % 3;
            truth.push(c);
            for j in 0..4 {
                x[[i, j]] = centres[c][j] + 0.5 * rng.normal();
            }
        }
        (x, truth)
    }

    #[test]
    fn kmeans_recovers_planted_clusters_and_silhouette_picks_three() {
        let (x, truth) = blobs();
        let f = kmeans(&x, 3, 5, 300, 1e-8, 1).unwrap();
        // Same partition up to label names.
        for i in 0..30 {
            for j in 0..30 {
                assert_eq!(truth[i] == truth[j], f.labels[i] == f.labels[j], "{i} {j}");
            }
        }
        let scores: Vec<f64> = (2..=5).map(|k| silhouette(&x, &kmeans(&x, k, 5, 300, 1e-8, 1).unwrap().labels)).collect();
        let best = scores.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap().0 + 2;
        assert_eq!(best, 3, "{scores:?}");
        assert!(scores[1] > 0.7);
    }

    #[test]
    fn adjusted_rand_by_hand() {
        assert_eq!(adjusted_rand(&[0, 0, 1, 1], &[1, 1, 0, 0]), 1.0);
        // a = {01}{23}, b = {0}{123}: pairs together in both 1 (23); rows 2, columns 3, of
        // 6 pairs: expected 1, max 2.5: (1 - 1) / (2.5 - 1) = 0.
        assert!(adjusted_rand(&[0, 0, 1, 1], &[0, 1, 1, 1]).abs() < 1e-12);
        assert!(adjusted_rand(&[0, 0, 0, 1, 1, 1], &[0, 0, 1, 1, 2, 2]) < 0.5);
    }

    #[test]
    fn silhouette_by_hand() {
        // Two tight pairs on a line: a = 1 for every point, b = the mean distance to the
        // other pair (10.5 for the outer points, 9.5 for the inner ones).
        let x = Array2::from_shape_vec((4, 1), vec![0.0, 1.0, 10.0, 11.0]).unwrap();
        let s = silhouette(&x, &[0, 0, 1, 1]);
        let point = |a: f64, b: f64| (b - a) / a.max(b);
        let expect = (point(1.0, 10.5) + point(1.0, 9.5) + point(1.0, 9.5) + point(1.0, 10.5)) / 4.0;
        assert!((s - expect).abs() < 1e-12);
    }

    #[test]
    fn pca_finds_the_dominant_direction_and_scaler_imputes() {
        let mut rng = Rng::stream(5, &[]);
        let mut x = Array2::zeros((50, 3));
        for i in 0..50 {
            let t = rng.normal() * 3.0;
            x[[i, 0]] = t;
            x[[i, 1]] = 2.0 * t + 0.1 * rng.normal();
            x[[i, 2]] = 0.1 * rng.normal();
        }
        let (comps, proj, ratio) = pca2(&x);
        let dir = [1.0 / 5f64.sqrt(), 2.0 / 5f64.sqrt(), 0.0];
        let dot: f64 = (0..3).map(|j| comps[[0, j]] * dir[j]).sum();
        assert!(dot > 0.999, "{comps:?}");
        assert!(ratio[0] > 0.99 && ratio[0] + ratio[1] <= 1.0 + 1e-12);
        assert_eq!(proj.dim(), (50, 2));

        let y = Array2::from_shape_vec((3, 2), vec![1.0, f64::NAN, 3.0, 4.0, 5.0, 4.0]).unwrap();
        let s = Scaler::fit(&y);
        assert_eq!((s.mean[0], s.mean[1], s.std[1]), (3.0, 4.0, 1.0));
        let z = s.transform(&y);
        assert_eq!(z[[0, 1]], 0.0);
        assert!((z[[2, 0]] - 2.0 / (8.0f64 / 3.0).sqrt()).abs() < 1e-12);
    }
}
