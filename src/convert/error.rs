//! Errors of `pdd convert` (failures of the run itself; bad input data are diagnostics).

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ConvertError {
    #[error("invalid convert parameters: {0}")]
    InvalidParams(String),
    #[error("{0} is not a raw PDD root (no routes/ folder)")]
    NotARawRoot(PathBuf),
    #[error("{0} already exists (use --force to replace it)")]
    OutputExists(PathBuf),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: writing Parquet failed: {source}")]
    Parquet { path: PathBuf, source: parquet::errors::ParquetError },
    #[error("building the {table} table failed: {source}")]
    Arrow { table: &'static str, source: arrow::error::ArrowError },
    #[error("--strict: {0} diagnostics, nothing was written; the first: {1}")]
    Strict(usize, String),
    #[error("{0}")]
    Questionnaire(#[from] crate::questionnaire::QuestionnaireError),
    #[error("interrupted after {0} routes (crash test); rerun to resume")]
    Interrupted(usize),
    #[error("cannot start worker threads: {0}")]
    Threads(String),
}

impl ConvertError {
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| ConvertError::Io { path, source }
    }
}
