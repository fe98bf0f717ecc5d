//! Errors of `pdd pipeline`: a bad config, a missing input, or a stage's own error.

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error("config: {0}")]
    Config(String),
    #[error("{path}: not a pipeline config in TOML: {reason}")]
    ConfigFile { path: std::path::PathBuf, reason: String },
    #[error("{0}")]
    Params(#[from] crate::error::ParamError),
    #[error("synth: {0}")]
    Synth(#[from] crate::synth::SynthError),
    #[error("convert: {0}")]
    Convert(#[from] crate::convert::ConvertError),
    #[error("stats: {0}")]
    Stats(#[from] crate::stats::StatsError),
    #[error("split: {0}")]
    Split(#[from] crate::split::SplitError),
    #[error("cluster: {0}")]
    Cluster(#[from] crate::cluster::ClusterError),
    #[error("align-score: {0}")]
    Align(#[from] crate::align::AlignError),
    #[error("encoders: {0}")]
    Encoders(#[from] crate::encoders::EncodersError),
    #[error("augment: {0}")]
    Augment(#[from] crate::augment::AugmentError),
    #[error("policy: {0}")]
    Policy(#[from] crate::policy::PolicyError),
    #[error("export: {0}")]
    Export(#[from] crate::export::ExportError),
    #[error("policy-eval: {0}")]
    PolicyEval(#[from] crate::policy::eval::EvalError),
    #[error("study: {0}")]
    Study(#[from] crate::study::StudyError),
    #[error("stage {stage}: output of {dep} is missing; run it first")]
    MissingInput { stage: String, dep: String },
    #[error("{0}")]
    Common(#[from] crate::error::CommonError),
    #[error("{0}")]
    Dataset(#[from] crate::dataset::DatasetError),
}
