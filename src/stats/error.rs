//! Errors of `pdd stats`.

#[derive(Debug, thiserror::Error)]
pub enum StatsError {
    #[error(transparent)]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error(transparent)]
    Params(#[from] crate::error::ParamError),
    #[error(transparent)]
    Common(#[from] crate::error::CommonError),
}
