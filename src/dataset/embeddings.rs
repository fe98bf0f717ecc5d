//! `user_embeddings.parquet`, the user embeddings z_p that `pdd encoders embed` writes
//! (`driver_id`, `split`, `z_p` as list<float32>) and that augmentation, the policy, its
//! evaluation and the export read; and the plain Parquet writer of the embedding tables.

use super::error::{DatasetError, PolarsContext};
use arrow::array::{ArrayRef, Float32Builder, ListBuilder, StringArray};
use arrow::record_batch::RecordBatch;
use polars::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

pub const EMBEDDINGS_FILE: &str = "user_embeddings.parquet";

/// Driver id -> z_p.
pub type UserEmbeddings = BTreeMap<String, Vec<f64>>;

/// Reads `dir/user_embeddings.parquet`.
pub fn read(dir: &Path) -> Result<UserEmbeddings, DatasetError> {
    let path = crate::files::expect_file(dir, EMBEDDINGS_FILE, "the output folder of `pdd encoders embed` (user_embeddings.parquet)")?;
    let df = super::tables::read_file(&path)?;
    let ids = super::columns::str_col(&df, "driver_id")?;
    let z = df.column("z_p").at(&path)?;
    let z = z.list().map_err(|_| DatasetError::data(&path, "z_p is not a list column"))?;
    if !matches!(z.inner_dtype(), DataType::Float32) {
        return Err(DatasetError::data(&path, "z_p is not a list of float32"));
    }
    let mut out = BTreeMap::new();
    for (id, row) in ids.into_iter().zip(z.amortized_iter()) {
        let row = row.ok_or_else(|| DatasetError::data(&path, format!("no z_p for {id}")))?;
        let values: Vec<f64> = row.as_ref().f32().at(&path)?.iter().map(|v| v.map_or(f64::NAN, f64::from)).collect();
        out.insert(id, values);
    }
    Ok(out)
}

/// Writes `dir/user_embeddings.parquet`: one row per driver with its split and z_p.
pub fn write(dir: &Path, drivers: &[String], splits: &[&str], z: &[Vec<f32>]) -> Result<(), DatasetError> {
    write_batch(
        &dir.join(EMBEDDINGS_FILE),
        vec![
            ("driver_id", Arc::new(StringArray::from_iter_values(drivers)) as ArrayRef),
            ("split", Arc::new(StringArray::from_iter_values(splits)) as ArrayRef),
            ("z_p", list_column(z)),
        ],
    )
}

/// A list<float32> column of embedding rows.
pub fn list_column(rows: &[Vec<f32>]) -> ArrayRef {
    let mut b = ListBuilder::new(Float32Builder::new());
    for r in rows {
        b.append_value(r.iter().map(|x| Some(*x)));
    }
    Arc::new(b.finish())
}

/// Writes the columns as one Parquet file (the writer's defaults, pdd as its creator).
pub fn write_batch(path: &Path, cols: Vec<(&str, ArrayRef)>) -> Result<(), DatasetError> {
    let bad = |e: String| DatasetError::data(path, e);
    let batch = RecordBatch::try_from_iter(cols).map_err(|e| bad(e.to_string()))?;
    let f = std::fs::File::create(path).map_err(crate::error::io_at(path))?;
    let props = parquet::file::properties::WriterProperties::builder().set_created_by(format!("pdd {}", env!("CARGO_PKG_VERSION"))).build();
    let mut w = parquet::arrow::ArrowWriter::try_new(f, batch.schema(), Some(props)).map_err(|e| bad(e.to_string()))?;
    w.write(&batch).map_err(|e| bad(e.to_string()))?;
    w.close().map_err(|e| bad(e.to_string()))?;
    Ok(())
}
