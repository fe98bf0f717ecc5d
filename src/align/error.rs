//! Errors of `pdd align-score`.

#[derive(Debug, thiserror::Error)]
pub enum AlignError {
    #[error(transparent)]
    Cluster(#[from] crate::cluster::ClusterError),
    #[error("{0}")]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error("converting the roll-outs: {0}")]
    Convert(#[from] crate::convert::ConvertError),
    #[error("{0}")]
    Common(#[from] crate::error::CommonError),
}
