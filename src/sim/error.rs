//! Errors of `pdd sim`.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error("{path}: {reason}")]
    Data { path: PathBuf, reason: String },
}
