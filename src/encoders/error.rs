//! Errors of `pdd encoders`.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum EncodersError {
    #[error("{0}")]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error(transparent)]
    Split(#[from] crate::split::SplitError),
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
    #[error("{0}")]
    Params(#[from] crate::error::ParamError),
    #[error("{0}")]
    Common(#[from] crate::error::CommonError),
}
