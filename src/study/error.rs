//! Errors of `pdd study`.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error(transparent)]
    Param(#[from] crate::error::ParamError),
    #[error("{0}")]
    Common(#[from] crate::error::CommonError),
    #[error("{0}")]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error("{0}")]
    Sim(#[from] crate::sim::SimError),
    /// A study folder, answer file or input that does not hold what it should.
    #[error("{path}: {reason}")]
    Data { path: PathBuf, reason: String },
    #[error("{path}: writing the clip: {reason}")]
    Encode { path: PathBuf, reason: String },
}

impl StudyError {
    pub fn data(path: &std::path::Path, reason: impl Into<String>) -> Self {
        StudyError::Data { path: path.to_path_buf(), reason: reason.into() }
    }
}
