//! Errors of `pdd synth`.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    #[error("{path}: JPEG encoding failed: {cause}")]
    Image { path: PathBuf, cause: image::ImageError },
    #[error("{path}: {cause}")]
    Json { path: PathBuf, cause: serde_json::Error },
    #[error("cannot start worker threads: {0}")]
    Threads(String),
    #[error("{0}")]
    Params(#[from] crate::error::ParamError),
    #[error("{0}")]
    Common(#[from] crate::error::CommonError),
}

impl SynthError {
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |cause| SynthError::Common(crate::error::CommonError::Io { path, cause })
    }
}
