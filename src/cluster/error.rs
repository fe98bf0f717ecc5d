//! Errors of `pdd cluster` and of the feature extraction `pdd align-score` shares.

#[derive(Debug, thiserror::Error)]
pub enum ClusterError {
    #[error("{0}")]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error("unknown feature `{name}`; available: {available}")]
    UnknownFeature { name: String, available: String },
    #[error("k-means: {0}")]
    KMeans(String),
    #[error("{0}")]
    Params(#[from] crate::error::ParamError),
    #[error("{0}")]
    Common(#[from] crate::error::CommonError),
}
