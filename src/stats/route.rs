//! The statistics of a group of frames (a route, or a driver's frames in one scenario type,
//! or all of a driver's frames), as polars aggregations: the same expressions at every
//! level, so a driver's speed quantiles are those of the driver's pooled frames, never a
//! mean of route quantiles. Plus the quantities that only exist per route (travel time,
//! lane changes, stops).

use super::params::{threshold_tag, StatsConfig};
use polars::prelude::*;

/// Per-frame signals summarized by mean, std, p5, p50, p95: (column, name, unit suffix).
pub const SIGNALS: [(&str, &str, &str); 10] = [
    ("throttle", "throttle", ""),
    ("brake", "brake", ""),
    ("steer", "steer", ""),
    ("abs_steer", "abs_steer", ""),
    ("speed_mps", "speed", "_mps"),
    ("accel_lon_mps2", "accel_lon", "_mps2"),
    ("abs_accel_lon_mps2", "abs_accel_lon", "_mps2"),
    ("abs_accel_lat_mps2", "abs_accel_lat", "_mps2"),
    ("jerk_lon_mps3", "jerk_lon", "_mps3"),
    ("yaw_rate_dps", "yaw_rate", "_dps"),
];

/// Quantiles (linear interpolation, as NumPy and pandas default to).
pub const QUANTILES: [(f64, &str); 3] = [(0.05, "p5"), (0.5, "p50"), (0.95, "p95")];

/// `{name}_{stat}{unit}`, e.g. `speed_p95_mps`.
pub fn stat_col(name: &str, stat: &str, unit: &str) -> String {
    format!("{name}_{stat}{unit}")
}

/// Aggregations over frames, valid for any grouping. Nulls (a source without controls)
/// are left out of each statistic; shares are over all frames of the group unless said.
pub fn frame_aggs(p: &StatsConfig) -> Vec<Expr> {
    let mut out = vec![col("frame").count().cast(DataType::Int64).alias("n_frames")];
    for (c, name, unit) in SIGNALS {
        out.push(col(c).mean().alias(stat_col(name, "mean", unit)));
        out.push(col(c).std(1).alias(stat_col(name, "std", unit)));
        for (q, tag) in QUANTILES {
            out.push(col(c).quantile(lit(q), QuantileMethod::Linear).alias(stat_col(name, tag, unit)));
        }
    }
    out.push(col("front_vehicle_distance_m").mean().alias("headway_mean_m"));
    out.push(col("headway_s").mean().alias("headway_mean_s"));
    out.push(col("ttc_s").min().alias("ttc_min_s"));
    for &t in &p.ttc_thresholds_s {
        out.push(col("ttc_s").lt(lit(t)).fill_null(lit(false)).cast(DataType::Float64).mean().alias(format!("ttc_under_{}s_frac", threshold_tag(t))));
    }
    out.push(col("speed_minus_expert_mps").mean().alias("speed_minus_expert_mean_mps"));
    let has_target = col("expert_target_speed_mps").gt_eq(lit(p.min_expert_target_mps));
    let target_sum = col("expert_target_speed_mps").filter(has_target.clone()).sum();
    out.push(
        when(target_sum.clone().gt(lit(0.0)))
            .then(col("speed_mps").filter(has_target).sum() / target_sum)
            .otherwise(lit(NULL).cast(DataType::Float64))
            .alias("speed_over_expert_ratio"),
    );
    out.push(col("above_speed_limit").cast(DataType::Float64).mean().alias("above_speed_limit_frac"));
    out
}

/// Aggregations that only mean something per route.
pub fn route_only_aggs() -> Vec<Expr> {
    vec![
        (col("timestamp_s").max() - col("timestamp_s").min()).alias("travel_time_s"),
        // The simulator's own counter when the source has one, else changes of lane id.
        (col("lane_change_count").max() - col("lane_change_count").min())
            .fill_null(col("lane_id_changed").cast(DataType::Int64).sum())
            .cast(DataType::Int64)
            .alias("lane_changes"),
        col("stop_start").cast(DataType::Int64).sum().alias("n_stops"),
        col("scenario_type").first().alias("scenario_type"),
        col("fps").first().alias("fps"),
    ]
}
