//! Errors of `pdd split`.

#[derive(Debug, thiserror::Error)]
pub enum SplitError {
    #[error("{0}")]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error("invalid split: {0}")]
    Invalid(String),
    #[error("{0}")]
    Params(#[from] crate::error::ParamError),
    #[error("{0}")]
    Common(#[from] crate::error::CommonError),
}
