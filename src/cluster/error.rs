//! Errors of `pdd cluster` and of the feature extraction `pdd align-score` shares.

#[derive(Debug, thiserror::Error)]
pub enum ClusterError {
    #[error(transparent)]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error("unknown feature `{name}`; available: {available}")]
    UnknownFeature { name: String, available: String },
    #[error("k-means: {0}")]
    KMeans(String),
    #[error(transparent)]
    Params(#[from] crate::error::ParamError),
    #[error(transparent)]
    Common(#[from] crate::error::CommonError),
}
