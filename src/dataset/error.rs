//! The one error of reading the dataset and the stage artifacts in it: not a dataset, a
//! query that failed, a table or file whose content is not what its reader expects, or one
//! of the shared failures (I/O, JSON) at a path.

use crate::error::CommonError;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("{path}: not a pdd dataset: {reason}")]
    NotADataset { path: PathBuf, reason: String },
    #[error("query over {path}: {cause}")]
    Polars { path: PathBuf, cause: polars::error::PolarsError },
    /// A table or artifact that is there but not as its reader expects it.
    #[error("{path}: {reason}")]
    Data { path: PathBuf, reason: String },
    /// A stage that reads the source files (images, ...) could not find the source folder.
    #[error(
        "{dataset}: {stage} needs the files `pdd convert` read ({why}), but none of these is a folder: {tried}. \
         Pass --source-root DIR (or set PDD_SOURCE_ROOT) to where that folder is now, or convert with \
         --images embed so that the dataset holds its images"
    )]
    SourceNotFound { dataset: PathBuf, stage: String, why: String, tried: String },
    /// A stage that needs the human actions, on routes that have none.
    #[error(
        "{dataset}: {stage} needs the actions (columns throttle, brake, steer), but {routes} routes have none \
         (action_source = none in routes.parquet: their logs have no control key; e.g. {examples}). \
         Convert again with --derive-actions to derive them from the logged speed and yaw"
    )]
    NoActions { dataset: PathBuf, stage: String, routes: usize, examples: String },
    #[error("{0}")]
    Common(#[from] CommonError),
    #[error("{0}")]
    Params(#[from] crate::error::ParamError),
}

impl DatasetError {
    pub fn data(path: &Path, reason: impl Into<String>) -> Self {
        DatasetError::Data { path: path.to_path_buf(), reason: reason.into() }
    }
}

/// Polars results with the path they were reading.
pub trait PolarsContext<T> {
    fn at(self, path: &Path) -> Result<T, DatasetError>;
}

impl<T> PolarsContext<T> for polars::error::PolarsResult<T> {
    fn at(self, path: &Path) -> Result<T, DatasetError> {
        self.map_err(|cause| DatasetError::Polars { path: path.to_path_buf(), cause })
    }
}
