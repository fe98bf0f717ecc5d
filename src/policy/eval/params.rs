//! What `pdd policy eval` runs: [`EvalConfig`], which variants, styles and drivers and how
//! the simulator behaves (the pipeline's `[policy_eval]` section), and [`EvalParams`], the
//! policy, the datasets and artifacts it reads, and the definitions the roll-outs are
//! measured with. Checked before anything runs.

use crate::error::{ensure, ParamError};
use crate::policy::{Style, Variant};
use crate::sim::SimParams;
use crate::stats::StatsConfig;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The instruction an episode carries: none, or one of the three styles.
pub type EvalStyle = Option<Style>;

/// `none` or the style's name.
pub fn style_name(s: EvalStyle) -> &'static str {
    s.map_or("none", Style::as_str)
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct EvalConfig {
    /// Variants to evaluate; empty: every variant the policy folder holds.
    pub variants: Vec<Variant>,
    /// Styles for the variants that read instructions (the others run without one); the
    /// run without an instruction always comes first.
    pub styles: Vec<Style>,
    /// Which of a style's three instructions: 0 explicit, 1 implicit, 2 very implicit.
    pub directness: usize,
    /// Conditioning drivers; empty: every in- and out-of-distribution driver of the split.
    pub drivers: Vec<String>,
    /// The world: auto (the synthetic world on a synthetic PDD, else the log replay),
    /// replay or synthetic.
    pub world: crate::sim::WorldChoice,
    /// Also replay each driver's logged controls (the human replay).
    pub human_replay: bool,
    /// In the synthetic world, also drive synth's expert and each driver's own style model
    /// (the reachable ceiling of alignment and driving score).
    pub references: bool,
    /// Also drive the base alone (the identity residual) of the first evaluated variant:
    /// the variants share one base, so this row shows what each residual adds to it.
    pub base_alone: bool,
    /// Episodes advanced in lock step through one batched network call.
    pub batch: usize,
    /// Keep the raw roll-outs (pdd-raw layout) beside their converted datasets.
    pub keep_raw: bool,
    /// The closed loop.
    pub sim: SimParams,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            variants: Vec::new(),
            styles: Style::ALL.to_vec(),
            directness: 0,
            drivers: Vec::new(),
            world: crate::sim::WorldChoice::Auto,
            human_replay: true,
            references: true,
            base_alone: true,
            batch: 64,
            keep_raw: false,
            sim: SimParams::default(),
        }
    }
}

impl EvalConfig {
    pub fn check(&self) -> Result<(), ParamError> {
        ensure(self.directness <= 2, "directness", || format!("{} (0 explicit, 1 implicit, 2 very implicit)", self.directness))?;
        ensure(self.batch > 0, "batch", || format!("must be at least 1, got {:?}", self.batch))?;
        self.sim.check()?;
        let mut seen = std::collections::BTreeSet::new();
        if let Some(v) = self.variants.iter().find(|v| !seen.insert(**v)) {
            return Err(ParamError::new("variants", format!("{} is listed twice", v.as_str())));
        }
        Ok(())
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalParams {
    /// POLICY_DIR of `pdd policy train`.
    pub policy: PathBuf,
    /// The converted dataset whose test routes are replayed.
    pub dataset: PathBuf,
    /// `splits.json` (test routes, in- and out-of-distribution drivers); unset: the one
    /// POLICY_DIR was trained with.
    pub splits: Option<PathBuf>,
    /// EMB_DIR of `pdd encoders embed`: z_p of every conditioning driver (dmw, vanilla).
    pub embeddings: Option<PathBuf>,
    /// `pdd cluster`'s output: with it every roll-out gets its Alignment Score.
    pub clusters: Option<PathBuf>,
    pub out: PathBuf,
    pub force: bool,
    /// The statistics the roll-outs are measured with (the pipeline's `[stats]`).
    pub stats: StatsConfig,
    /// Where the dataset's source folder is now, when it moved (`--source-root`; see
    /// [`crate::convert::source_root`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub source_root: Option<PathBuf>,
    /// Study folders scored by `pdd study score` whose ratings of these roll-outs fill the
    /// tables' Ratings columns.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ratings: Vec<PathBuf>,
    #[serde(flatten)]
    pub config: EvalConfig,
}

impl Default for EvalParams {
    fn default() -> Self {
        EvalParams {
            policy: PathBuf::from("pdd-policy"),
            dataset: PathBuf::from("pdd-dataset"),
            splits: None,
            embeddings: None,
            clusters: None,
            out: PathBuf::from("pdd-policy-eval"),
            force: false,
            stats: StatsConfig::default(),
            source_root: None,
            ratings: Vec::new(),
            config: EvalConfig::default(),
        }
    }
}

impl EvalParams {
    pub fn check(&self) -> Result<(), ParamError> {
        self.config.check()?;
        self.stats.check()
    }
}
