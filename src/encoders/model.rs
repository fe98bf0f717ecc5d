//! The two encoders and the temperature. f_p: profile tokens -> backbone (a scratch
//! Transformer or a pretrained BERT) -> masked AAP into L segments (or the global mean) ->
//! projection head -> z_p. f_b: a window of k frames (state, action, optionally CNN
//! features of the thumbnail) -> input projection + positional embedding -> self-attention
//! -> AAP over time into L segments -> projection head -> z_b.

use super::bert::{Bert, BertConfig, PREFIX as BACKBONE};
use super::error::EncodersError;
use super::params::{EncoderConfig, Pooling};
use super::pooling;
use super::tokenizer::Batch;
use super::transformer::Encoder;
use super::weights::Weights;
use candle_core::{Device, Tensor};
use candle_nn::Linear;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// A two-layer projection head.
struct Head {
    l1: Linear,
    l2: Linear,
}

impl Head {
    fn new(w: &mut Weights, prefix: &str, d_in: usize, d_out: usize) -> Result<Self, EncodersError> {
        Ok(Head { l1: w.linear(&format!("{prefix}.l1"), d_in, d_out)?, l2: w.linear(&format!("{prefix}.l2"), d_out, d_out)? })
    }
    fn forward(&self, x: &Tensor, fused: bool) -> Result<Tensor, EncodersError> {
        use super::kernels::{gelu, linear};
        Ok(linear(&gelu(&linear(x, &self.l1, fused)?, fused)?, &self.l2, fused)?)
    }
}

enum TextBackbone {
    Scratch { tokens: Tensor, positions: Tensor, encoder: Encoder, d: usize },
    Pretrained { bert: Box<Bert>, fine_tune: bool },
}

/// Two strided 3x3 convolutions and a global mean: a thumbnail's features (shared with
/// the policy, which builds its own under another weight prefix).
pub struct ImageCnn {
    c1: Tensor,
    b1: Tensor,
    c2: Tensor,
    b2: Tensor,
}

pub const CNN_FEATURES: usize = 16;
/// Profiles per forward pass of a frozen backbone.
const FROZEN_CHUNK: usize = 4;

impl ImageCnn {
    pub fn new(w: &mut Weights, prefix: &str) -> Result<Self, EncodersError> {
        let b1 = 1.0 / (3.0f64 * 9.0).sqrt();
        let b2 = 1.0 / (8.0f64 * 9.0).sqrt();
        Ok(ImageCnn {
            c1: w.uniform(&format!("{prefix}.conv1.weight"), &[8, 3, 3, 3], b1)?,
            b1: w.uniform(&format!("{prefix}.conv1.bias"), &[8], b1)?,
            c2: w.uniform(&format!("{prefix}.conv2.weight"), &[CNN_FEATURES, 8, 3, 3], b2)?,
            b2: w.uniform(&format!("{prefix}.conv2.bias"), &[CNN_FEATURES], b2)?,
        })
    }
    /// (n, 3, h, w) in [0, 1] -> (n, CNN_FEATURES).
    pub fn forward(&self, x: &Tensor) -> Result<Tensor, EncodersError> {
        let y = x.conv2d(&self.c1, 1, 2, 1, 1)?.broadcast_add(&self.b1.reshape((1, 8, 1, 1))?)?.relu()?;
        let y = y.conv2d(&self.c2, 1, 2, 1, 1)?.broadcast_add(&self.b2.reshape((1, CNN_FEATURES, 1, 1))?)?.relu()?;
        Ok(y.mean(3)?.mean(2)?)
    }
}

pub struct Model {
    pub weights: Weights,
    text: TextBackbone,
    text_head: Head,
    pooling: Pooling,
    segments: usize,
    route_in: Linear,
    route_pos: Tensor,
    route_enc: Encoder,
    route_head: Head,
    cnn: Option<ImageCnn>,
    /// log τ when learned.
    log_tau: Option<Tensor>,
    tau: f64,
    /// A frozen backbone's token features of the batches seen (they cannot change).
    frozen_cache: std::sync::Mutex<Vec<(Vec<u32>, Vec<usize>, Tensor)>>,
    /// The fused CPU kernels (`kernels/`) for the scratch encoder, the route processor and
    /// the heads; off: candle's composed operations, the implementation they replaced.
    fused: std::sync::atomic::AtomicBool,
}

/// Where the profile encoder's backbone comes from.
pub enum TextSource {
    /// A small Transformer initialised from the seed.
    Scratch,
    /// A pretrained BERT: its config and tensors (from its folder, or a trained model's file).
    Pretrained { config: BertConfig, tensors: HashMap<String, Tensor>, origin: PathBuf },
}

/// A batch of route windows: features (batch, k, n_features) and, with the image input,
/// thumbnails (batch, k, 3, h, w).
pub struct Windows {
    pub features: Tensor,
    pub images: Option<Tensor>,
}

impl Model {
    /// Builds the model; `vocab` is the tokenizer's size, `n_features` the per-frame inputs.
    pub fn new(cfg: &EncoderConfig, text: TextSource, vocab: usize, n_features: usize, device: &Device) -> Result<Self, EncodersError> {
        let mut w = Weights::new(cfg.train.seed, device.clone());
        let l = cfg.segments();
        let (text, d_text) = match text {
            TextSource::Pretrained { config, tensors, origin } => {
                let bert = Bert::new(config, tensors, &mut w, &origin)?;
                let d = bert.config.hidden_size;
                (TextBackbone::Pretrained { bert: Box::new(bert), fine_tune: cfg.text.fine_tune }, d)
            }
            TextSource::Scratch => {
                let t = &cfg.text;
                let tokens = w.normal("text.tokens", &[vocab, t.d_model], 0.02)?;
                let positions = w.normal("text.positions", &[t.max_tokens, t.d_model], 0.02)?;
                let encoder = Encoder::new(&mut w, "text.encoder", t.d_model, t.layers, t.heads, t.ff)?;
                (TextBackbone::Scratch { tokens, positions, encoder, d: t.d_model }, t.d_model)
            }
        };
        let head_in = match cfg.pooling {
            Pooling::Aap => l * d_text,
            Pooling::Mean => d_text,
        };
        let text_head = Head::new(&mut w, "text.head", head_in, cfg.embedding_dim)?;
        let r = &cfg.route;
        let cnn = if r.inputs.contains(&super::params::Input::Image) { Some(ImageCnn::new(&mut w, "route.cnn")?) } else { None };
        let f_in = n_features + if cnn.is_some() { CNN_FEATURES } else { 0 };
        let route_in = w.linear("route.input", f_in, r.d_model)?;
        let route_pos = w.normal("route.positions", &[r.window, r.d_model], 0.02)?;
        let route_enc = Encoder::new(&mut w, "route.encoder", r.d_model, r.layers, r.heads, r.ff)?;
        let route_head = Head::new(&mut w, "route.head", l * r.d_model, cfg.embedding_dim)?;
        let log_tau = if cfg.learn_temperature { Some(w.constant("log_tau", &[1], cfg.temperature.ln() as f32)?) } else { None };
        Ok(Model {
            weights: w,
            text,
            text_head,
            pooling: cfg.pooling,
            segments: l,
            route_in,
            route_pos,
            route_enc,
            route_head,
            cnn,
            log_tau,
            tau: cfg.temperature,
            frozen_cache: Default::default(),
            fused: std::sync::atomic::AtomicBool::new(true),
        })
    }

    /// Runs the fused CPU kernels (the default) or candle's composed operations, which they
    /// replaced and which the checks compare them with.
    pub fn use_fused_kernels(&self, on: bool) {
        self.fused.store(on, std::sync::atomic::Ordering::Relaxed);
    }

    fn fused(&self) -> bool {
        self.fused.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Variables the optimizer updates (a frozen backbone's are left out).
    pub fn trainable(&self) -> Vec<(String, candle_core::Var)> {
        match &self.text {
            TextBackbone::Pretrained { fine_tune: false, .. } => self.weights.trainable(Some(&format!("{BACKBONE}."))),
            _ => self.weights.trainable(None),
        }
    }

    /// z_p (not normalised): (batch, embedding_dim).
    pub fn profiles(&self, batch: &Batch) -> Result<Tensor, EncodersError> {
        let dev = &self.weights.device;
        let n = batch.lengths.len();
        let ids = Tensor::from_vec(batch.ids.clone(), (n, batch.t), dev)?;
        let feats = match &self.text {
            TextBackbone::Scratch { tokens, positions, encoder, d } => {
                if batch.t > positions.dim(0)? {
                    return Err(EncodersError::Params(crate::error::ParamError::new("text.max_tokens", format!("a batch of {} tokens", batch.t))));
                }
                let x = tokens.index_select(&ids.flatten_all()?, 0)?.reshape((n, batch.t, *d))?;
                let x = x.broadcast_add(&positions.narrow(0, 0, batch.t)?)?;
                encoder.forward(&x, Some(&batch.lengths), self.fused())?
            }
            TextBackbone::Pretrained { bert, fine_tune: true } => bert.forward(&ids, &batch.lengths, self.fused())?,
            TextBackbone::Pretrained { bert, fine_tune: false } => {
                let mut cache = self.frozen_cache.lock().expect("the frozen backbone's cache");
                match cache.iter().find(|(i, l, _)| *i == batch.ids && *l == batch.lengths) {
                    Some((_, _, t)) => t.clone(),
                    None => {
                        // A few profiles at a time: the forward pass through tracked weights
                        // keeps every layer's activations until it returns.
                        let mut parts = Vec::new();
                        for start in (0..n).step_by(FROZEN_CHUNK) {
                            let len = FROZEN_CHUNK.min(n - start);
                            parts.push(bert.forward(&ids.narrow(0, start, len)?, &batch.lengths[start..start + len], self.fused())?.detach());
                        }
                        let y = Tensor::cat(&parts, 0)?;
                        cache.push((batch.ids.clone(), batch.lengths.clone(), y.clone()));
                        y
                    }
                }
            }
        };
        let pooled = match self.pooling {
            Pooling::Aap => pooling::aap(&feats, &batch.lengths, self.segments)?,
            Pooling::Mean => pooling::global_mean(&feats)?,
        };
        self.text_head.forward(&pooled.flatten_from(1)?, self.fused())
    }

    /// z_b (not normalised): (batch, embedding_dim).
    pub fn windows(&self, w: &Windows) -> Result<Tensor, EncodersError> {
        let (b, k, _) = w.features.dims3()?;
        let mut x = w.features.clone();
        if let (Some(cnn), Some(img)) = (&self.cnn, &w.images) {
            let (_, _, c, h, wd) = img.dims5()?;
            let f = cnn.forward(&img.reshape((b * k, c, h, wd))?)?.reshape((b, k, CNN_FEATURES))?;
            x = Tensor::cat(&[&x, &f], 2)?;
        }
        let h = super::kernels::linear(&x, &self.route_in, self.fused())?.broadcast_add(&self.route_pos.narrow(0, 0, k)?)?;
        let h = self.route_enc.forward(&h, None, self.fused())?;
        let pooled = pooling::aap(&h, &vec![k; b], self.segments)?;
        self.route_head.forward(&pooled.flatten_from(1)?, self.fused())
    }

    /// τ as a tensor (learned: exp of log τ clamped to [0.01, 1]).
    pub fn temperature(&self) -> Result<Tensor, EncodersError> {
        match &self.log_tau {
            Some(t) => Ok(t.clamp(0.01f64.ln(), 0.0)?.exp()?),
            None => Ok(Tensor::new(&[self.tau as f32], &self.weights.device)?),
        }
    }

    pub fn save(&self, path: &Path) -> Result<(), EncodersError> {
        self.weights.save(path)
    }

    pub fn load(&self, path: &Path) -> Result<(), EncodersError> {
        self.weights.load(path)
    }

    /// [`Model::load`] from the tensors of a file already read.
    pub fn load_tensors(&self, data: HashMap<String, Tensor>, path: &Path) -> Result<(), EncodersError> {
        self.weights.set_all(data, path)
    }
}
