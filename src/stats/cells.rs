//! Reading columns out of polars frames for plots and summaries, and writing frames as
//! Parquet, deterministically (no compression codec that depends on build features).

use super::error::{PolarsContext, StatsError};
use polars::prelude::*;
use std::path::Path;

pub fn f64_col(df: &DataFrame, name: &str) -> Result<Vec<Option<f64>>, StatsError> {
    let c = df.column(name).at(Path::new(name))?.cast(&DataType::Float64).at(Path::new(name))?;
    Ok(c.f64().at(Path::new(name))?.iter().collect())
}

pub fn str_col(df: &DataFrame, name: &str) -> Result<Vec<String>, StatsError> {
    let c = df.column(name).at(Path::new(name))?;
    Ok(c.str().at(Path::new(name))?.iter().map(|v| v.unwrap_or_default().to_string()).collect())
}

pub fn write_parquet(df: &mut DataFrame, path: &Path) -> Result<u64, StatsError> {
    let file = std::fs::File::create(path).map_err(crate::staging::io_at(path))?;
    ParquetWriter::new(file).with_compression(ParquetCompression::Uncompressed).finish(df).at(path)
}
