//! The training loop of `pdd encoders train`: per step, z_p of every training driver and
//! z_b of a batch of windows, the InfoNCE loss, backprop into both encoders, clipping and an
//! AdamW update; per epoch, held-out and zero-shot retrieval, a checkpoint (weights,
//! optimizer moments, state) in `MODEL_DIR.partial` so that `--resume` continues exactly.

use super::batch::Corpus;
use super::data::Window;
use super::error::EncodersError;
use super::evaluate::{self, Retrieval};
use super::kernels;
use super::loss;
use super::model::Model;
use super::optim::AdamW;
use super::{files, EncoderConfig, EpochMetrics, TrainParams};
use crate::rng::Rng;
use candle_core::Device;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

/// `state.json` of an unfinished run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct State {
    pub epochs_done: usize,
    pub step: usize,
    pub history: Vec<EpochMetrics>,
}

/// Runs the remaining epochs; returns the history.
pub fn run_epochs(
    p: &TrainParams,
    dir: &Path,
    model: &Model,
    corpus: &Corpus,
    progress: &indicatif::ProgressBar,
    on_epoch: &mut dyn FnMut(&EpochMetrics),
) -> Result<Vec<EpochMetrics>, EncodersError> {
    let cfg = &p.config;
    let tc = &cfg.train;
    let mut opt = AdamW::new(model.trainable(), tc)?;
    let mut state = State { epochs_done: 0, step: 0, history: Vec::new() };
    let state_path = dir.join(files::STATE);
    if p.resume && state_path.is_file() {
        let text = std::fs::read_to_string(&state_path).map_err(crate::error::io_at(&state_path))?;
        state = serde_json::from_str(&text).map_err(|e| EncodersError::NotAModel { path: state_path.clone(), reason: e.to_string() })?;
        model.load(&dir.join(files::CHECKPOINT))?;
        opt.load(&dir.join(files::OPTIMIZER), state.step)?;
    }
    let per_epoch = corpus.train.len().div_ceil(tc.batch_size);
    let total = per_epoch * tc.epochs;
    let dev = model.weights.device.clone();
    let last = p.stop_after.map_or(tc.epochs, |n| (state.epochs_done + n).min(tc.epochs));
    progress.set_length(total as u64);
    progress.set_position(state.step as u64);
    for epoch in state.epochs_done..last {
        let started = Instant::now();
        let mut order = corpus.train.clone();
        Rng::stream(tc.seed, &[Rng::label("epoch"), epoch as u64]).shuffle(&mut order);
        let (mut sum, mut n) = (0f64, 0usize);
        for batch in order.chunks(tc.batch_size) {
            let lr = AdamW::lr_at(tc, opt.step, total);
            let value = kernels::on_rayon_thread(|| step(model, corpus, batch, cfg, &dev, &mut opt, lr))?;
            sum += value * batch.len() as f64;
            n += batch.len();
            progress.inc(1);
            progress.set_message(format!("epoch {}/{} loss {value:.3}", epoch + 1, tc.epochs));
        }
        let train_s = started.elapsed().as_secs_f64();
        let (heldout, ood) = kernels::on_rayon_thread(|| evaluate::both(model, corpus, cfg))?;
        let m = EpochMetrics {
            epoch: epoch + 1,
            step: opt.step,
            lr: AdamW::lr_at(tc, opt.step.saturating_sub(1), total),
            train_info_nce: sum / n.max(1) as f64,
            temperature: model.temperature()?.to_vec1::<f32>()?[0] as f64,
            heldout,
            ood,
            train_seconds: train_s,
            steps_per_s: per_epoch as f64 / train_s,
            windows_per_s: n as f64 / train_s,
        };
        on_epoch(&m);
        state.history.push(m);
        state.epochs_done = epoch + 1;
        state.step = opt.step;
        model.save(&dir.join(files::CHECKPOINT))?;
        opt.save(&dir.join(files::OPTIMIZER))?;
        crate::files::write_atomic(&state_path, &serde_json::to_vec_pretty(&state).expect("the training state serializes"))?;
    }
    Ok(state.history)
}

/// One training step on `batch`: both encoders forward, the InfoNCE loss, backward, an AdamW
/// update at `lr`; returns the loss.
fn step(model: &Model, corpus: &Corpus, batch: &[Window], cfg: &EncoderConfig, dev: &Device, opt: &mut AdamW, lr: f64) -> Result<f64, EncodersError> {
    let z_p = model.profiles(&corpus.id_profiles)?;
    let z_b = model.windows(&corpus.tensors(batch, cfg, dev)?)?;
    let l = loss::info_nce(&z_b, &z_p, &corpus.labels(batch), &model.temperature()?)?;
    let value = l.to_scalar::<f32>()? as f64;
    if !value.is_finite() {
        return Err(EncodersError::Params(crate::error::ParamError::new(
            "train.lr",
            format!("the loss became {value} at step {}; lower the learning rate", opt.step),
        )));
    }
    opt.step(&l.backward()?, lr)?;
    Ok(value)
}

fn show(r: &Option<Retrieval>) -> String {
    r.as_ref().map_or("-".into(), |r| {
        format!("top-1 {:.3} (chance {:.3}) top-5 {:.3} (chance {:.3}) route top-1 {:.3}", r.top1, r.chance_top1, r.top5, r.chance_top5, r.route_top1)
    })
}

pub fn epoch_line(m: &EpochMetrics) -> String {
    format!(
        "epoch {:>3}  train InfoNCE {:.3}  held-out {}  zero-shot OOD {}  τ {:.3}  {:.1} steps/s",
        m.epoch,
        m.train_info_nce,
        show(&m.heldout),
        show(&m.ood),
        m.temperature,
        m.steps_per_s
    )
}
