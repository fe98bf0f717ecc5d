//! Errors of `pdd sim`.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Dataset(#[from] crate::stats::StatsError),
    #[error("{path}: {reason}")]
    Data { path: PathBuf, reason: String },
    #[error("invalid parameter `{field}`: {reason}")]
    Params { field: &'static str, reason: String },
}
