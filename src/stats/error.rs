//! Errors of `pdd stats`.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum StatsError {
    #[error(transparent)]
    Output(#[from] crate::staging::OutputError),
    #[error("{path}: not a pdd dataset: {reason}")]
    NotADataset { path: PathBuf, reason: String },
    #[error("query over {path}: {source}")]
    Polars { path: PathBuf, source: polars::error::PolarsError },
    #[error("invalid parameter `{field}`: {reason}")]
    Params { field: &'static str, reason: String },
    #[error("{0}")]
    Json(#[from] serde_json::Error),
}

pub(crate) trait PolarsContext<T> {
    fn at(self, path: &std::path::Path) -> Result<T, StatsError>;
}

impl<T> PolarsContext<T> for polars::error::PolarsResult<T> {
    fn at(self, path: &std::path::Path) -> Result<T, StatsError> {
        self.map_err(|source| StatsError::Polars { path: path.to_path_buf(), source })
    }
}
