//! The tables of `pdd stats` that other stages read: `route_stats.parquet` (one row per
//! driver and route: the augmentation's route averages, the policy evaluation's metrics per
//! roll-out) and `driving_metrics.parquet` (per driver and scenario type, `all` included:
//! the report). Also the writer `pdd stats` uses for its tables (uncompressed, so that the
//! bytes do not depend on the codecs a build enables).

use super::columns::{f64_col, str_col};
use super::error::{DatasetError, PolarsContext};
use polars::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

pub const ROUTE_STATS_FILE: &str = "route_stats.parquet";
pub const DRIVING_METRICS_FILE: &str = "driving_metrics.parquet";

/// What a stats folder is, for errors about an input that is not one.
const STATS_EXPECTED: &str = "the output folder of `pdd stats`";

/// (driver, route) -> the values of `columns` (in that order) from `stats_dir/route_stats.parquet`.
pub fn route_values(stats_dir: &Path, columns: &[&str]) -> Result<BTreeMap<(String, String), Vec<Option<f64>>>, DatasetError> {
    let df = super::tables::read_file(&crate::files::expect_file(stats_dir, ROUTE_STATS_FILE, STATS_EXPECTED)?)?;
    let (d, r) = (str_col(&df, "driver_id")?, str_col(&df, "route_id")?);
    let cols: Vec<Vec<Option<f64>>> = columns.iter().map(|c| f64_col(&df, c)).collect::<Result<_, _>>()?;
    Ok((0..df.height()).map(|i| ((d[i].clone(), r[i].clone()), cols.iter().map(|c| c[i]).collect())).collect())
}

/// The rows of `stats_dir/driving_metrics.parquet` for `scenario_type` (`all`: a driver's
/// every route), in driver order: (driver, the values of `columns`).
pub fn driving_metrics(stats_dir: &Path, scenario_type: &str, columns: &[&str]) -> Result<Vec<(String, Vec<Option<f64>>)>, DatasetError> {
    let df = super::tables::read_file(&crate::files::expect_file(stats_dir, DRIVING_METRICS_FILE, STATS_EXPECTED)?)?;
    let (d, t) = (str_col(&df, "driver_id")?, str_col(&df, "scenario_type")?);
    let cols: Vec<Vec<Option<f64>>> = columns.iter().map(|c| f64_col(&df, c)).collect::<Result<_, _>>()?;
    Ok((0..df.height()).filter(|&i| t[i] == scenario_type).map(|i| (d[i].clone(), cols.iter().map(|c| c[i]).collect())).collect())
}

/// Writes a statistics table as Parquet, uncompressed; returns the bytes written.
pub fn write_table(df: &mut DataFrame, path: &Path) -> Result<u64, DatasetError> {
    let file = std::fs::File::create(path).map_err(crate::error::io_at(path))?;
    ParquetWriter::new(file).with_compression(ParquetCompression::Uncompressed).finish(df).at(path)
}
