//! Reading columns out of polars frames: floats and integers as options (null stays
//! `None`), strings (null as the empty string) and booleans. A missing column or one of
//! another type is an error naming the column.

use super::error::{DatasetError, PolarsContext};
use polars::prelude::*;
use std::path::Path;

pub fn f64_col(df: &DataFrame, name: &str) -> Result<Vec<Option<f64>>, DatasetError> {
    let c = df.column(name).at(Path::new(name))?.cast(&DataType::Float64).at(Path::new(name))?;
    Ok(c.f64().at(Path::new(name))?.iter().collect())
}

pub fn i64_col(df: &DataFrame, name: &str) -> Result<Vec<Option<i64>>, DatasetError> {
    let c = df.column(name).at(Path::new(name))?.cast(&DataType::Int64).at(Path::new(name))?;
    Ok(c.i64().at(Path::new(name))?.iter().collect())
}

pub fn str_col(df: &DataFrame, name: &str) -> Result<Vec<String>, DatasetError> {
    let c = df.column(name).at(Path::new(name))?;
    Ok(c.str().at(Path::new(name))?.iter().map(|v| v.unwrap_or_default().to_string()).collect())
}

pub fn opt_str_col(df: &DataFrame, name: &str) -> Result<Vec<Option<String>>, DatasetError> {
    let c = df.column(name).at(Path::new(name))?;
    Ok(c.str().at(Path::new(name))?.iter().map(|v| v.map(String::from)).collect())
}

pub fn bool_col(df: &DataFrame, name: &str) -> Result<Vec<Option<bool>>, DatasetError> {
    let c = df.column(name).at(Path::new(name))?;
    Ok(c.bool().at(Path::new(name))?.iter().collect())
}
