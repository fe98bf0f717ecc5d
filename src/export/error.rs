//! Errors of `pdd export`.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error(transparent)]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error("{path}: {reason}")]
    Data { path: PathBuf, reason: String },
    #[error(transparent)]
    Params(#[from] crate::error::ParamError),
    #[error(transparent)]
    Common(#[from] crate::error::CommonError),
}
