//! `pdd cluster`: drivers clustered by their driving, as the paper's evaluation does. One
//! behaviour feature vector per driver (the mean over the training routes of the split
//! of each route's features, [`features`]), standardized, k-means with seeded restarts, k fixed or chosen by
//! silhouette ([`algorithm`]). Writes `clusters.json` (assignments, centroids, scaler,
//! features, PCA), `pca.svg` and `artifact.json`, in `<out>.partial` renamed when complete.

pub mod algorithm;
pub mod errors;
pub mod features;
pub mod hyperparams;
pub mod plot;

pub use errors::ClusterError;
pub use hyperparams::ClusterParams;

use crate::artifact::{ArtifactMeta, Splits, ARTIFACT_FILE};
use crate::checksum::sha256_hex;
use crate::staging::Staging;
use crate::stats::scan::Dataset;
use algorithm::Scaler;
use ndarray::Array2;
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
    pub route_reference: Option<BTreeMap<String, features::RouteReference>>,
    pub drivers: Vec<DriverAssignment>,
    pub pca: Pca,
}

impl Clusters {
    pub fn read(dir: &Path) -> Result<Self, ClusterError> {
        let path = dir.join(CLUSTERS_FILE);
        let bytes = std::fs::read(&path).map_err(crate::staging::io_at(&path))?;
        Ok(serde_json::from_slice(&bytes)?)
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
        z.rows().into_iter().map(|r| algorithm::nearest(&c, r)).collect()
    }

    pub fn cluster_of(&self, driver: &str) -> Option<usize> {
        self.drivers.iter().find(|d| d.driver_id == driver).map(|d| d.cluster)
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> crate::staging::OutputError {
    crate::staging::io_at(path)
}

pub fn run(params: ClusterParams) -> Result<Clusters, ClusterError> {
    if params.out.exists() && !params.force {
        return Err(crate::staging::OutputError::Exists(params.out.clone()).into());
    }
    let splits_bytes = std::fs::read(&params.splits).map_err(io(&params.splits))?;
    let splits = Splits::read(&params.splits)?;
    let ds = Dataset::open(&params.dataset)?;
    let mut drivers: Vec<String> = splits.id_drivers.iter().chain(&splits.ood_drivers).cloned().collect();
    drivers.sort();
    let checked = params.check(drivers.len())?;
    let p = &checked.p;

    let (table, route_reference) = if p.route_normalization {
        // References from the in-distribution drivers' logs of every route (population
        // statistics of the test routes too: roll-outs are compared with how people drive
        // the route); the clusters themselves are fitted on training routes only.
        let mut all = features::behaviour_features(&ds, None, &["driver_id", "route_id"], &p.features)?;
        let refs = features::route_references(&all, &splits.id_drivers);
        features::normalize_by_route(&mut all, &refs);
        (only_routes(all, &splits.train_routes), Some(refs))
    } else {
        (features::behaviour_features(&ds, Some(&splits.train_routes), &["driver_id", "route_id"], &p.features)?, None)
    };
    let (with_data, means) = features::mean_by_driver(&table);
    let row_of: BTreeMap<&str, usize> = with_data.iter().enumerate().map(|(i, d)| (d.as_str(), i)).collect();
    let mut raw = Array2::from_elem((drivers.len(), p.features.len()), f64::NAN);
    for (i, d) in drivers.iter().enumerate() {
        // A driver without training-route frames keeps all-missing features (imputed).
        if let Some(&r) = row_of.get(d.as_str()) {
            raw.row_mut(i).assign(&means.row(r));
        }
    }
    let scaler = Scaler::fit(&raw);
    let z = scaler.transform(&raw);

    let mut tried = BTreeMap::new();
    let mut best: Option<(usize, algorithm::Fitted, Option<f64>)> = None;
    for &k in &checked.ks {
        let fitted = algorithm::kmeans(&z, k, p.restarts, p.max_iterations, p.tolerance, p.seed)?;
        let sil = (k >= 2 && k < drivers.len()).then(|| algorithm::silhouette(&z, &fitted.labels));
        if let Some(s) = sil {
            tried.insert(k.to_string(), s);
        }
        let better = match &best {
            None => true,
            Some((_, _, bs)) => sil.unwrap_or(f64::NEG_INFINITY) > bs.unwrap_or(f64::NEG_INFINITY),
        };
        if better {
            best = Some((k, fitted, sil));
        }
    }
    let (k, fitted, silhouette) = best.expect("at least one k is tried");
    let (components, proj, ratio) = algorithm::pca2(&z);
    let mut sizes = vec![0; k];
    for &l in &fitted.labels {
        sizes[l] += 1;
    }
    let assignments: Vec<DriverAssignment> = drivers
        .iter()
        .enumerate()
        .map(|(i, d)| DriverAssignment {
            driver_id: d.clone(),
            split: if splits.is_ood(d) { "ood".into() } else { "id".into() },
            cluster: fitted.labels[i],
            distance: algorithm::nearest(&fitted.centroids, z.row(i)).1,
            features: raw.row(i).iter().map(|v| v.is_finite().then_some(*v)).collect(),
            pca: [proj[[i, 0]], proj[[i, 1]]],
        })
        .collect();
    let clusters = Clusters {
        format: CLUSTERS_FORMAT.into(),
        dataset: ds.root.display().to_string(),
        splits: crate::checksum::absolute_display(&p.splits),
        k,
        k_selection: KSelection { method: if p.k.is_some() { "fixed".into() } else { "silhouette".into() }, silhouette_by_k: tried },
        features: p.features.clone(),
        scaler,
        centroids: fitted.centroids.rows().into_iter().map(|r| r.to_vec()).collect(),
        cluster_sizes: sizes,
        inertia: fitted.inertia,
        silhouette,
        seed: p.seed,
        restarts: p.restarts,
        trained_routes: splits.train_routes.clone(),
        route_reference,
        drivers: assignments,
        pca: Pca { components: components.rows().into_iter().map(|r| r.to_vec()).collect(), explained_variance_ratio: ratio },
    };

    let staging = Staging::begin(&p.out).map_err(io(&p.out))?;
    let write = |name: &str, bytes: &[u8]| std::fs::write(staging.tmp.join(name), bytes).map_err(io(&staging.tmp));
    write(CLUSTERS_FILE, &serde_json::to_vec_pretty(&clusters)?)?;
    let points: Vec<plot::Point<'_>> =
        clusters.drivers.iter().map(|d| plot::Point { label: &d.driver_id, xy: d.pca, cluster: d.cluster, ood: d.split == "ood" }).collect();
    write("pca.svg", plot::pca_svg(&points, k, ratio).as_bytes())?;
    let meta = ArtifactMeta {
        kind: "clusters".into(),
        pdd_version: env!("CARGO_PKG_VERSION").into(),
        splits: clusters.splits.clone(),
        splits_sha256: sha256_hex(&splits_bytes),
        trained_drivers: drivers.clone(),
        trained_routes: splits.train_routes.clone(),
        ood_drivers_allowed: true,
    };
    write(ARTIFACT_FILE, &serde_json::to_vec_pretty(&meta)?)?;
    staging.finish().map_err(io(&p.out))?;
    Ok(clusters)
}

/// The rows of a feature table on the given routes.
fn only_routes(t: features::FeatureTable, routes: &[String]) -> features::FeatureTable {
    let keep: Vec<usize> = (0..t.keys.len()).filter(|&i| routes.contains(&t.keys[i][1])).collect();
    features::FeatureTable {
        keys: keep.iter().map(|&i| t.keys[i].clone()).collect(),
        names: t.names.clone(),
        values: t.values.select(ndarray::Axis(0), &keep),
    }
}
