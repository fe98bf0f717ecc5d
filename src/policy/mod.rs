//! `pdd policy`: the downstream personalized policy (the paper's sections 5.1, 5.2, 5.4
//! and the recipe of 6.1, at a scale that trains on CPU). A small candle network stands in
//! for the VLA backbone: its motion head gives the base action (target speed, steer),
//! behaviour-cloned on the expert; its residual decoder picks one of 7x7 (speed scale,
//! steer delta) cells, conditioned by variant on the frozen user embedding z_p and the
//! instruction embedding (DMW, DMW-Vanilla), a style label (StyleDrive-like), a preference
//! vector (MORL-PD-like) or nothing (the backbone alone), and is fine-tuned by GRPO with
//! the alignment reward (the driver's own or the counter-driver's augmented action) and the
//! style-aware reward. Also the instruction classifier (the set is [`crate::instructions`]) and
//! the reward table.
//!
//! `train` writes POLICY_DIR: config.json, normalization.json, preferences.json,
//! instruction_classifier.json, rewards.json, splits.json, artifact.json, report.json,
//! profile_reference.json, profile_projection.json (how DMW reads z_p, where it projects
//! it: [`profile`]) and per variant VARIANT/{model.safetensors, bc.safetensors,
//! metrics.json, curves.svg}.

pub mod check;
pub mod classifier;
pub mod context;
pub mod crossing;
pub mod dagger;
pub mod data;
pub mod demonstrations;
pub mod drive;
pub mod error;
pub mod eval;
pub mod evaluate;
pub mod gap;
pub mod grpo;
pub mod load;
pub mod network;
pub mod observation;
pub mod observer;
pub mod output;
pub mod params;
pub mod profile;
pub mod residual;
pub mod reward;
pub mod scale_response;
pub mod shield;
pub mod sim_driver;
pub mod surroundings;
pub mod train;

pub use crate::instructions::Style;
pub use error::PolicyError;
pub use params::{PolicyConfig, TrainParams, Variant};

use crate::dataset::artifact::{ArtifactMeta, ARTIFACT_FILE};
use crate::dataset::embeddings::{UserEmbeddings, EMBEDDINGS_FILE};
use crate::dataset::Dataset;
use crate::encoders::data::Normalization;
use crate::error::io_at;
use crate::instructions::InstructionSet;
use crate::staging::{Resume, Staging};
use classifier::{ClassifierEval, StyleClassifier};
use context::Ctx;
use data::Preferences;
use network::PolicyNet;
use residual::Controller;
use reward::RewardTable;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// File names inside POLICY_DIR.
pub mod files {
    pub const CONFIG: &str = "config.json";
    pub const NORMALIZATION: &str = "normalization.json";
    pub const PREFERENCES: &str = "preferences.json";
    pub const CLASSIFIER: &str = "instruction_classifier.json";
    pub const REWARDS: &str = "rewards.json";
    pub const SPLITS: &str = "splits.json";
    pub const REPORT: &str = "report.json";
    /// Each variant's mean profile over its training drivers ([`super::context::ProfileReferences`]).
    pub const PROFILE_REFERENCE: &str = "profile_reference.json";
    pub const PROFILE_PROJECTION: &str = "profile_projection.json";
    pub const METRICS: &str = "metrics.json";
    pub const CURVES: &str = "curves.svg";
}

/// The state standardisation and the base speed label's mean and std.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyNormalization {
    pub state: Normalization,
    pub base_speed_mean_mps: f64,
    pub base_speed_std_mps: f64,
}

impl PolicyNormalization {
    /// Mean and std of the base's speed label, as [`context::decode_base`] reads them.
    pub fn speed_norm(&self) -> (f64, f64) {
        (self.base_speed_mean_mps, self.base_speed_std_mps)
    }

    /// Fitted on the training frames `idx`.
    fn fit(frames: &data::Frames, idx: &[usize]) -> Self {
        let (m, s) = mean_std(idx.iter().map(|&i| frames.base_speed[i]));
        PolicyNormalization { state: frames.fit_normalization(idx), base_speed_mean_mps: m, base_speed_std_mps: s.max(1e-3) }
    }
}

/// Mean and population standard deviation.
pub(crate) fn mean_std(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let v: Vec<f64> = v.collect();
    let m = v.iter().sum::<f64>() / v.len().max(1) as f64;
    (m, (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len().max(1) as f64).sqrt())
}

#[derive(Debug, Clone, Serialize)]
pub struct VariantReport {
    pub variant: Variant,
    pub parameters: usize,
    pub bc_seconds: f64,
    pub bc_steps_per_s: f64,
    pub grpo_seconds: f64,
    pub grpo_steps_per_s: f64,
    /// Held-out metrics after behaviour cloning and at the end.
    pub after_bc: Option<evaluate::HeldOut>,
    pub last: Option<evaluate::HeldOut>,
}

#[derive(Debug, Clone, Serialize)]
pub struct TrainReport {
    pub out: PathBuf,
    pub finished: bool,
    pub train_frames: usize,
    /// Frames of the expert's demonstrations the base was also cloned on.
    #[serde(default)]
    pub demo_frames: usize,
    /// Of them, those of the DAgger-style rounds (the base's own roll-outs, expert-labelled).
    #[serde(default)]
    pub dagger_frames: usize,
    /// The DAgger round's closed loop per route: [its speed over the label at scale 1, the
    /// slope per unit of scale] ([`scale_response`]; empty without a round).
    #[serde(default)]
    pub scale_response: std::collections::BTreeMap<String, [f64; 2]>,
    pub heldout_frames: usize,
    pub classifier: ClassifierEval,
    pub reward_check: Vec<check::RewardCheck>,
    pub variants: Vec<VariantReport>,
}

fn write_json<T: Serialize>(path: &Path, v: &T) -> Result<(), PolicyError> {
    Ok(crate::files::write_json(path, v)?)
}

pub(crate) fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, PolicyError> {
    let text = std::fs::read_to_string(path).map_err(|e| PolicyError::NotAPolicy { path: path.into(), reason: e.to_string() })?;
    serde_json::from_str(&text).map_err(|e| PolicyError::NotAPolicy { path: path.into(), reason: e.to_string() })
}

/// The weight-init seed of a variant.
/// The initial weights' seed, the same for every variant: the base part is drawn first, so
/// every variant starts from the same base (and, cloned on the same batches with the residual
/// loss kept out of it, ends with the same base: one base, as the paper's variants share
/// SimLingo).
fn init_seed(seed: u64) -> u64 {
    crate::rng::Rng::stream(seed, &[crate::rng::Rng::label("policy-init")]).next_u64()
}

/// `pdd policy train`.
pub fn run_train(p: &TrainParams, progress: &indicatif::ProgressBar) -> Result<TrainReport, PolicyError> {
    let cfg = &p.config;
    cfg.check()?;
    let table = match &cfg.rewards {
        Some(path) => RewardTable::read(path)?,
        None => RewardTable::builtin(),
    };
    let ds = Dataset::open(&p.dataset)?.for_stage("pdd policy train", p.source_root.clone());
    ds.require_actions("pdd policy train")?;
    // Inputs are read before the output folder is started: a bad one leaves nothing behind.
    let (splits, split_bytes) = crate::split::for_training(&ds, p.splits.as_deref())?;
    let (z_p, embedding_dim) = read_embeddings(&p.embeddings)?;
    let augmented = data::read_augmented(&p.augment)?;
    let resume = if p.resume { Resume::Required { marker: files::CONFIG } } else { Resume::No };
    let staging = Staging::start(&p.out, p.force, resume)?;
    let dir = staging.tmp.clone();
    if p.resume {
        staging.ensure_unchanged(files::CONFIG, &serde_json::to_vec_pretty(cfg).expect("config serializes"), "config")?;
        staging.ensure_unchanged(files::SPLITS, &split_bytes, "splits")?;
    }
    let image = cfg.inputs.contains(&params::ObsInput::Image).then_some(cfg.image_size);
    let mut frames = data::load(&ds, &splits.id_drivers, image, cfg.base_label, cfg.controller_time_constant_s)?;
    let demo_routes: Vec<String> = crate::scenarios::ROUTES
        .iter()
        .map(|r| r.route_id.to_string())
        .filter(|r| cfg.demonstrations.routes == params::DemoRoutes::All || !splits.is_test_route(r))
        .collect();
    demonstrations::append(&ds, cfg, &demo_routes, &mut frames)?;
    if cfg.variants.iter().any(|v| matches!(v, Variant::Dmw | Variant::Vanilla)) {
        if let Some(d) = frames.routes.iter().map(|r| r.driver.as_str()).find(|d| *d != demonstrations::DEMO_DRIVER && !z_p.contains_key(*d)) {
            return Err(PolicyError::Data {
                path: p.embeddings.join(EMBEDDINGS_FILE),
                reason: format!("no z_p for in-distribution driver {d} (the dmw and vanilla variants need every training driver's embedding)"),
            });
        }
    }
    let pick = |frames: &data::Frames, test: bool| -> Vec<usize> {
        (0..frames.len())
            .filter(|&i| !frames.demo[i] && splits.is_test_route(&frames.routes[frames.route_of[i]].route) == test && frames.has_expert(i))
            .collect()
    };
    let device = crate::encoders::device()?;
    let (dagger_frames, response) = dagger::relabel(&ds, cfg, &demo_routes, &pick(&frames, false), &mut frames, &device)?;
    let (train_idx, heldout_idx) = (pick(&frames, false), pick(&frames, true));
    let demo_idx: Vec<usize> = (0..frames.len()).filter(|&i| frames.demo[i] && frames.base_speed[i].is_finite()).collect();
    if train_idx.is_empty() {
        return Err(PolicyError::Data {
            path: ds.root.clone(),
            reason: "no training frames with expert labels for the in-distribution drivers".into(),
        });
    }
    // An interrupted run continues with the normalisation it started with.
    let fit_idx: Vec<usize> = train_idx.iter().chain(&demo_idx).copied().collect();
    let norm = if p.resume { read_json(&dir.join(files::NORMALIZATION))? } else { PolicyNormalization::fit(&frames, &fit_idx) };
    let prefs = Preferences::fit(&frames, &train_idx);
    let projection = if cfg.variants.iter().any(|v| matches!(v, Variant::Dmw | Variant::Vanilla)) {
        profile::ProfileProjection::fit(cfg, &z_p, &prefs)?
    } else {
        None
    };
    let embedding_dim = projection.as_ref().map_or(embedding_dim, profile::ProfileProjection::dim);
    let set = InstructionSet::builtin();
    let classifier = StyleClassifier::train(set.items.iter().map(|i| (i.text.as_str(), i.style)));
    let ctx = Ctx {
        cfg,
        frames: &frames,
        norm: &norm.state,
        speed_norm: norm.speed_norm(),
        train: train_idx,
        demos: demo_idx,
        heldout: heldout_idx,
        z_p: &z_p,
        projection: projection.as_ref(),
        embedding_dim,
        augmented: &augmented,
        prefs: &prefs,
        instructions: &set,
        classifier: &classifier,
        rewards: &table,
        controller: Controller::of(cfg),
        route_scale: context::route_scales(&frames, cfg.route_scale_closed_loop.then_some(&response)),
        device,
    };
    if !p.resume {
        write_json(&dir.join(files::CONFIG), cfg)?;
        write_json(&dir.join(files::NORMALIZATION), &norm)?;
        std::fs::write(dir.join(files::SPLITS), &split_bytes).map_err(io_at(&dir.join(files::SPLITS)))?;
    }
    let (variants, finished) = train_variants(&ctx, p, &dir, image.is_some(), progress)?;
    let report = TrainReport {
        out: p.out.clone(),
        finished,
        train_frames: ctx.train.len(),
        demo_frames: ctx.demos.len(),
        dagger_frames,
        scale_response: response.summary(),
        heldout_frames: ctx.heldout.len(),
        classifier: classifier::evaluate(&set),
        reward_check: check::reward_check(&ctx),
        variants,
    };
    if finished {
        write_json(&dir.join(files::PREFERENCES), &prefs)?;
        write_json(&dir.join(files::CLASSIFIER), &classifier)?;
        write_json(&dir.join(files::REWARDS), &table)?;
        write_json(&dir.join(files::REPORT), &report)?;
        write_json(&dir.join(files::PROFILE_REFERENCE), &context::ProfileReferences::of(&ctx)?)?;
        if let Some(p) = &projection {
            write_json(&dir.join(files::PROFILE_PROJECTION), p)?;
        }
        write_artifact(p, &ctx, &dir, &split_bytes)?;
        staging.finish()?;
    }
    Ok(report)
}

/// The user embeddings and their width (every driver's the same).
fn read_embeddings(dir: &Path) -> Result<(UserEmbeddings, usize), PolicyError> {
    let z_p = crate::dataset::embeddings::read(dir)?;
    let embedding_dim = z_p.values().next().map_or(0, Vec::len);
    if let Some((d, z)) = z_p.iter().find(|(_, z)| z.len() != embedding_dim) {
        return Err(PolicyError::Data {
            path: dir.join(EMBEDDINGS_FILE),
            reason: format!("z_p of {d} has {} values, others {embedding_dim}", z.len()),
        });
    }
    Ok((z_p, embedding_dim))
}

/// Behaviour cloning then GRPO of every variant not yet trained (a resumed run keeps the
/// finished ones), within the checkpoint budget: the variants' reports, and whether all
/// finished.
fn train_variants(
    ctx: &Ctx<'_>,
    p: &TrainParams,
    dir: &Path,
    image: bool,
    progress: &indicatif::ProgressBar,
) -> Result<(Vec<VariantReport>, bool), PolicyError> {
    let cfg = ctx.cfg;
    let per_bc = ctx.train.len().div_ceil(cfg.bc.batch_size) * cfg.bc.epochs;
    let steps = |v: Variant| per_bc + if v.grpo() { cfg.grpo.steps } else { 0 };
    progress.set_length(cfg.variants.iter().map(|v| steps(*v)).sum::<usize>() as u64);
    let mut budget = p.stop_after;
    let mut reports = Vec::new();
    for &v in &cfg.variants {
        let vdir = dir.join(v.as_str());
        if vdir.join(train::MODEL).is_file() {
            let h: train::History = read_json(&vdir.join(files::METRICS))?;
            progress.inc(steps(v) as u64);
            reports.push(output::variant_report(v, &h, 0));
            continue;
        }
        std::fs::create_dir_all(&vdir).map_err(io_at(&vdir))?;
        let net = PolicyNet::new(data::N_STATE, image, cfg.hidden, ctx.cond_dim(v), init_seed(cfg.seed), &ctx.device)?;
        let h = train::run(ctx, v, &net, &vdir, p.resume, &mut budget, progress)?;
        reports.push(output::variant_report(v, &h, net.weights.count()));
        if !h.done(ctx, v) {
            return Ok((reports, false));
        }
        output::finish_variant(&vdir, &net, &h)?;
    }
    Ok((reports, true))
}

/// artifact.json: the split and the drivers and routes the variants learned from.
fn write_artifact(p: &TrainParams, ctx: &Ctx<'_>, dir: &Path, split_bytes: &[u8]) -> Result<(), PolicyError> {
    let frames = ctx.frames;
    let splits_ref = match &p.splits {
        Some(s) => crate::checksum::absolute_display(s),
        None => crate::checksum::absolute_display(&p.out.join(files::SPLITS)),
    };
    let mut routes: Vec<String> = ctx.train.iter().map(|&i| frames.routes[frames.route_of[i]].route.clone()).collect();
    routes.sort();
    routes.dedup();
    let mut drivers: Vec<String> = frames.routes.iter().map(|r| r.driver.clone()).filter(|d| d != demonstrations::DEMO_DRIVER).collect();
    drivers.dedup();
    let meta = ArtifactMeta {
        kind: "policy".into(),
        pdd_version: env!("CARGO_PKG_VERSION").into(),
        splits: splits_ref,
        splits_sha256: crate::checksum::sha256_hex(split_bytes),
        trained_drivers: drivers,
        trained_routes: routes,
        ood_drivers_allowed: false,
    };
    write_json(&dir.join(ARTIFACT_FILE), &meta)
}

/// `pdd policy instructions`: the instruction set's held-out classifier accuracy.
pub fn run_instructions() -> ClassifierEval {
    classifier::evaluate(&InstructionSet::builtin())
}
