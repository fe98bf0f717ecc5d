//! Per-route quantities that need a route's frames in order or its surroundings: Comfort
//! (Bench2Drive's smoothness, both modes, from [`crate::b2d::comfort`]) and Efficiency (the
//! ego's mean speed as a percentage of the surrounding traffic's, Bench2Drive's notion,
//! from the logged actors).

use super::error::StatsError;
use super::params::StatsConfig;
use crate::b2d::comfort::{comfort, ComfortMode, ComfortSignals};
use crate::dataset::columns::{f64_col, str_col};
use crate::dataset::{keys, Dataset, PolarsContext};
use polars::prelude::*;

/// One row per route: `comfort_corrected`, `comfort_b2d` (null for routes under 3 frames)
/// and `comfort_chunks`.
pub fn comfort_table(frames: &DataFrame, ds: &Dataset) -> Result<DataFrame, StatsError> {
    let f64s = |name: &str| -> Result<Vec<f64>, StatsError> { Ok(f64_col(frames, name)?.into_iter().map(|v| v.unwrap_or(f64::NAN)).collect()) };
    let drivers = str_col(frames, "driver_id")?;
    let routes = str_col(frames, "route_id")?;
    let fps = f64s("fps")?;
    let (ax, ay) = (f64s("ax_mps2")?, f64s("ay_mps2")?);
    let (lon, lat) = (f64s("accel_lon_mps2")?, f64s("accel_lat_mps2")?);
    let yaw = f64s("yaw_rate_dps")?;

    let (mut d_out, mut r_out) = (Vec::new(), Vec::new());
    let (mut corrected, mut b2d, mut chunks) = (Vec::new(), Vec::new(), Vec::new());
    let mut start = 0;
    while start < drivers.len() {
        let mut end = start + 1;
        while end < drivers.len() && drivers[end] == drivers[start] && routes[end] == routes[start] {
            end += 1;
        }
        let dt = if fps[start] > 0.0 { 1.0 / fps[start] } else { f64::NAN };
        let s = ComfortSignals {
            ax_mps2: &ax[start..end],
            ay_mps2: &ay[start..end],
            accel_lon_mps2: &lon[start..end],
            accel_lat_mps2: &lat[start..end],
            yaw_rate_dps: &yaw[start..end],
            dt_s: dt,
        };
        let c = comfort(&s, ComfortMode::Corrected);
        let b = comfort(&s, ComfortMode::B2dCompatible);
        d_out.push(drivers[start].clone());
        r_out.push(routes[start].clone());
        corrected.push(c.map(|c| c.score));
        b2d.push(b.map(|b| b.score));
        chunks.push(c.map(|c| c.chunks as i64));
        start = end;
    }
    Ok(DataFrame::new_infer_height(vec![
        Column::new("driver_id".into(), d_out),
        Column::new("route_id".into(), r_out),
        Column::new("comfort_corrected".into(), corrected),
        Column::new("comfort_b2d".into(), b2d),
        Column::new("comfort_chunks".into(), chunks),
    ])
    .at(&ds.root)?)
}

/// Vehicles slower than this are parked or queued, not traffic to keep up with (m/s).
pub const MOVING_SPEED_MPS: f64 = 0.1;

/// One row per route with surrounding traffic: `efficiency_pct` = 100 × the ego's mean speed
/// over the frames with moving vehicles within the radius / those vehicles' mean speed (the
/// mean over frames of each frame's mean), null when that traffic is slower than the minimum.
pub fn efficiency_table(ds: &Dataset, p: &StatsConfig) -> Result<LazyFrame, StatsError> {
    let k = keys();
    let traffic = ds
        .table("actors")?
        .filter(
            col("kind").eq(lit("vehicle")).and(col("distance_m").lt_eq(lit(p.traffic_radius_m))).and(col("speed_mps").gt_eq(lit(MOVING_SPEED_MPS))),
        )
        .group_by([col("driver_id"), col("route_id"), col("frame")])
        .agg([col("speed_mps").mean().alias("traffic_speed_mps")]);
    let ego = ds.table("frames")?.select([col("driver_id"), col("route_id"), col("frame"), col("speed_mps")]);
    let on = [col("driver_id"), col("route_id"), col("frame")];
    Ok(ego
        .join(traffic, on.clone(), on, JoinArgs::new(JoinType::Inner))
        .group_by(k)
        .agg([col("speed_mps").mean().alias("ego_speed_mps"), col("traffic_speed_mps").mean().alias("traffic_speed_mps")])
        .select([
            col("driver_id"),
            col("route_id"),
            when(col("traffic_speed_mps").gt_eq(lit(p.min_traffic_speed_mps)))
                .then(lit(100.0) * col("ego_speed_mps") / col("traffic_speed_mps"))
                .otherwise(lit(NULL).cast(DataType::Float64))
                .alias("efficiency_pct"),
        ]))
}
