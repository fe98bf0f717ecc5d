//! Parameters of `pdd split`: [`SplitConfig`], how the split is drawn (the pipeline's
//! `[split]` section, the command's flags), and [`SplitParams`], the dataset and the output
//! file.

use crate::error::ParamError;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema, clap::Args)]
#[serde(default, deny_unknown_fields)]
pub struct SplitConfig {
    /// Number of out-of-distribution drivers, drawn with the seed.
    #[arg(long, default_value_t = Self::default().ood)]
    pub ood: usize,
    /// Name the out-of-distribution drivers instead of drawing them (comma-separated on the
    /// command line).
    #[arg(long, value_delimiter = ',')]
    #[schemars(example = ["D26", "D27", "D28", "D29", "D30"])]
    pub ood_drivers: Option<Vec<String>>,
    /// Test routes per scenario type; the rest are training routes.
    #[arg(long, default_value_t = Self::default().test_routes_per_type)]
    pub test_routes_per_type: usize,
    /// Seed of the drivers' and routes' draws.
    #[arg(long, default_value_t = Self::default().seed)]
    pub seed: u64,
    /// Driver-level cross-validation: the seeded order of the drivers is cut into blocks of
    /// `ood` drivers and block `fold` is out of distribution (0 is the default split; with 30
    /// drivers and 5 out, folds 0–5 put every driver out of distribution once, and
    /// `pdd policy folds` merges their evaluations).
    #[arg(long, default_value_t = Self::default().fold)]
    pub fold: usize,
}

impl Default for SplitConfig {
    fn default() -> Self {
        SplitConfig { ood: 5, ood_drivers: None, test_routes_per_type: 3, seed: 7, fold: 0 }
    }
}

impl SplitConfig {
    /// The split's own bounds; those that depend on the dataset are checked when it is read.
    pub fn check(&self) -> Result<(), ParamError> {
        if self.ood_drivers.as_ref().is_some_and(|d| d.is_empty()) {
            return Err(ParamError::new("ood_drivers", "name at least one driver, or leave it out to draw `ood` drivers"));
        }
        if self.ood_drivers.is_some() && self.fold != 0 {
            return Err(ParamError::new("fold", "folds cut the drawn order of the drivers; leave ood_drivers out to use them"));
        }
        if self.ood == 0 && self.fold != 0 {
            return Err(ParamError::new("fold", "folds of 0 out-of-distribution drivers"));
        }
        Ok(())
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, clap::Args)]
#[serde(default, deny_unknown_fields)]
pub struct SplitParams {
    /// A converted dataset.
    pub dataset: PathBuf,
    /// Output file.
    #[arg(long, default_value_os_t = Self::default().out)]
    pub out: PathBuf,
    /// Replace the output file if it exists.
    #[arg(long)]
    pub force: bool,
    #[serde(flatten)]
    #[command(flatten)]
    pub config: SplitConfig,
}

impl Default for SplitParams {
    fn default() -> Self {
        SplitParams { dataset: PathBuf::from("pdd-dataset"), out: PathBuf::from("splits.json"), force: false, config: SplitConfig::default() }
    }
}
