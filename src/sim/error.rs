//! Errors of `pdd sim`.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("{0}")]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error("{path}: {reason}")]
    Data { path: PathBuf, reason: String },
}
