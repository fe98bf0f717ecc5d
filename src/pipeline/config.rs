//! `pdd.toml`: one section per stage, each the stage's own configuration type (paths between
//! stages are the pipeline's business and not in the file), so that a default is written once,
//! in the stage's `params.rs`. Sections of optional stages add `enabled`. `pdd pipeline init`
//! writes the documented defaults ([`super::template`]).

use crate::align::AlignConfig;
use crate::augment::AugmentConfig;
use crate::cluster::ClusterConfig;
use crate::convert::ConvertConfig;
use crate::export::ExportConfig;
use crate::policy::eval::EvalConfig;
use crate::split::SplitConfig;
use crate::stats::StatsConfig;
use crate::synth::SynthConfig;
use serde::{Deserialize, Serialize};
use std::marker::PhantomData;
use std::path::PathBuf;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PipelineConfig {
    /// Folder of the run: one sub-folder per stage (raw, dataset, validate, stats, split,
    /// clusters, encoders, embeddings, augment, policy, policy-eval, align, study, export, report) and
    /// the stage fingerprints (.fingerprints/).
    pub run_dir: PathBuf,
    /// Write a synthetic PDD first (stage `synth`). Turn off and set `convert.raw` to run on a
    /// real PDD download.
    pub synth: Toggle<SynthConfig, On>,
    /// The raw PDD into the Parquet dataset (stage `convert`).
    pub convert: ConvertSection,
    /// Route-level statistics and the paper's driving metrics (stage `stats`); the policy
    /// evaluation measures its roll-outs with the same definitions.
    pub stats: StatsConfig,
    /// In- and out-of-distribution drivers, train and test routes (stage `split`).
    pub split: SplitConfig,
    /// Drivers clustered by behaviour (stage `cluster`).
    pub cluster: ClusterConfig,
    /// The profile encoder and route processor (stage `encoders`) and the user embeddings
    /// (stage `embed`).
    pub encoders: EncodersSection,
    /// Counter-driver augmentation from the user embeddings (stage `augment`; needs encoders).
    pub augment: Toggle<AugmentConfig, On>,
    /// The downstream personalized policy (stage `policy-train`; needs encoders and augment).
    pub policy: PolicySection,
    /// Closed-loop evaluation of every trained variant (stage `policy-eval`; needs
    /// policy-train and cluster): every test route, every ID and OOD driver, no instruction
    /// then each style.
    pub policy_eval: Toggle<EvalConfig, On>,
    /// The Alignment Score (stage `align-score`); it also scores the policy-eval roll-outs
    /// (no instruction) when that stage ran.
    pub align: AlignConfig,
    /// The paper's two user studies of the policy evaluation's roll-outs, answered by the
    /// simulated panel (stage `study`; needs policy-eval): clips, a blind balanced design,
    /// ratings that the report's tables show as SIMULATED.
    pub study: Toggle<crate::study::PanelStudies, On>,
    /// Training shards (stage `export`; off by default: they are large).
    pub export: Toggle<ExportConfig, Off>,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        PipelineConfig {
            run_dir: PathBuf::from("pdd-run"),
            synth: Toggle::default(),
            convert: ConvertSection::default(),
            stats: StatsConfig::default(),
            split: SplitConfig::default(),
            cluster: ClusterConfig::default(),
            encoders: EncodersSection::default(),
            augment: Toggle::default(),
            policy: PolicySection::default(),
            policy_eval: Toggle::default(),
            align: AlignConfig::default(),
            study: Toggle::default(),
            export: Toggle::default(),
        }
    }
}

/// An optional stage's section: whether it runs (by default as `D` says) and its configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields, bound(serialize = "T: Serialize", deserialize = "T: Deserialize<'de> + Default, D: Switch"))]
#[schemars(bound = "T: schemars::JsonSchema + Default + Serialize, D: Switch")]
pub struct Toggle<T, D> {
    /// Run this stage.
    pub enabled: bool,
    #[serde(flatten)]
    pub config: T,
    #[serde(skip)]
    #[schemars(skip)]
    pub default: PhantomData<D>,
}

/// Whether an optional stage runs by default.
pub trait Switch {
    const ENABLED: bool;
}

/// On by default.
#[derive(Debug, Clone, Copy, PartialEq, Eq, schemars::JsonSchema)]
pub struct On;
/// Off by default.
#[derive(Debug, Clone, Copy, PartialEq, Eq, schemars::JsonSchema)]
pub struct Off;

impl Switch for On {
    const ENABLED: bool = true;
}

impl Switch for Off {
    const ENABLED: bool = false;
}

impl<T: Default, D: Switch> Default for Toggle<T, D> {
    fn default() -> Self {
        Toggle { enabled: D::ENABLED, config: T::default(), default: PhantomData }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ConvertSection {
    /// The raw PDD root when synth is off (a real download).
    #[schemars(example = "/data/pdd-raw")]
    pub raw: Option<PathBuf>,
    /// Worker threads (0: every core).
    pub jobs: usize,
    #[serde(flatten)]
    pub config: ConvertConfig,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct EncodersSection {
    /// Train the encoders with InfoNCE (stage `encoders`, about 5 min on 2 cores for the
    /// default dataset) and write every driver's user embedding z_p (stage `embed`).
    pub enabled: bool,
    /// Also write z_b of every window (embeddings/window_embeddings.parquet).
    pub embed_windows: bool,
    /// The encoders' configuration: any field of `pdd encoders train --config` (README).
    pub model: crate::encoders::EncoderConfig,
}

impl Default for EncodersSection {
    fn default() -> Self {
        EncodersSection { enabled: true, embed_windows: false, model: crate::encoders::EncoderConfig::default() }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PolicySection {
    /// Train the policy's variants: behaviour cloning, then GRPO of the residual decoder.
    pub enabled: bool,
    /// The policy's configuration: any field of `pdd policy train --config` (README).
    pub model: crate::policy::PolicyConfig,
}

impl Default for PolicySection {
    fn default() -> Self {
        PolicySection { enabled: true, model: crate::policy::PolicyConfig::default() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_template_parses_to_the_defaults_and_unknown_keys_are_refused() {
        let template = super::super::template::template();
        let parsed: PipelineConfig = toml::from_str(&template).unwrap();
        assert_eq!(parsed, PipelineConfig::default());
        for bad in
            ["[synth]\ndriverz = 3\n", "[policy_eval.sim]\nreactiv = true\n", "[encoders.model.train]\nepoch = 2\n", "[convert]\nimage = \"ref\"\n"]
        {
            assert!(toml::from_str::<PipelineConfig>(bad).is_err(), "unknown keys are refused: {bad}");
        }
        let partial: PipelineConfig = toml::from_str("[synth]\ndrivers = 4\n[export]\nenabled = true\nwindow = 8\n").unwrap();
        assert_eq!((partial.synth.config.drivers, partial.synth.enabled, partial.synth.config.seed), (4, true, 7));
        assert_eq!((partial.export.enabled, partial.export.config.window, partial.export.config.stride), (true, 8, 4));
    }
}
