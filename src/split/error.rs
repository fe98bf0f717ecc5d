//! Errors of `pdd split`.

#[derive(Debug, thiserror::Error)]
pub enum SplitError {
    #[error(transparent)]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error("invalid split: {0}")]
    Invalid(String),
    #[error(transparent)]
    Params(#[from] crate::error::ParamError),
    #[error(transparent)]
    Common(#[from] crate::error::CommonError),
}
