//! Errors of `pdd encoders`.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum EncodersError {
    #[error(transparent)]
    Dataset(#[from] crate::stats::StatsError),
    #[error(transparent)]
    Artifact(#[from] crate::artifact::ArtifactError),
    #[error(transparent)]
    Split(#[from] crate::split::SplitError),
    #[error("invalid parameter `{field}`: {reason}")]
    Params { field: &'static str, reason: String },
    #[error("{path}: {reason}")]
    Config { path: PathBuf, reason: String },
    #[error("tokenizer: {0}")]
    Tokenizer(String),
    #[error("{path}: pretrained backbone: {reason}")]
    Backbone { path: PathBuf, reason: String },
    #[error("{path}: {reason}")]
    Data { path: PathBuf, reason: String },
    #[error("{path}: not a trained encoders folder: {reason}")]
    NotAModel { path: PathBuf, reason: String },
    #[error("tensor computation: {0}")]
    Candle(#[from] candle_core::Error),
    #[error(transparent)]
    Output(#[from] crate::staging::OutputError),
    #[error("{0}")]
    Json(#[from] serde_json::Error),
}
