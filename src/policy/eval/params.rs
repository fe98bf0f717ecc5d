//! What `pdd policy eval` runs: which variants, styles and drivers, on which routes, and
//! how the simulator behaves. Serde with documented defaults, checked before anything runs.

use crate::policy::{PolicyError, Style, Variant};
use crate::sim::SimParams;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The instruction an episode carries: none, or one of the three styles.
pub type EvalStyle = Option<Style>;

/// `none` or the style's name.
pub fn style_name(s: EvalStyle) -> &'static str {
    s.map_or("none", Style::as_str)
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalParams {
    /// POLICY_DIR of `pdd policy train`.
    pub policy: PathBuf,
    /// The converted dataset whose test routes are replayed.
    pub dataset: PathBuf,
    /// `splits.json` (test routes, in- and out-of-distribution drivers). Default: the one
    /// POLICY_DIR was trained with.
    pub splits: Option<PathBuf>,
    /// EMB_DIR of `pdd encoders embed`: z_p of every conditioning driver (dmw, vanilla).
    pub embeddings: Option<PathBuf>,
    /// `pdd cluster`'s output: with it every roll-out gets its Alignment Score.
    pub clusters: Option<PathBuf>,
    pub out: PathBuf,
    /// Variants to evaluate. Default: every variant POLICY_DIR holds.
    pub variants: Vec<Variant>,
    /// Styles for the variants that read instructions (the others run without one).
    /// Default: all three; the run without an instruction always comes first.
    pub styles: Vec<Style>,
    /// Which of a style's three instructions: 0 explicit, 1 implicit, 2 very implicit. Default 0.
    pub directness: usize,
    /// Conditioning drivers. Default: every in- and out-of-distribution driver of the split.
    pub drivers: Vec<String>,
    /// Also replay each driver's logged controls (the human replay: the ceiling). Default true.
    pub human_replay: bool,
    /// Episodes advanced in lock step through one batched network call. Default 64.
    pub batch: usize,
    /// Keep the raw roll-outs (pdd-raw layout) beside their converted datasets. Default false.
    pub keep_raw: bool,
    pub sim: SimParams,
    pub force: bool,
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
            variants: Vec::new(),
            styles: Style::ALL.to_vec(),
            directness: 0,
            drivers: Vec::new(),
            human_replay: true,
            batch: 64,
            keep_raw: false,
            sim: SimParams::default(),
            force: false,
        }
    }
}

impl EvalParams {
    pub fn check(&self) -> Result<(), PolicyError> {
        let bad = |field: &'static str, reason: String| Err(PolicyError::Params { field, reason });
        if self.directness > 2 {
            return bad("directness", format!("{} (0 explicit, 1 implicit, 2 very implicit)", self.directness));
        }
        if self.batch == 0 {
            return bad("batch", "must be at least 1".into());
        }
        let s = &self.sim;
        if !(s.timeout_factor >= 0.0 && s.timeout_margin_s >= 0.0 && s.completion_tolerance_m >= 0.0) {
            return bad("sim", "timeout_factor, timeout_margin_s and completion_tolerance_m must be >= 0".into());
        }
        let mut seen = std::collections::BTreeSet::new();
        if let Some(v) = self.variants.iter().find(|v| !seen.insert(**v)) {
            return bad("variants", format!("{} is listed twice", v.as_str()));
        }
        Ok(())
    }
}
