//! Parameters of `pdd augment`: [`AugmentConfig`], how actions are scaled (the pipeline's
//! `[augment]` section), and [`AugmentParams`], the inputs and the output.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Ratio {
    /// s = ā^u / ā^m: m's route means become u's (before clipping).
    #[default]
    Target,
    /// s = ā^m / ā^u, as the paper's equation is written.
    Paper,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, schemars::JsonSchema, clap::Args)]
#[serde(default, deny_unknown_fields)]
pub struct AugmentConfig {
    /// The scale of each action component: `target` = ā^u/ā^m (m's route means become the
    /// counter-driver u's), `paper` = ā^m/ā^u as the paper's equation is printed.
    #[arg(long, value_enum, default_value_t = Self::default().ratio)]
    pub ratio: Ratio,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, clap::Args)]
#[serde(default, deny_unknown_fields)]
pub struct AugmentParams {
    /// A converted dataset.
    pub dataset: PathBuf,
    /// EMB_DIR of `pdd encoders embed` (user_embeddings.parquet).
    #[arg(long)]
    pub embeddings: PathBuf,
    /// `pdd stats`' output (route_stats.parquet).
    #[arg(long)]
    pub stats: PathBuf,
    /// Output folder (augmented.parquet, summary.json).
    #[arg(long, default_value_os_t = Self::default().out)]
    pub out: PathBuf,
    /// Only the in-distribution drivers and training routes of this split.
    #[arg(long)]
    pub splits: Option<PathBuf>,
    /// Replace the output folder if it exists.
    #[arg(long)]
    pub force: bool,
    #[serde(flatten)]
    #[command(flatten)]
    pub config: AugmentConfig,
}

impl Default for AugmentParams {
    fn default() -> Self {
        AugmentParams {
            dataset: PathBuf::from("pdd-dataset"),
            embeddings: PathBuf::from("pdd-embeddings"),
            stats: PathBuf::from("pdd-stats"),
            out: PathBuf::from("pdd-augment"),
            splits: None,
            force: false,
            config: AugmentConfig::default(),
        }
    }
}
