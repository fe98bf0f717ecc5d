//! `clusters.json` of `pdd cluster`: the drivers' clusters, the centroids and the scaler
//! that standardizes behaviour features, the per-route references features are normalized
//! against, and the PCA of the plot. Written by `pdd cluster`; read by `pdd align-score`, the
//! policy evaluation and the report, which assign roll-outs to the nearest centroid.

use super::error::DatasetError;
use ndarray::{Array2, ArrayView1, Axis};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

pub const CLUSTERS_FORMAT: &str = "pdd-clusters/1";
pub const CLUSTERS_FILE: &str = "clusters.json";

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KSelection {
    /// `fixed` or `silhouette`.
    pub method: String,
    /// Mean silhouette of each k tried.
    pub silhouette_by_k: BTreeMap<String, f64>,
    /// Stability of each k tried: the mean adjusted Rand index between the clustering of the
    /// drivers and the clusterings of bootstrap resamples of each driver's routes (absent
    /// with `bootstrap = 0`).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub stability_by_k: BTreeMap<String, f64>,
    /// Where the most stable k is not the one chosen: what each criterion prefers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disagreement: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DriverAssignment {
    pub driver_id: String,
    /// `id` or `ood`.
    pub split: String,
    pub cluster: usize,
    /// Distance to its centroid in standardized units.
    pub distance: f64,
    /// The driver's feature vector before standardization: the mean over its training
    /// routes (of route-normalized values unless that is off); null where undefined
    /// (imputed with the mean for clustering).
    pub features: Vec<Option<f64>>,
    pub pca: [f64; 2],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pca {
    pub components: Vec<Vec<f64>>,
    pub explained_variance_ratio: [f64; 2],
}

/// `clusters.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Clusters {
    pub format: String,
    pub dataset: String,
    pub splits: String,
    pub k: usize,
    pub k_selection: KSelection,
    pub features: Vec<String>,
    pub scaler: Scaler,
    /// Centroids in standardized feature space, one row per cluster.
    pub centroids: Vec<Vec<f64>>,
    pub cluster_sizes: Vec<usize>,
    pub inertia: f64,
    pub silhouette: Option<f64>,
    pub seed: u64,
    pub restarts: usize,
    pub trained_routes: Vec<String>,
    /// Per-route references the features are standardized against before clustering
    /// (absent when route normalization is off).
    pub route_reference: Option<BTreeMap<String, RouteReference>>,
    pub drivers: Vec<DriverAssignment>,
    pub pca: Pca,
    /// Fits at the other k values the cluster config asks to report beside the chosen one
    /// (`also_k`), on the same standardized features.
    #[serde(default)]
    pub alternatives: Vec<AlternativeFit>,
    /// Per feature, how much of its variance lies between drivers rather than between a
    /// driver's own training routes, and its weight in the clustering.
    #[serde(default)]
    pub feature_reliability: Vec<FeatureReliability>,
    /// What the run found worth a look (features without driver signal, ...).
    #[serde(default)]
    pub warnings: Vec<String>,
}

/// One feature's variance decomposition over the (driver, training route) rows, drivers as
/// groups (one-way analysis of variance; `pdd cluster`'s `reliability`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeatureReliability {
    pub feature: String,
    /// ICC(1), the share of one route's variance that lies between drivers, clamped to
    /// [0, 1]; null with fewer than two drivers or no driver with two routes.
    pub icc: Option<f64>,
    /// Reliability of a driver's mean over its routes, ICC(k) = 1 - MS_within / MS_between,
    /// clamped to [0, 1]; null where `icc` is.
    pub mean_reliability: Option<f64>,
    /// Variance component between drivers (of one route's value).
    pub between_var: Option<f64>,
    /// Variance between a driver's own routes.
    pub within_var: Option<f64>,
    /// The weight of the standardized feature in the clustering (1 without weighting).
    pub weight: f64,
}

/// k-means at another k than the chosen one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AlternativeFit {
    pub k: usize,
    pub centroids: Vec<Vec<f64>>,
    pub cluster_sizes: Vec<usize>,
    pub inertia: f64,
    pub silhouette: Option<f64>,
    /// Each driver's cluster and distance to its centroid, in `drivers`' order.
    pub clusters: Vec<usize>,
    pub distances: Vec<f64>,
}

impl Clusters {
    pub fn read(dir: &Path) -> Result<Self, DatasetError> {
        Ok(crate::files::read_json_in(dir, CLUSTERS_FILE, "the output folder of `pdd cluster` (clusters.json)")?)
    }

    /// Writes `dir/clusters.json`.
    pub fn write(&self, dir: &Path) -> Result<(), DatasetError> {
        Ok(crate::files::write_json(&dir.join(CLUSTERS_FILE), self)?)
    }

    pub fn centroid_matrix(&self) -> Array2<f64> {
        let d = self.features.len();
        Array2::from_shape_fn((self.k, d), |(i, j)| self.centroids[i][j])
    }

    /// Standardizes raw feature rows with the saved scaler and assigns each its nearest
    /// centroid: (cluster, distance).
    pub fn assign(&self, raw: &Array2<f64>) -> Vec<(usize, f64)> {
        let z = self.scaler.transform(raw);
        let c = self.centroid_matrix();
        z.rows().into_iter().map(|r| nearest(&c, r)).collect()
    }

    /// The chosen fit and then each alternative one, each as clusters of its own k (the
    /// alternatives' own `alternatives` empty).
    pub fn views(&self) -> Vec<Clusters> {
        let mut out = vec![Clusters { alternatives: Vec::new(), ..self.clone() }];
        for a in &self.alternatives {
            let mut c = out[0].clone();
            c.k = a.k;
            c.centroids = a.centroids.clone();
            c.cluster_sizes = a.cluster_sizes.clone();
            c.inertia = a.inertia;
            c.silhouette = a.silhouette;
            c.k_selection.method = "fixed".into();
            for (d, (&cl, &dist)) in c.drivers.iter_mut().zip(a.clusters.iter().zip(&a.distances)) {
                d.cluster = cl;
                d.distance = dist;
            }
            out.push(c);
        }
        out
    }

    /// What a reader should know of how the clusters were found, a line each: every
    /// feature's weight and reliability, how the criteria for k compare, and the warnings.
    pub fn fit_notes(&self) -> Vec<String> {
        let mut out = Vec::new();
        if !self.feature_reliability.is_empty() {
            let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
            let parts: Vec<String> =
                self.feature_reliability.iter().map(|r| format!("{} {:.2} ({}, {})", r.feature, r.weight, f(r.icc), f(r.mean_reliability))).collect();
            out.push(format!("feature weight (ICC(1), reliability of driver means): {}", parts.join("; ")));
        }
        if !self.k_selection.stability_by_k.is_empty() {
            let s = |m: &BTreeMap<String, f64>, k: &String| m.get(k).map_or("-".to_string(), |v| format!("{v:.2}"));
            let mut ks: Vec<&String> = self.k_selection.stability_by_k.keys().chain(self.k_selection.silhouette_by_k.keys()).collect();
            ks.sort_by_key(|k| k.parse::<usize>().unwrap_or(0));
            ks.dedup();
            let parts: Vec<String> = ks
                .iter()
                .map(|k| format!("k={k} {} / {}", s(&self.k_selection.silhouette_by_k, k), s(&self.k_selection.stability_by_k, k)))
                .collect();
            out.push(format!("silhouette / bootstrap stability (mean ARI): {}", parts.join(", ")));
        }
        out.extend(self.k_selection.disagreement.iter().cloned());
        out.extend(self.warnings.iter().map(|w| format!("warning: {w}")));
        out
    }

    pub fn cluster_of(&self, driver: &str) -> Option<usize> {
        self.drivers.iter().find(|d| d.driver_id == driver).map(|d| d.cluster)
    }
}

/// How the reference drivers drive one route: per feature, mean and (population) std over
/// their logs of it. Features are compared relative to it, so that a route's own demands
/// (an overtaking route needs more steering than a stop sign) do not pass for style.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RouteReference {
    pub drivers: usize,
    /// Null where fewer than two of the drivers have the feature on this route.
    pub mean: Vec<Option<f64>>,
    pub std: Vec<Option<f64>>,
}

/// Per-feature mean and (population) standard deviation of the training rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scaler {
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
    /// Each standardized feature's weight (empty: all 1; see [`FeatureReliability`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub weight: Vec<f64>,
}

impl Scaler {
    /// Fits on the finite values of each column; a constant column gets std 1.
    pub fn fit(x: &Array2<f64>) -> Scaler {
        let (mut mean, mut std) = (Vec::new(), Vec::new());
        for col in x.axis_iter(Axis(1)) {
            let vals: Vec<f64> = col.iter().copied().filter(|v| v.is_finite()).collect();
            let m = if vals.is_empty() { 0.0 } else { vals.iter().sum::<f64>() / vals.len() as f64 };
            let var = if vals.is_empty() { 0.0 } else { vals.iter().map(|v| (v - m).powi(2)).sum::<f64>() / vals.len() as f64 };
            mean.push(m);
            std.push(if var.sqrt() > 1e-12 { var.sqrt() } else { 1.0 });
        }
        Scaler { mean, std, weight: Vec::new() }
    }

    /// Standardizes and weights; a missing (non-finite) value becomes the mean, i.e. 0.
    pub fn transform(&self, x: &Array2<f64>) -> Array2<f64> {
        let mut out = x.clone();
        for ((_, j), v) in out.indexed_iter_mut() {
            let w = self.weight.get(j).copied().unwrap_or(1.0);
            *v = if v.is_finite() { w * (*v - self.mean[j]) / self.std[j] } else { 0.0 };
        }
        out
    }
}

/// The nearest centroid (lowest index on ties) and the Euclidean distance to it.
pub fn nearest(centroids: &Array2<f64>, x: ArrayView1<'_, f64>) -> (usize, f64) {
    let mut best = (0, f64::INFINITY);
    for (c, row) in centroids.rows().into_iter().enumerate() {
        let d = row.iter().zip(x.iter()).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
        if d < best.1 {
            best = (c, d);
        }
    }
    best
}
