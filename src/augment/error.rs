//! Errors of `pdd augment`.

#[derive(Debug, thiserror::Error)]
pub enum AugmentError {
    #[error(transparent)]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error(transparent)]
    Common(#[from] crate::error::CommonError),
}
