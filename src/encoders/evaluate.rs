//! Retrieval evaluation: each window's z_b is compared with the z_p of every candidate
//! driver (the training drivers for held-out routes; the out-of-distribution drivers, from
//! their profiles alone, for zero-shot retrieval). Reports InfoNCE, top-1 and top-5
//! accuracy beside their chance levels.

use super::batch::Corpus;
use super::data::Window;
use super::error::EncodersError;
use super::loss;
use super::model::Model;
use super::params::EncoderConfig;
use super::tokenizer::Batch;
use candle_core::Tensor;
use serde::{Deserialize, Serialize};

/// Windows per forward pass at evaluation.
pub const EVAL_CHUNK: usize = 512;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Retrieval {
    pub windows: usize,
    pub candidates: usize,
    pub info_nce: f64,
    pub top1: f64,
    pub top5: f64,
    pub chance_top1: f64,
    pub chance_top5: f64,
    /// Routes (driver x route) retrieved from the mean of their windows' logits.
    pub routes: usize,
    pub route_top1: f64,
}

/// z_b of `ws`, in chunks, without gradients.
pub fn window_embeddings(model: &Model, corpus: &Corpus, ws: &[Window], cfg: &EncoderConfig) -> Result<Tensor, EncodersError> {
    let dev = &model.weights.device;
    let mut parts = Vec::new();
    for chunk in ws.chunks(EVAL_CHUNK) {
        parts.push(model.windows(&corpus.tensors(chunk, cfg, dev)?)?.detach());
    }
    Ok(Tensor::cat(&parts, 0)?)
}

pub fn retrieval(model: &Model, corpus: &Corpus, ws: &[Window], profiles: &Batch, cfg: &EncoderConfig) -> Result<Option<Retrieval>, EncodersError> {
    if ws.is_empty() {
        return Ok(None);
    }
    let z_p = model.profiles(profiles)?.detach();
    let z_b = window_embeddings(model, corpus, ws, cfg)?;
    let labels = corpus.labels(ws);
    let tau = model.temperature()?.detach();
    let lg = loss::logits(&z_b, &z_p, &tau)?;
    let nce = loss::info_nce_of_logits(&lg, &labels)?.to_scalar::<f32>()? as f64;
    let rows: Vec<Vec<f32>> = lg.to_vec2()?;
    let n = profiles.lengths.len();
    let (route_rows, route_labels) = per_route(ws, &rows, &labels);
    Ok(Some(Retrieval {
        windows: ws.len(),
        candidates: n,
        info_nce: nce,
        top1: loss::top_k(&rows, &labels, 1),
        top5: loss::top_k(&rows, &labels, 5),
        chance_top1: loss::chance(1, n),
        chance_top5: loss::chance(5, n),
        routes: route_labels.len(),
        route_top1: loss::top_k(&route_rows, &route_labels, 1),
    }))
}

/// Mean logits of each route's windows, and the route's label.
fn per_route(ws: &[Window], rows: &[Vec<f32>], labels: &[u32]) -> (Vec<Vec<f32>>, Vec<u32>) {
    let mut acc: std::collections::BTreeMap<usize, (Vec<f64>, usize, u32)> = std::collections::BTreeMap::new();
    for ((w, row), &y) in ws.iter().zip(rows).zip(labels) {
        let e = acc.entry(w.route).or_insert_with(|| (vec![0.0; row.len()], 0, y));
        e.0.iter_mut().zip(row).for_each(|(a, v)| *a += *v as f64);
        e.1 += 1;
    }
    acc.into_values().map(|(sum, n, y)| (sum.iter().map(|v| (v / n as f64) as f32).collect(), y)).unzip()
}

/// Held-out (training drivers, test routes) and zero-shot (out-of-distribution) retrieval.
pub fn both(model: &Model, corpus: &Corpus, cfg: &EncoderConfig) -> Result<(Option<Retrieval>, Option<Retrieval>), EncodersError> {
    let heldout = retrieval(model, corpus, &corpus.heldout, &corpus.id_profiles, cfg)?;
    let ood = match &corpus.ood_profiles {
        Some(p) => retrieval(model, corpus, &corpus.ood, p, cfg)?,
        None => None,
    };
    Ok((heldout, ood))
}

impl Retrieval {
    pub fn line(&self) -> String {
        format!(
            "InfoNCE {:.3}, top-1 {:.3} (chance {:.3}), top-5 {:.3} (chance {:.3}) over {} windows, {} drivers; per route top-1 {:.3} over {} routes",
            self.info_nce, self.top1, self.chance_top1, self.top5, self.chance_top5, self.windows, self.candidates, self.route_top1, self.routes
        )
    }
}
