//! Parameters of `pdd align-score`: [`AlignConfig`], the roll-outs the pipeline's `[align]`
//! section names, and [`AlignParams`], the clusters, the datasets to score and the output.

use crate::convert::SourceKind;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema, clap::Args)]
#[serde(default, deny_unknown_fields)]
pub struct AlignConfig {
    /// Policy roll-outs to score beside the human logs, tagged with their conditioning
    /// driver (driver_id) and test route: a converted dataset, or raw folders converted first
    /// (`rollout_source`).
    #[arg(long)]
    #[schemars(example = "my-rollouts")]
    pub rollouts: Option<PathBuf>,
    /// Layout of raw roll-outs.
    #[arg(long, alias = "source", value_enum, default_value_t = Self::default().rollout_source)]
    pub rollout_source: SourceKind,
    /// Name of the roll-outs in the report.
    #[arg(long, alias = "name", default_value_t = Self::default().rollout_name)]
    pub rollout_name: String,
}

impl Default for AlignConfig {
    fn default() -> Self {
        AlignConfig { rollouts: None, rollout_source: SourceKind::PddRaw, rollout_name: "policy".into() }
    }
}

/// A converted dataset of roll-outs to score, and its name in the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NamedDataset {
    pub name: String,
    pub dataset: PathBuf,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, clap::Args)]
#[serde(default, deny_unknown_fields)]
pub struct AlignParams {
    /// `pdd cluster`'s output folder.
    #[arg(long, default_value_os_t = Self::default().clusters)]
    pub clusters: PathBuf,
    /// The dataset of the human logs [default: the one the clusters were made from].
    #[arg(long)]
    pub dataset: Option<PathBuf>,
    /// More converted roll-out datasets to score, each under its name (`pdd policy eval`'s
    /// roll-outs: the pipeline and `--policy-eval` fill it).
    #[arg(skip)]
    pub scored: Vec<NamedDataset>,
    /// Output folder (align_score.json, .md, .html).
    #[arg(long, default_value_os_t = Self::default().out)]
    pub out: PathBuf,
    /// Replace the output folder if it exists.
    #[arg(long)]
    pub force: bool,
    #[serde(flatten)]
    #[command(flatten)]
    pub config: AlignConfig,
}

impl Default for AlignParams {
    fn default() -> Self {
        AlignParams {
            clusters: PathBuf::from("pdd-clusters"),
            dataset: None,
            scored: Vec::new(),
            out: PathBuf::from("pdd-align"),
            force: false,
            config: AlignConfig::default(),
        }
    }
}
