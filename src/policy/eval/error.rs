//! Errors of `pdd policy eval`.

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Policy(#[from] crate::policy::PolicyError),
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    #[error("{0}")]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error("converting the roll-outs: {0}")]
    Convert(#[from] crate::convert::ConvertError),
    #[error("statistics of the roll-outs: {0}")]
    Stats(#[from] crate::stats::StatsError),
    #[error("alignment score: {0}")]
    Align(#[from] crate::align::AlignError),
    #[error("{0}")]
    Params(#[from] crate::error::ParamError),
    #[error("{0}")]
    Common(#[from] crate::error::CommonError),
}
