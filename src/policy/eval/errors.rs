//! Errors of `pdd policy eval`.

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Policy(#[from] crate::policy::PolicyError),
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    #[error("converting the roll-outs: {0}")]
    Convert(#[from] crate::convert::ConvertError),
    #[error("statistics of the roll-outs: {0}")]
    Stats(#[from] crate::stats::StatsError),
    #[error("alignment score: {0}")]
    Align(#[from] crate::align::AlignError),
    #[error(transparent)]
    Cluster(#[from] crate::cluster::ClusterError),
    #[error(transparent)]
    Artifact(#[from] crate::artifact::ArtifactError),
    #[error(transparent)]
    Augment(#[from] crate::augment::AugmentError),
    #[error(transparent)]
    Output(#[from] crate::staging::OutputError),
    #[error("{0}")]
    Json(#[from] serde_json::Error),
}
