//! Errors of `pdd cluster` and of the feature extraction `pdd align-score` shares.

#[derive(Debug, thiserror::Error)]
pub enum ClusterError {
    #[error(transparent)]
    Dataset(#[from] crate::stats::StatsError),
    #[error(transparent)]
    Artifact(#[from] crate::artifact::ArtifactError),
    #[error("invalid parameter `{field}`: {reason}")]
    Params { field: &'static str, reason: String },
    #[error("unknown feature `{name}`; available: {available}")]
    UnknownFeature { name: String, available: String },
    #[error("k-means: {0}")]
    KMeans(String),
    #[error(transparent)]
    Output(#[from] crate::staging::OutputError),
    #[error("{0}")]
    Json(#[from] serde_json::Error),
}
