//! Errors of `pdd augment`.

#[derive(Debug, thiserror::Error)]
pub enum AugmentError {
    #[error("{0}")]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error("{0}")]
    Common(#[from] crate::error::CommonError),
}
