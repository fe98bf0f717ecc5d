//! Errors of `pdd convert` (failures of the run itself; bad input data are diagnostics).

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ConvertError {
    /// The input folder holds nothing the chosen source reads.
    #[error("{path} {what}; `--source {kind}` reads {layout}")]
    NoRecordings { path: PathBuf, what: String, kind: &'static str, layout: &'static str },
    /// `pdd inspect` on a folder that matches no layout.
    #[error("{path} holds none of the layouts pdd reads ({layouts})")]
    Unrecognized { path: PathBuf, layouts: String },
    #[error("{path}: writing Parquet failed: {cause}")]
    Parquet { path: PathBuf, cause: parquet::errors::ParquetError },
    #[error("building the {table} table failed: {cause}")]
    Arrow { table: &'static str, cause: arrow::error::ArrowError },
    #[error("--strict: {0} diagnostics, nothing was written; the first: {1}")]
    Strict(usize, String),
    /// Shards that do not make one dataset, or a file of one that is not what it should be.
    #[error("{0}")]
    Merge(String),
    #[error("{0}")]
    Questionnaire(#[from] crate::questionnaire::QuestionnaireError),
    #[error("interrupted after {0} routes (crash test); rerun to resume")]
    Interrupted(usize),
    /// `--routes FILE.xml` cannot be read as a route file.
    #[error("--routes {0}")]
    RouteFile(String),
    #[error("cannot start worker threads: {0}")]
    Threads(String),
    #[error("{0}")]
    Params(#[from] crate::error::ParamError),
    #[error("{0}")]
    Common(#[from] crate::error::CommonError),
}

impl ConvertError {
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |cause| ConvertError::Common(crate::error::CommonError::Io { path, cause })
    }
}
