//! `pdd cluster`: drivers clustered by their driving, as the paper's evaluation does. One
//! behaviour feature vector per driver (the mean over the training routes of the split of
//! each route's features, [`features`]), standardized, k-means with seeded restarts, k fixed
//! or chosen by silhouette ([`algorithm`]). Writes `clusters.json` (its type,
//! [`Clusters`], lives with the dataset's other artifacts), `pca.svg` and `artifact.json`, in
//! `<out>.partial` renamed when complete.

pub mod algorithm;
pub mod error;
pub mod features;
pub mod params;
pub mod plot;

pub use crate::dataset::clusters::{AlternativeFit, Clusters, DriverAssignment, KSelection, Pca, RouteReference, CLUSTERS_FILE, CLUSTERS_FORMAT};
pub use error::ClusterError;
pub use params::{ClusterConfig, ClusterParams};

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
    crate::staging::refuse_existing(&p.out, p.force)?;
    let splits_bytes = std::fs::read(&p.splits).map_err(io_at(&p.splits))?;
    let splits = Splits::read(&p.splits)?;
    let ds = Dataset::open(&p.dataset)?;
    let drivers = splits.all_drivers();
    let ks = c.ks(drivers.len())?;

    progress.set_message("behaviour features");
    let (raw, route_reference) = driver_features(&ds, c, &splits, &drivers)?;
    let scaler = Scaler::fit(&raw);
    let z = scaler.transform(&raw);
    progress.set_message("k-means");
    let (k, fitted, silhouette, tried) = best_k(&z, c, &ks)?;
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
            split: splits.label(d).into(),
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
        k_selection: KSelection { method: if c.k.is_some() { "fixed".into() } else { "silhouette".into() }, silhouette_by_k: tried },
        features: c.features.clone(),
        scaler,
        centroids: fitted.centroids.rows().into_iter().map(|r| r.to_vec()).collect(),
        cluster_sizes: sizes,
        inertia: fitted.inertia,
        silhouette,
        seed: c.seed,
        restarts: c.restarts,
        trained_routes: splits.train_routes.clone(),
        route_reference,
        drivers: assignments,
        pca: Pca { components: components.rows().into_iter().map(|r| r.to_vec()).collect(), explained_variance_ratio: ratio },
        alternatives: alternatives(&z, c, k)?,
    };
    write(p, &clusters, &splits, &splits_bytes, ratio)?;
    Ok(clusters)
}

/// Each driver's feature vector (a row of `drivers`' order; all-missing for a driver without
/// training-route frames, imputed later), and the per-route references when route
/// normalization is on.
fn driver_features(
    ds: &Dataset,
    c: &ClusterConfig,
    splits: &Splits,
    drivers: &[String],
) -> Result<(Array2<f64>, Option<BTreeMap<String, RouteReference>>), ClusterError> {
    let keys = ["driver_id", "route_id"];
    let (table, route_reference) = if c.route_normalization {
        // References from the in-distribution drivers' logs of every route (population
        // statistics of the test routes too: roll-outs are compared with how people drive
        // the route); the clusters themselves are fitted on training routes only.
        let mut all = features::behaviour_features(ds, None, &keys, &c.features)?;
        let refs = features::route_references(&all, &splits.id_drivers);
        features::normalize_by_route(&mut all, &refs);
        (only_routes(all, &splits.train_routes), Some(refs))
    } else {
        (features::behaviour_features(ds, Some(&splits.train_routes), &keys, &c.features)?, None)
    };
    let (with_data, means) = features::mean_by_driver(&table);
    let row_of: BTreeMap<&str, usize> = with_data.iter().enumerate().map(|(i, d)| (d.as_str(), i)).collect();
    let mut raw = Array2::from_elem((drivers.len(), c.features.len()), f64::NAN);
    for (i, d) in drivers.iter().enumerate() {
        if let Some(&r) = row_of.get(d.as_str()) {
            raw.row_mut(i).assign(&means.row(r));
        }
    }
    Ok((raw, route_reference))
}

/// k-means for every k of `ks`, and the best by silhouette: (k, fit, its silhouette, the
/// silhouette of every k tried).
fn best_k(z: &Array2<f64>, c: &ClusterConfig, ks: &[usize]) -> Result<(usize, Fitted, Option<f64>, BTreeMap<String, f64>), ClusterError> {
    let n = z.nrows();
    let mut tried = BTreeMap::new();
    let mut best: Option<(usize, Fitted, Option<f64>)> = None;
    for &k in ks {
        let fitted = algorithm::kmeans(z, k, c.restarts, c.max_iterations, c.tolerance, c.seed)?;
        let sil = (k >= 2 && k < n).then(|| algorithm::silhouette(z, &fitted.labels));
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
    Ok((k, fitted, silhouette, tried))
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
            let mut sizes = vec![0; a];
            for &l in &f.labels {
                sizes[l] += 1;
            }
            Ok(AlternativeFit {
                k: a,
                distances: (0..n).map(|i| algorithm::nearest(&f.centroids, z.row(i)).1).collect(),
                silhouette: (a >= 2 && a < n).then(|| algorithm::silhouette(z, &f.labels)),
                centroids: f.centroids.rows().into_iter().map(|r| r.to_vec()).collect(),
                cluster_sizes: sizes,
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
    std::fs::write(&svg, plot::pca_svg(&points, clusters.k, ratio)).map_err(io_at(&svg))?;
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

/// The rows of a feature table on the given routes.
fn only_routes(t: features::FeatureTable, routes: &[String]) -> features::FeatureTable {
    let keep: Vec<usize> = (0..t.keys.len()).filter(|&i| routes.contains(&t.keys[i][1])).collect();
    features::FeatureTable {
        keys: keep.iter().map(|&i| t.keys[i].clone()).collect(),
        names: t.names.clone(),
        values: t.values.select(ndarray::Axis(0), &keep),
    }
}
