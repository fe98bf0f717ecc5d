//! Writing Parquet files under a temporary name, renamed when complete, with their
//! checksum and row count for the manifest.

use super::error::ConvertError;
use arrow::record_batch::RecordBatch;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::{EnabledStatistics, WriterProperties};
use parquet::schema::types::ColumnPath;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Rows per Parquet row group.
pub const ROW_GROUP_ROWS: usize = 64 * 1024;

/// A file of the dataset as the manifest lists it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileEntry {
    /// Relative to the dataset root, `/`-separated.
    pub path: String,
    pub sha256: String,
    pub rows: u64,
    pub bytes: u64,
}

pub use crate::checksum::sha256_hex;

/// Writes `bytes` to `root/rel` through a temporary file and a rename.
pub fn write_atomic(root: &Path, rel: &str, bytes: &[u8], rows: u64) -> Result<FileEntry, ConvertError> {
    let path = root.join(rel);
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(ConvertError::io(parent))?;
    }
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(ConvertError::io(&tmp))?;
    std::fs::rename(&tmp, &path).map_err(ConvertError::io(&path))?;
    Ok(FileEntry { path: rel.to_string(), sha256: sha256_hex(bytes), rows, bytes: bytes.len() as u64 })
}

/// Encodes one batch as a Parquet file (snappy: per-route files are small, and zstd's
/// per-column context setup cost more than it saved) and writes it to `root/rel`.
/// Floating-point columns are stored plain: measured values rarely repeat, so a dictionary
/// only cost time before the writer fell back from it.
pub fn write_parquet(root: &Path, rel: &str, batch: &RecordBatch) -> Result<FileEntry, ConvertError> {
    let mut props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
        // Min/max per column chunk; a per-page index buys nothing in files of one route.
        .set_statistics_enabled(EnabledStatistics::Chunk);
    for field in batch.schema().fields().iter().filter(|f| f.data_type().is_floating()) {
        props = props.set_column_dictionary_enabled(ColumnPath::from(field.name().as_str()), false);
    }
    let props = props.build();
    let err = |cause| ConvertError::Parquet { path: root.join(rel), cause };
    let mut buf = Vec::new();
    let mut w = ArrowWriter::try_new(&mut buf, batch.schema(), Some(props)).map_err(err)?;
    w.write(batch).map_err(err)?;
    w.close().map_err(err)?;
    write_atomic(root, rel, &buf, batch.num_rows() as u64)
}
