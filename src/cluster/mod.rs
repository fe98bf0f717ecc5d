//! `pdd cluster`: drivers clustered by their driving, as the paper's evaluation does. One
//! behaviour feature vector per driver (the mean over the training routes of the split of
//! each route's features, [`features`]), standardized and weighted by the driver signal each
//! feature carries ([`reliability`]), k-means with seeded restarts, k fixed or chosen by
//! silhouette ([`algorithm`]) with the bootstrap stability of each k beside it
//! ([`stability`]); [`fit`] is all of it on a feature table. Writes `clusters.json` (its type,
//! [`Clusters`], lives with the dataset's other artifacts), `pca.svg` and `artifact.json`, in
//! `<out>.partial` renamed when complete.
pub mod algorithm;
pub mod error;
pub mod features;
pub mod params;
pub mod plot;
pub mod reliability;
pub mod stability;

pub use crate::dataset::clusters::{
    AlternativeFit, Clusters, DriverAssignment, FeatureReliability, KSelection, Pca, RouteReference, CLUSTERS_FILE, CLUSTERS_FORMAT,
};
pub use error::ClusterError;
pub use params::{ClusterConfig, ClusterParams, FeatureWeighting};

use crate::checksum::sha256_hex;
use crate::dataset::artifact::{ArtifactMeta, ARTIFACT_FILE};
use crate::dataset::{Dataset, Splits};
use crate::error::io_at;
use crate::staging::{Resume, Staging};
use algorithm::{Fitted, Scaler};
use ndarray::Array2;
use std::collections::BTreeMap;

pub fn run(p: &ClusterParams, progress: &indicatif::ProgressBar) -> Result<Clusters, ClusterError> {
    let c = &p.config;
    c.check()?;
    crate::error::input_file("splits", &p.splits, crate::dataset::splits::SPLITS_EXPECTED)?;
    crate::staging::refuse_existing(&p.out, p.force)?;
    let splits_bytes = std::fs::read(&p.splits).map_err(io_at(&p.splits))?;
    let splits = Splits::read(&p.splits)?;
    let ds = Dataset::open(&p.dataset)?;
    let drivers = splits.all_drivers();
    let ks = c.ks(drivers.len())?;

    progress.set_message("behaviour features");
    let all = features::behaviour_features(&ds, None, &["driver_id", "route_id"], &c.features)?;
    progress.set_message("k-means");
    let f = fit(all, &splits.id_drivers, &splits.train_routes, &drivers, c, &ks)?;
    let assignments: Vec<DriverAssignment> = drivers
        .iter()
        .enumerate()
        .map(|(i, d)| DriverAssignment {
            driver_id: d.clone(),
            split: splits.label(d).into(),
            cluster: f.fitted.labels[i],
            distance: algorithm::nearest(&f.fitted.centroids, f.z.row(i)).1,
            features: f.raw.row(i).iter().map(|v| v.is_finite().then_some(*v)).collect(),
            pca: [f.pca.1[[i, 0]], f.pca.1[[i, 1]]],
        })
        .collect();
    let clusters = Clusters {
        format: CLUSTERS_FORMAT.into(),
        dataset: ds.root.display().to_string(),
        splits: crate::checksum::absolute_display(&p.splits),
        k: f.k,
        k_selection: f.k_selection.clone(),
        features: c.features.clone(),
        scaler: f.scaler.clone(),
        centroids: f.fitted.centroids.rows().into_iter().map(|r| r.to_vec()).collect(),
        cluster_sizes: sizes(&f.fitted.labels, f.k),
        inertia: f.fitted.inertia,
        silhouette: f.silhouette,
        seed: c.seed,
        restarts: c.restarts,
        trained_routes: splits.train_routes.clone(),
        route_reference: f.route_reference.clone(),
        drivers: assignments,
        pca: Pca { components: f.pca.0.rows().into_iter().map(|r| r.to_vec()).collect(), explained_variance_ratio: f.pca.2 },
        alternatives: alternatives(&f.z, c, f.k)?,
        feature_reliability: f.reliability.clone(),
        warnings: f.warnings.clone(),
    };
    write(p, &clusters, &splits, &splits_bytes, f.pca.2)?;
    Ok(clusters)
}

/// What the clustering fits from the drivers' (driver, route) feature rows.
#[derive(Debug, Clone)]
pub struct Fit {
    /// Each driver's feature vector (rows in the drivers' order; all-missing for a driver
    /// without training-route rows, imputed by the scaler).
    pub raw: Array2<f64>,
    pub scaler: Scaler,
    /// `raw` standardized and weighted.
    pub z: Array2<f64>,
    pub reliability: Vec<FeatureReliability>,
    pub warnings: Vec<String>,
    pub k: usize,
    pub fitted: Fitted,
    pub silhouette: Option<f64>,
    pub k_selection: KSelection,
    pub route_reference: Option<BTreeMap<String, RouteReference>>,
    /// PCA of `z`: (components, projections, explained variance ratios).
    pub pca: (Array2<f64>, Array2<f64>, [f64; 2]),
}

/// Fits the clusters of `drivers` from `all`, the feature rows of every (driver, route):
/// route normalization against the in-distribution drivers' rows of each route (when on),
/// the training routes' rows averaged per driver, each feature's reliability and weight,
/// standardization, k-means at each k of `ks` (the best by silhouette) with the bootstrap
/// stability of each.
pub fn fit(
    mut all: features::FeatureTable,
    id_drivers: &[String],
    train_routes: &[String],
    drivers: &[String],
    c: &ClusterConfig,
    ks: &[usize],
) -> Result<Fit, ClusterError> {
    // References from the in-distribution drivers' logs of every route (population
    // statistics of the test routes too: roll-outs are compared with how people drive the
    // route); the clusters themselves are fitted on training routes only.
    let route_reference = c.route_normalization.then(|| {
        let refs = features::route_references(&all, id_drivers);
        features::normalize_by_route(&mut all, &refs);
        refs
    });
    let table = only_rows(all, |k| train_routes.contains(&k[1]) && drivers.contains(&k[0]));
    let (with_data, means) = features::mean_by_driver(&table);
    let row_of: BTreeMap<&str, usize> = with_data.iter().enumerate().map(|(i, d)| (d.as_str(), i)).collect();
    let mut raw = Array2::from_elem((drivers.len(), table.names.len()), f64::NAN);
    for (i, d) in drivers.iter().enumerate() {
        if let Some(&r) = row_of.get(d.as_str()) {
            raw.row_mut(i).assign(&means.row(r));
        }
    }
    let mut rel = reliability::reliability(&table);
    let mut scaler = Scaler::fit(&raw);
    let warnings = match c.feature_weighting {
        FeatureWeighting::Reliability => {
            let w = reliability::weights(&mut rel, c.min_icc);
            scaler.weight = rel.iter().map(|r| r.weight).collect();
            w
        }
        FeatureWeighting::None => reliability::unweighted_warnings(&rel, c.min_icc),
    };
    let z = scaler.transform(&raw);
    let rows = stability::rows_by_driver(&table, drivers);
    let (k, fitted, silhouette, k_selection) = best_k(&z, c, ks, |k, labels| {
        if c.bootstrap == 0 || k < 2 {
            return Ok(None);
        }
        stability::stability(&table, &rows, &scaler, c, k, labels).map(Some)
    })?;
    let pca = algorithm::pca2(&z);
    Ok(Fit { raw, scaler, z, reliability: rel, warnings, k, fitted, silhouette, k_selection, route_reference, pca })
}

fn sizes(labels: &[usize], k: usize) -> Vec<usize> {
    let mut sizes = vec![0; k];
    for &l in labels {
        sizes[l] += 1;
    }
    sizes
}

/// k-means for every k of `ks`, and the best by silhouette: (k, fit, its silhouette, how k
/// was chosen: the silhouette and the stability of every k tried, and where the most
/// stable k is another, what each prefers).
fn best_k(
    z: &Array2<f64>,
    c: &ClusterConfig,
    ks: &[usize],
    stability_of: impl Fn(usize, &[usize]) -> Result<Option<f64>, ClusterError>,
) -> Result<(usize, Fitted, Option<f64>, KSelection), ClusterError> {
    let n = z.nrows();
    let (mut silhouette_by_k, mut stability_by_k) = (BTreeMap::new(), BTreeMap::new());
    let mut best: Option<(usize, Fitted, Option<f64>)> = None;
    let mut most_stable: Option<(usize, f64)> = None;
    for &k in ks {
        let fitted = algorithm::kmeans(z, k, c.restarts, c.max_iterations, c.tolerance, c.seed)?;
        let sil = (k >= 2 && k < n).then(|| algorithm::silhouette(z, &fitted.labels));
        if let Some(s) = sil {
            silhouette_by_k.insert(k.to_string(), s);
        }
        if let Some(st) = stability_of(k, &fitted.labels)? {
            stability_by_k.insert(k.to_string(), st);
            if most_stable.is_none_or(|(_, b)| st > b) {
                most_stable = Some((k, st));
            }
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
    let disagreement = most_stable.filter(|&(sk, _)| sk != k && c.k.is_none()).map(|(sk, st)| {
        format!(
            "the silhouette picks k = {k} (stability {:.2}), the bootstrap stability prefers k = {sk} ({st:.2}, silhouette {:.3}): compare both (`--k {sk}`)",
            stability_by_k.get(&k.to_string()).copied().unwrap_or(f64::NAN),
            silhouette_by_k.get(&sk.to_string()).copied().unwrap_or(f64::NAN)
        )
    });
    let method = if c.k.is_some() { "fixed" } else { "silhouette" };
    Ok((k, fitted, silhouette, KSelection { method: method.into(), silhouette_by_k, stability_by_k, disagreement }))
}

/// k-means at each k of `also_k` other than the chosen `k` that the drivers allow.
fn alternatives(z: &Array2<f64>, c: &ClusterConfig, k: usize) -> Result<Vec<AlternativeFit>, ClusterError> {
    let n = z.nrows();
    let mut ks: Vec<usize> = c.also_k.iter().copied().filter(|&a| a != k && a >= 1 && a <= n).collect();
    ks.sort_unstable();
    ks.dedup();
    ks.into_iter()
        .map(|a| {
            let f = algorithm::kmeans(z, a, c.restarts, c.max_iterations, c.tolerance, c.seed)?;
            Ok(AlternativeFit {
                k: a,
                distances: (0..n).map(|i| algorithm::nearest(&f.centroids, z.row(i)).1).collect(),
                silhouette: (a >= 2 && a < n).then(|| algorithm::silhouette(z, &f.labels)),
                centroids: f.centroids.rows().into_iter().map(|r| r.to_vec()).collect(),
                cluster_sizes: sizes(&f.labels, a),
                inertia: f.inertia,
                clusters: f.labels,
            })
        })
        .collect()
}

/// Writes clusters.json, pca.svg and artifact.json.
fn write(p: &ClusterParams, clusters: &Clusters, splits: &Splits, splits_bytes: &[u8], ratio: [f64; 2]) -> Result<(), ClusterError> {
    let staging = Staging::start(&p.out, p.force, Resume::No)?;
    clusters.write(&staging.tmp)?;
    let points: Vec<plot::Point<'_>> =
        clusters.drivers.iter().map(|d| plot::Point { label: &d.driver_id, xy: d.pca, cluster: d.cluster, ood: d.split == "ood" }).collect();
    let svg = staging.tmp.join("pca.svg");
    std::fs::write(&svg, plot::pca_svg(&points, clusters.k, ratio, &clusters.fit_notes())).map_err(io_at(&svg))?;
    let meta = ArtifactMeta {
        kind: "clusters".into(),
        pdd_version: env!("CARGO_PKG_VERSION").into(),
        splits: clusters.splits.clone(),
        splits_sha256: sha256_hex(splits_bytes),
        trained_drivers: clusters.drivers.iter().map(|d| d.driver_id.clone()).collect(),
        trained_routes: splits.train_routes.clone(),
        ood_drivers_allowed: true,
    };
    crate::files::write_json(&staging.tmp.join(ARTIFACT_FILE), &meta)?;
    Ok(staging.finish()?)
}

/// The rows of a feature table whose keys `keep` accepts.
fn only_rows(t: features::FeatureTable, keep: impl Fn(&[String]) -> bool) -> features::FeatureTable {
    let idx: Vec<usize> = (0..t.keys.len()).filter(|&i| keep(&t.keys[i])).collect();
    features::FeatureTable {
        keys: idx.iter().map(|&i| t.keys[i].clone()).collect(),
        names: t.names.clone(),
        values: t.values.select(ndarray::Axis(0), &idx),
    }
}
