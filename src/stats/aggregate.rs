//! The three statistics tables and the paper's driving metrics.
//!
//! Weighting (documented in `schema/README.md`):
//! - every per-frame statistic (means, stds, quantiles, shares, headway, TTC) of a driver or
//!   a (driver, scenario type) is computed over that group's pooled frames, so it is
//!   frame-weighted;
//! - per-route quantities (travel time, lane changes, stops, Comfort, Efficiency) are
//!   averaged over the group's routes (route-weighted), as the paper and Bench2Drive report
//!   them; `n_routes` says how many.

use super::error::StatsError;
use super::metrics::METRICS;
use super::params::StatsConfig;
use super::route::{frame_aggs, route_only_aggs};
use crate::b2d::comfort::ComfortMode;
use crate::dataset::{keys, PolarsContext};
use polars::prelude::*;
use std::path::Path;

pub struct Tables {
    pub route_stats: DataFrame,
    pub scenario_stats: DataFrame,
    pub driver_stats: DataFrame,
    pub driving_metrics: DataFrame,
}

/// `frames`: the derived frames ([`super::derived::frames_derived`]); `per_route`: comfort and
/// efficiency per route; `routes`: routes.parquet.
pub fn tables(frames: &DataFrame, per_route: LazyFrame, routes: LazyFrame, p: &StatsConfig, root: &Path) -> Result<Tables, StatsError> {
    let k = keys();
    let mut route_aggs = frame_aggs(p);
    route_aggs.extend(route_only_aggs());
    let route_meta = routes.select([col("driver_id"), col("route_id"), col("scenario")]);
    let route_stats = frames
        .clone()
        .lazy()
        .group_by(k.clone())
        .agg(route_aggs)
        .join(route_meta, k.clone(), k.clone(), JoinArgs::new(JoinType::Left))
        .join(per_route, k.clone(), k.clone(), JoinArgs::new(JoinType::Left))
        .sort(["driver_id", "route_id"], SortMultipleOptions::default())
        .collect()
        .at(root)?;

    let grouped = |by: Vec<&str>| -> Result<DataFrame, StatsError> {
        let by_exprs: Vec<Expr> = by.iter().map(|c| col(*c)).collect();
        let frame_part = frames.clone().lazy().group_by(by_exprs.clone()).agg(frame_aggs(p));
        let route_part = route_stats.clone().lazy().group_by(by_exprs.clone()).agg(route_means());
        Ok(frame_part
            .join(route_part, by_exprs.clone(), by_exprs, JoinArgs::new(JoinType::Left))
            .sort(by.clone(), SortMultipleOptions::default())
            .collect()
            .at(root)?)
    };
    let scenario_stats = grouped(vec!["driver_id", "scenario_type"])?;
    let driver_stats = grouped(vec!["driver_id"])?;

    let driving_metrics = concat(
        [
            scenario_stats.clone().lazy().select(metric_cols(col("scenario_type"), p.comfort_mode)),
            driver_stats.clone().lazy().select(metric_cols(lit("all"), p.comfort_mode)),
        ],
        UnionArgs::default(),
    )
    .and_then(|lf| lf.sort(["driver_id", "scenario_type"], SortMultipleOptions::default()).collect())
    .at(root)?;
    Ok(Tables { route_stats, scenario_stats, driver_stats, driving_metrics })
}

/// Route-weighted means of the per-route quantities of [`route_only_aggs`].
pub fn route_count_means() -> Vec<Expr> {
    vec![
        col("route_id").count().cast(DataType::Int64).alias("n_routes"),
        col("travel_time_s").mean().alias("travel_time_mean_s"),
        col("lane_changes").cast(DataType::Float64).mean().alias("lane_changes_per_route"),
        col("n_stops").cast(DataType::Float64).mean().alias("stops_per_route"),
    ]
}

/// Route-weighted means of every per-route quantity, Comfort and Efficiency included.
fn route_means() -> Vec<Expr> {
    let mut out = route_count_means();
    out.extend([
        col("comfort_corrected").mean().alias("comfort_corrected_mean"),
        col("comfort_b2d").mean().alias("comfort_b2d_mean"),
        col("efficiency_pct").mean().alias("efficiency_mean_pct"),
    ]);
    out
}

/// The paper's driving metrics ([`super::metrics`]) of a scenario or driver table, as
/// `driving_metrics.parquet` holds them.
fn metric_cols(scenario_type: Expr, mode: ComfortMode) -> Vec<Expr> {
    let mut cols = vec![col("driver_id"), scenario_type.alias("scenario_type"), col("n_routes"), col("n_frames")];
    cols.extend(METRICS.iter().map(|m| col(m.group_column(mode)).alias(m.key)));
    cols
}
