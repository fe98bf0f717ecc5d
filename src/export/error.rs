//! Errors of `pdd export`.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("{0}")]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error("{path}: {reason}")]
    Data { path: PathBuf, reason: String },
    #[error("{0}")]
    Params(#[from] crate::error::ParamError),
    #[error("{0}")]
    Common(#[from] crate::error::CommonError),
}
