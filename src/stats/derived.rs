//! The per-frame quantities every statistic derives from, computed once over a dataset's
//! frames: |steer|, |accelerations|, jerk, stops, lane changes, above the speed limit, and
//! the route's scenario type and frame rate.

use super::params::StatsConfig;
use crate::dataset::{keys, Dataset, DatasetError, PolarsContext};
use polars::prelude::*;

/// Frames in (driver, route, frame) order with the derived per-frame columns:
/// `abs_steer`, `abs_accel_lon_mps2`, `abs_accel_lat_mps2`, `jerk_lon_mps3` (difference
/// quotient of accel_lon over the timestamps; null on a route's first frame),
/// `above_speed_limit` (null where the limit is unknown), `stop_start` (speed falls below
/// the stop speed), `lane_id_changed` (null where either lane is unknown), and the route's
/// `scenario_type` and `fps`.
pub fn frames_derived(ds: &Dataset, p: &StatsConfig) -> Result<LazyFrame, DatasetError> {
    let k = keys();
    let frames = ds.table("frames")?;
    let routes = ds.routes()?.select([col("driver_id"), col("route_id"), col("scenario_type"), col("fps")]);
    let stop = lit(p.stop_speed_mps);
    let at = |e: PolarsResult<Expr>| e.at(&ds.root);
    let by_route = |e: Expr| at(e.over(k.clone()));
    Ok(frames
        .sort(["driver_id", "route_id", "frame"], SortMultipleOptions::default())
        .with_columns([
            col("steer").abs().alias("abs_steer"),
            col("accel_lon_mps2").abs().alias("abs_accel_lon_mps2"),
            col("accel_lat_mps2").abs().alias("abs_accel_lat_mps2"),
            (by_route(col("accel_lon_mps2").diff(lit(1), Default::default()))? / by_route(col("timestamp_s").diff(lit(1), Default::default()))?)
                .alias("jerk_lon_mps3"),
            (col("speed_mps") * lit(3.6)).gt(col("speed_limit_kmh")).alias("above_speed_limit"),
            col("speed_mps").lt(stop.clone()).and(by_route(col("speed_mps").shift(lit(1)))?.gt_eq(stop)).alias("stop_start"),
            col("lane_id").neq(by_route(col("lane_id").shift(lit(1)))?).alias("lane_id_changed"),
        ])
        .join(routes, k.clone(), k, JoinArgs::new(JoinType::Left))
        .select(FRAME_COLUMNS.iter().map(|c| col(*c)).collect::<Vec<_>>()))
}

/// The columns [`frames_derived`] keeps.
pub const FRAME_COLUMNS: [&str; 28] = [
    "driver_id",
    "route_id",
    "frame",
    "timestamp_s",
    "throttle",
    "brake",
    "steer",
    "abs_steer",
    "speed_mps",
    "ax_mps2",
    "ay_mps2",
    "accel_lon_mps2",
    "accel_lat_mps2",
    "abs_accel_lon_mps2",
    "abs_accel_lat_mps2",
    "jerk_lon_mps3",
    "yaw_rate_dps",
    "front_vehicle_distance_m",
    "headway_s",
    "ttc_s",
    "speed_minus_expert_mps",
    "expert_target_speed_mps",
    "above_speed_limit",
    "lane_change_count",
    "lane_id_changed",
    "stop_start",
    "scenario_type",
    "fps",
];
