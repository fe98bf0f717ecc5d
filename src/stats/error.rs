//! Errors of `pdd stats`.

#[derive(Debug, thiserror::Error)]
pub enum StatsError {
    #[error("{0}")]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error("{0}")]
    Params(#[from] crate::error::ParamError),
    #[error("{0}")]
    Common(#[from] crate::error::CommonError),
}
