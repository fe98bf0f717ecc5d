//! Errors of `pdd policy`.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    #[error("{0}")]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error(transparent)]
    Split(#[from] crate::split::SplitError),
    #[error(transparent)]
    Encoders(#[from] crate::encoders::EncodersError),
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    #[error("{path}: {reason}")]
    Table { path: PathBuf, reason: String },
    #[error("{path}: {reason}")]
    Data { path: PathBuf, reason: String },
    #[error("{path}: not a trained policy folder: {reason}")]
    NotAPolicy { path: PathBuf, reason: String },
    #[error("tensor computation: {0}")]
    Candle(#[from] candle_core::Error),
    #[error("{0}")]
    Params(#[from] crate::error::ParamError),
    #[error("{0}")]
    Common(#[from] crate::error::CommonError),
}
