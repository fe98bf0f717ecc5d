//! Behaviour features, computed by the statistics code of `pdd stats` so that drivers and
//! roll-outs are described by the same definitions: any per-frame statistic of a route or
//! per-route quantity (`lane_changes_per_route`, `stops_per_route`, `travel_time_mean_s`).
//! A roll-out is one route; a driver is described by the mean of its training routes'
//! feature vectors (route-weighted), so both are on the same scale: a quantile of a driver's
//! pooled frames would sit further in the tail than any single route's.

use super::error::ClusterError;
use crate::dataset::clusters::RouteReference;
use crate::dataset::columns::{f64_col, str_col};
use crate::dataset::{keys, Dataset, PolarsContext};
use crate::stats::aggregate::route_count_means;
use crate::stats::derived::frames_derived;
use crate::stats::route::{frame_aggs, route_only_aggs};
use crate::stats::StatsConfig;
use ndarray::Array2;
use polars::prelude::*;

/// Feature rows: the group keys of each row, and the values (NaN where a statistic is
/// undefined, e.g. no headway on a route without a front vehicle).
#[derive(Debug, Clone)]
pub struct FeatureTable {
    pub keys: Vec<Vec<String>>,
    pub names: Vec<String>,
    pub values: Array2<f64>,
}

/// The features `names` of each group of `by` over the frames of `routes` (all routes when
/// `None`).
pub fn behaviour_features(ds: &Dataset, routes: Option<&[String]>, by: &[&str], names: &[String]) -> Result<FeatureTable, ClusterError> {
    let sp = StatsConfig::default();
    let mut frames = frames_derived(ds, &sp)?;
    if let Some(rs) = routes {
        let keep = DataFrame::new_infer_height(vec![Column::new("route_id".into(), rs.to_vec())]).at(&ds.root)?;
        frames = frames.join(keep.lazy(), [col("route_id")], [col("route_id")], JoinArgs::new(JoinType::Inner));
    }
    let by_exprs: Vec<Expr> = by.iter().map(|c| col(*c)).collect();
    let per_frame = frames.clone().group_by(by_exprs.clone()).agg(frame_aggs(&sp));
    let per_route = frames.group_by(keys()).agg(route_only_aggs()).group_by(by_exprs.clone()).agg(route_count_means());
    let table = per_frame
        .join(per_route, by_exprs.clone(), by_exprs, JoinArgs::new(JoinType::Left))
        .sort(by.iter().map(|s| s.to_string()).collect::<Vec<_>>(), SortMultipleOptions::default())
        .collect()
        .at(&ds.root)?;

    let available: Vec<String> = table
        .columns()
        .iter()
        .filter(|c| c.dtype().is_primitive_numeric() && !by.contains(&c.name().as_str()))
        .map(|c| c.name().to_string())
        .collect();
    let mut values = Array2::from_elem((table.height(), names.len()), f64::NAN);
    for (j, name) in names.iter().enumerate() {
        if !available.contains(name) {
            return Err(ClusterError::UnknownFeature { name: name.clone(), available: available.join(", ") });
        }
        for (i, v) in f64_col(&table, name)?.into_iter().enumerate() {
            values[[i, j]] = v.filter(|v| v.is_finite()).unwrap_or(f64::NAN);
        }
    }
    let key_cols: Vec<Vec<String>> = by.iter().map(|c| str_col(&table, c)).collect::<Result<_, _>>()?;
    let keys = (0..table.height()).map(|i| key_cols.iter().map(|c| c[i].clone()).collect()).collect();
    Ok(FeatureTable { keys, names: names.to_vec(), values })
}

/// The mean of each driver's rows of a (driver_id, route_id) table, ignoring undefined
/// values (NaN when a driver has none): one row per driver, in driver order.
pub fn mean_by_driver(t: &FeatureTable) -> (Vec<String>, Array2<f64>) {
    let mut drivers: Vec<String> = t.keys.iter().map(|k| k[0].clone()).collect();
    drivers.dedup();
    let d = t.names.len();
    let mut sums = Array2::<f64>::zeros((drivers.len(), d));
    let mut counts = Array2::<f64>::zeros((drivers.len(), d));
    let mut row = 0;
    for (i, k) in t.keys.iter().enumerate() {
        if k[0] != drivers[row] {
            row += 1;
        }
        for j in 0..d {
            let v = t.values[[i, j]];
            if v.is_finite() {
                sums[[row, j]] += v;
                counts[[row, j]] += 1.0;
            }
        }
    }
    let means = Array2::from_shape_fn((drivers.len(), d), |(i, j)| if counts[[i, j]] > 0.0 { sums[[i, j]] / counts[[i, j]] } else { f64::NAN });
    (drivers, means)
}

/// The reference of every route from the rows of the given drivers.
pub fn route_references(t: &FeatureTable, drivers: &[String]) -> std::collections::BTreeMap<String, RouteReference> {
    let mut rows: std::collections::BTreeMap<&str, Vec<usize>> = std::collections::BTreeMap::new();
    for (i, k) in t.keys.iter().enumerate() {
        if drivers.contains(&k[0]) {
            rows.entry(&k[1]).or_default().push(i);
        }
    }
    rows.into_iter()
        .map(|(route, idx)| {
            let (mut mean, mut std) = (Vec::new(), Vec::new());
            for j in 0..t.names.len() {
                let vals: Vec<f64> = idx.iter().map(|&i| t.values[[i, j]]).filter(|v| v.is_finite()).collect();
                let m = if vals.is_empty() { f64::NAN } else { vals.iter().sum::<f64>() / vals.len() as f64 };
                let s = if vals.len() < 2 { f64::NAN } else { (vals.iter().map(|v| (v - m).powi(2)).sum::<f64>() / vals.len() as f64).sqrt() };
                let usable = vals.len() >= 2;
                mean.push(usable.then_some(m));
                std.push(usable.then_some(s));
            }
            (route.to_string(), RouteReference { drivers: idx.len(), mean, std })
        })
        .collect()
}

/// Replaces each value by its standard score against its route's reference; a route without
/// a reference, or a feature the reference cannot scale (fewer than two values, no spread),
/// gives NaN (imputed later). Returns the routes that had no reference.
pub fn normalize_by_route(t: &mut FeatureTable, refs: &std::collections::BTreeMap<String, RouteReference>) -> Vec<String> {
    let mut missing = Vec::new();
    for (i, k) in t.keys.iter().enumerate() {
        let Some(r) = refs.get(&k[1]) else {
            missing.push(k[1].clone());
            t.values.row_mut(i).fill(f64::NAN);
            continue;
        };
        for j in 0..t.names.len() {
            t.values[[i, j]] = match (r.mean[j], r.std[j]) {
                (Some(m), Some(s)) if s > 1e-12 => (t.values[[i, j]] - m) / s,
                _ => f64::NAN,
            };
        }
    }
    missing.sort();
    missing.dedup();
    missing
}
