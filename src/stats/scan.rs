//! Lazy scans of a converted dataset: the Hive-partitioned tables with their partition
//! keys as string columns, `routes.parquet`, and the per-frame quantities every statistic
//! derives from (|steer|, jerk, stops, lane changes), computed once here.

use super::error::{PolarsContext, StatsError};
use super::params::StatsParams;
use crate::convert::{Manifest, DATASET_FORMAT};
use polars::prelude::*;
use std::path::{Path, PathBuf};

/// Partition keys of the per-route tables.
pub const KEYS: [&str; 2] = ["driver_id", "route_id"];

pub fn keys() -> [Expr; 2] {
    [col("driver_id"), col("route_id")]
}

/// An opened dataset.
#[derive(Debug, Clone)]
pub struct Dataset {
    pub root: PathBuf,
    pub manifest: Manifest,
}

impl Dataset {
    pub fn open(root: &Path) -> Result<Self, StatsError> {
        let path = root.join("manifest.json");
        let bytes = std::fs::read(&path).map_err(|e| StatsError::NotADataset {
            path: root.to_path_buf(),
            reason: format!("cannot read manifest.json ({e}); run `pdd convert` first"),
        })?;
        let manifest: Manifest = serde_json::from_slice(&bytes).map_err(|e| StatsError::NotADataset { path: path.clone(), reason: e.to_string() })?;
        if manifest.format != DATASET_FORMAT {
            return Err(StatsError::NotADataset { path, reason: format!("format `{}`, expected `{DATASET_FORMAT}`", manifest.format) });
        }
        if manifest.counts.frames == 0 {
            return Err(StatsError::NotADataset { path, reason: "the dataset has no frames".into() });
        }
        Ok(Dataset { root: root.to_path_buf(), manifest })
    }

    /// A partitioned table (`frames`, `actors`, `signals`) with driver_id and route_id.
    pub fn table(&self, name: &str) -> Result<LazyFrame, StatsError> {
        let dir = self.root.join(name);
        let hive_schema = Schema::from_iter([Field::new("driver_id".into(), DataType::String), Field::new("route_id".into(), DataType::String)]);
        let args = ScanArgsParquet {
            hive_options: HiveOptions { enabled: Some(true), hive_start_idx: 0, schema: Some(Arc::new(hive_schema)), try_parse_dates: false },
            ..Default::default()
        };
        let pattern = format!("{}/**/*.parquet", dir.display());
        LazyFrame::scan_parquet(PlRefPath::from(pattern.as_str()), args).at(&dir)
    }

    /// Each driver's profile text P^m (None where drivers.parquet has none).
    pub fn profile_texts(&self) -> Result<std::collections::BTreeMap<String, Option<String>>, StatsError> {
        let path = self.root.join("drivers.parquet");
        let df = LazyFrame::scan_parquet(PlRefPath::from(path.to_string_lossy().as_ref()), ScanArgsParquet::default())
            .at(&path)?
            .select([col("driver_id"), col("profile_text")])
            .collect()
            .at(&path)?;
        let ids = super::cells::str_col(&df, "driver_id")?;
        let texts = df.column("profile_text").at(&path)?.str().at(&path)?.iter().map(|t| t.map(String::from));
        Ok(ids.into_iter().zip(texts).collect())
    }

    pub fn routes(&self) -> Result<LazyFrame, StatsError> {
        let path = self.root.join("routes.parquet");
        LazyFrame::scan_parquet(PlRefPath::from(path.to_string_lossy().as_ref()), ScanArgsParquet::default()).at(&path)
    }
}

/// Frames in (driver, route, frame) order with the derived per-frame columns:
/// `abs_steer`, `abs_accel_lon_mps2`, `abs_accel_lat_mps2`, `jerk_lon_mps3` (difference
/// quotient of accel_lon over the timestamps; null on a route's first frame),
/// `above_speed_limit` (null where the limit is unknown), `stop_start` (speed falls below
/// the stop speed), `lane_id_changed` (null where either lane is unknown), and the route's
/// `scenario_type` and `fps`.
pub fn frames_derived(ds: &Dataset, p: &StatsParams) -> Result<LazyFrame, StatsError> {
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
