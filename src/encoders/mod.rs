//! `pdd encoders`: the paper's user-embedding learning (section 5.3, details from 6.1). A
//! profile encoder f_p (trained WordPiece tokenizer + small Transformer, or a pretrained
//! BERT from a local folder, frozen or fine-tuned; masked AAP; projection head) and a route
//! processor f_b (windows of k frames of ego state, action and optionally a thumbnail CNN,
//! through self-attention) are trained with InfoNCE on the in-distribution drivers' training
//! routes, with AdamW, on candle (CPU by default; the `cuda` feature for GPUs).
//!
//! `train` writes MODEL_DIR (config.json, tokenizer.json, normalization.json,
//! model.safetensors, metrics.json/csv, loss.svg, splits.json, artifact.json); `eval`
//! recomputes the retrieval metrics; `embed` writes `user_embeddings.parquet` (z_p of every
//! driver with a profile, out-of-distribution drivers included) and optionally
//! `window_embeddings.parquet` (z_b per window).

pub mod batch;
pub mod bert;
pub mod data;
pub mod error;
pub mod evaluate;
pub mod kernels;
pub mod loss;
pub mod model;
pub mod optim;
pub mod output;
pub mod params;
pub mod pooling;
pub mod tokenizer;
pub mod train;
pub mod transformer;
pub mod weights;

pub use error::EncodersError;
pub use evaluate::Retrieval;
pub use params::{EmbedParams, EncoderConfig, Input, Pooling, TrainParams};

use crate::dataset::artifact::{ArtifactMeta, ARTIFACT_FILE};
use crate::dataset::Dataset;
use crate::dataset::Splits;
use crate::error::io_at;
use crate::staging::{Resume, Staging};
use batch::Corpus;
use candle_core::Device;
use model::{Model, TextSource};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// File names inside MODEL_DIR.
pub mod files {
    pub const CONFIG: &str = "config.json";
    pub const TOKENIZER: &str = "tokenizer.json";
    pub const BACKBONE_CONFIG: &str = "backbone_config.json";
    pub const NORMALIZATION: &str = "normalization.json";
    pub const MODEL: &str = "model.safetensors";
    pub const CHECKPOINT: &str = "checkpoint.safetensors";
    pub const OPTIMIZER: &str = "optimizer.safetensors";
    pub const STATE: &str = "state.json";
    pub const METRICS: &str = "metrics.json";
    pub const METRICS_CSV: &str = "metrics.csv";
    pub const LOSS_PLOT: &str = "loss.svg";
    pub const SPLITS: &str = "splits.json";
    pub const WINDOW_EMBEDDINGS: &str = "window_embeddings.parquet";
}

/// Metrics of one epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochMetrics {
    pub epoch: usize,
    pub step: usize,
    pub lr: f64,
    pub train_info_nce: f64,
    pub temperature: f64,
    pub heldout: Option<Retrieval>,
    pub ood: Option<Retrieval>,
    pub train_seconds: f64,
    pub steps_per_s: f64,
    pub windows_per_s: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct TrainReport {
    pub out: PathBuf,
    /// False when `--stop-after` left the run unfinished in `MODEL_DIR.partial`.
    pub finished: bool,
    pub parameters: usize,
    pub trainable_parameters: usize,
    pub train_windows: usize,
    pub heldout_windows: usize,
    pub ood_windows: usize,
    pub missing_images: usize,
    pub history: Vec<EpochMetrics>,
}

pub(crate) fn device() -> Result<Device, EncodersError> {
    #[cfg(feature = "cuda")]
    {
        Ok(Device::cuda_if_available(0)?)
    }
    #[cfg(not(feature = "cuda"))]
    {
        Ok(Device::Cpu)
    }
}

fn read_json<T: serde::de::DeserializeOwned>(dir: &Path, name: &str) -> Result<T, EncodersError> {
    let path = dir.join(name);
    let text = std::fs::read_to_string(&path).map_err(|e| EncodersError::NotAModel { path: dir.into(), reason: format!("{name}: {e}") })?;
    serde_json::from_str(&text).map_err(|e| EncodersError::NotAModel { path: path.clone(), reason: e.to_string() })
}

/// `pdd encoders train`.
/// `on_epoch` sees each epoch's metrics as soon as they are computed.
pub fn run_train(p: &TrainParams, progress: &indicatif::ProgressBar, on_epoch: &mut dyn FnMut(&EpochMetrics)) -> Result<TrainReport, EncodersError> {
    p.config.check()?;
    let ds = Dataset::open(&p.dataset)?.for_stage("pdd encoders train", p.source_root.clone());
    if p.config.route.inputs.contains(&params::Input::Action) {
        ds.require_actions("pdd encoders train (the route processor's `action` input)")?;
    }
    // Inputs are read before the output folder is started: a bad one leaves nothing behind.
    let (splits, split_bytes) = crate::split::for_training(&ds, p.splits.as_deref())?;
    let resume = if p.resume { Resume::Required { marker: files::STATE } } else { Resume::No };
    let staging = Staging::start(&p.out, p.force, resume)?;
    let dir = staging.tmp.clone();
    let cfg = &p.config;
    if p.resume {
        staging.ensure_unchanged(files::CONFIG, &serde_json::to_vec_pretty(cfg).expect("config serializes"), "config")?;
        staging.ensure_unchanged(files::SPLITS, &split_bytes, "splits")?;
    }
    let profiles = batch::Profiles::read(&ds)?;
    let dev = device()?;
    let (tok, source) = text_source(p, &dir, &splits, &profiles, &dev)?;
    // An interrupted run continues with the normalisation it started with.
    let norm = if p.resume { Some(read_json(&dir, files::NORMALIZATION)?) } else { None };
    let corpus = Corpus::load(&ds, &profiles, &splits, cfg, &tok, norm)?;
    let model = Model::new(cfg, source, tok.get_vocab_size(true), corpus.names.len(), &dev)?;
    model.use_fused_kernels(!p.composed_kernels);
    if !p.resume {
        tokenizer::save(&tok, &dir.join(files::TOKENIZER))?;
        write_json(&dir.join(files::CONFIG), cfg)?;
        write_json(&dir.join(files::NORMALIZATION), &corpus.norm)?;
        std::fs::write(dir.join(files::SPLITS), &split_bytes).map_err(io_at(&dir.join(files::SPLITS)))?;
    }
    let history = train::run_epochs(p, &dir, &model, &corpus, progress, on_epoch)?;
    let trainable: usize = model.trainable().iter().map(|(_, v)| v.elem_count()).sum();
    let finished = history.len() == cfg.train.epochs;
    let report = TrainReport {
        out: p.out.clone(),
        finished,
        parameters: model.weights.count(),
        trainable_parameters: trainable,
        train_windows: corpus.train.len(),
        heldout_windows: corpus.heldout.len(),
        ood_windows: corpus.ood.len(),
        missing_images: corpus.missing_images(),
        history,
    };
    if finished {
        finish_train(p, staging, &model, &corpus, &report, &split_bytes)?;
    }
    Ok(report)
}

/// The tokenizer and the text backbone: a pretrained one from its folder, or the scratch
/// encoder with the given tokenizer, one trained on the in-distribution drivers' profiles,
/// or (resuming) the tokenizer the interrupted run started with.
fn text_source(
    p: &TrainParams,
    dir: &Path,
    splits: &Splits,
    profiles: &batch::Profiles,
    dev: &Device,
) -> Result<(tokenizers::Tokenizer, TextSource), EncodersError> {
    let cfg = &p.config;
    Ok(match &cfg.text.pretrained {
        Some(folder) => {
            let f = bert::files(folder)?;
            let config = bert::read_config(&f.config)?;
            std::fs::copy(&f.config, dir.join(files::BACKBONE_CONFIG)).map_err(io_at(&f.config))?;
            let tensors = bert::read_tensors(&f.weights, dev)?;
            (tokenizer::load(&f.tokenizer)?, TextSource::Pretrained { config, tensors, origin: folder.clone() })
        }
        None => {
            let tok = match &cfg.text.tokenizer {
                _ if p.resume => tokenizer::load(&dir.join(files::TOKENIZER))?,
                Some(path) => tokenizer::load(path)?,
                None => {
                    let present: Vec<String> = splits.id_drivers.iter().filter(|d| profiles.contains(d)).cloned().collect();
                    tokenizer::train(&profiles.texts(&present)?, cfg.text.vocab_size)?
                }
            };
            (tok, TextSource::Scratch)
        }
    })
}

fn write_json<T: Serialize>(path: &Path, v: &T) -> Result<(), EncodersError> {
    Ok(crate::files::write_json(path, v)?)
}

/// Writes the finished model, its metrics and artifact.json, drops the checkpoint and
/// renames the staging folder.
fn finish_train(
    p: &TrainParams,
    staging: Staging,
    model: &Model,
    corpus: &Corpus,
    report: &TrainReport,
    split_bytes: &[u8],
) -> Result<(), EncodersError> {
    let dir = staging.tmp.clone();
    model.save(&dir.join(files::MODEL))?;
    output::write_metrics(&dir, &report.history)?;
    let splits_ref = match &p.splits {
        Some(s) => crate::checksum::absolute_display(s),
        None => crate::checksum::absolute_display(&p.out.join(files::SPLITS)),
    };
    let meta = ArtifactMeta {
        kind: "encoders".into(),
        pdd_version: env!("CARGO_PKG_VERSION").into(),
        splits: splits_ref,
        splits_sha256: crate::checksum::sha256_hex(split_bytes),
        trained_drivers: corpus.id_drivers.clone(),
        trained_routes: corpus.train_routes.clone(),
        ood_drivers_allowed: false,
    };
    write_json(&dir.join(ARTIFACT_FILE), &meta)?;
    for name in [files::CHECKPOINT, files::OPTIMIZER, files::STATE] {
        let _ = std::fs::remove_file(dir.join(name));
    }
    Ok(staging.finish()?)
}

/// A trained model read back from MODEL_DIR.
pub struct Loaded {
    pub config: EncoderConfig,
    pub tokenizer: tokenizers::Tokenizer,
    pub model: Model,
    pub norm: data::Normalization,
    pub splits: Splits,
}

pub fn load_model(dir: &Path) -> Result<Loaded, EncodersError> {
    if !dir.join(files::MODEL).is_file() {
        if !Staging::partial_path(dir).exists() {
            crate::files::expect_file(dir, files::MODEL, "the output folder of `pdd encoders train` (model.safetensors)")?;
        }
        let hint = "; an unfinished run is in the .partial folder (use --resume)";
        return Err(EncodersError::NotAModel { path: dir.into(), reason: format!("no {}{hint}", files::MODEL) });
    }
    let config: EncoderConfig = read_json(dir, files::CONFIG)?;
    config.check()?;
    let norm: data::Normalization = read_json(dir, files::NORMALIZATION)?;
    let tok = tokenizer::load(&dir.join(files::TOKENIZER))?;
    let splits = Splits::read(&dir.join(files::SPLITS))?;
    let dev = device()?;
    // model.safetensors is read once: the backbone is built from its `backbone.` tensors, then
    // every weight is set from it.
    let path = dir.join(files::MODEL);
    let data = candle_core::safetensors::load(&path, &dev).map_err(|e| EncodersError::NotAModel { path: path.clone(), reason: e.to_string() })?;
    let source = match config.text.pretrained {
        Some(_) => {
            let prefix = format!("{}.", bert::PREFIX);
            let tensors = data.iter().filter_map(|(k, v)| k.strip_prefix(&prefix).map(|rest| (rest.to_string(), v.clone()))).collect();
            TextSource::Pretrained { config: bert::read_config(&dir.join(files::BACKBONE_CONFIG))?, tensors, origin: path.clone() }
        }
        None => TextSource::Scratch,
    };
    let model = Model::new(&config, source, tok.get_vocab_size(true), norm.names.len(), &dev)?;
    model.load_tensors(data, &path)?;
    Ok(Loaded { config, tokenizer: tok, model, norm, splits })
}

#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    pub model: PathBuf,
    pub dataset: PathBuf,
    pub heldout: Option<Retrieval>,
    pub ood: Option<Retrieval>,
}

/// `pdd encoders eval MODEL_DIR DATASET`: retrieval on the model's split (`source_root`:
/// where the dataset's source folder is now, when it moved).
pub fn run_eval(model_dir: &Path, dataset: &Path, source_root: Option<&Path>) -> Result<EvalReport, EncodersError> {
    let l = load_model(model_dir)?;
    let ds = Dataset::open(dataset)?.for_stage("pdd encoders eval", source_root.map(Path::to_path_buf));
    let corpus = Corpus::load(&ds, &batch::Profiles::read(&ds)?, &l.splits, &l.config, &l.tokenizer, Some(l.norm.clone()))?;
    let (heldout, ood) = evaluate::both(&l.model, &corpus, &l.config)?;
    Ok(EvalReport { model: model_dir.into(), dataset: dataset.into(), heldout, ood })
}

#[derive(Debug, Clone, Serialize)]
pub struct EmbedReport {
    pub out: PathBuf,
    pub drivers: usize,
    pub id_drivers: usize,
    pub ood_drivers: usize,
    pub windows: usize,
    pub embedding_dim: usize,
}

/// `pdd encoders embed`.
pub fn run_embed(p: &EmbedParams, progress: &indicatif::ProgressBar) -> Result<EmbedReport, EncodersError> {
    crate::staging::refuse_existing(&p.out, p.force)?;
    let l = load_model(&p.model)?;
    let ds = Dataset::open(&p.dataset)?.for_stage("pdd encoders embed", p.source_root.clone());
    let staging = Staging::start(&p.out, p.force, Resume::No)?;
    progress.set_message("embedding");
    let result = output::embed(&l, &ds, &staging.tmp, p.windows);
    match result {
        Ok(mut r) => {
            staging.finish()?;
            r.out = p.out.clone();
            Ok(r)
        }
        Err(e) => {
            let _ = staging.abandon();
            Err(e)
        }
    }
}
