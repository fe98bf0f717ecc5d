//! The encoders' configuration (serde; every default documented here and in the README):
//! the tokenizer, the profile encoder f_p with its pooling, the route processor f_b, the
//! InfoNCE temperature and the optimizer. Checked once by [`EncoderConfig::check`]; the
//! trained model keeps it in `config.json`.

use super::errors::EncodersError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// How token features are pooled before the projection head.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Pooling {
    /// Masked Adaptive Average Pooling into `segments` segments (padding excluded).
    Aap,
    /// The paper's ablation: the unmasked global mean over all positions, padding included.
    Mean,
}

/// Per-frame inputs of the route processor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Input {
    /// Ego state q_t: speed, accelerations, yaw rate, speed limit, target points in the ego
    /// frame, expert target speed, front vehicle distance, headway, inverse TTC, junction.
    State,
    /// The driver's action a_t: throttle, brake, steer.
    Action,
    /// A small CNN over the frame thumbnail (the images table of `--images thumbnails`, or
    /// the source JPEGs decoded at 1/8 scale).
    Image,
}

/// The profile encoder's text backbone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TextConfig {
    /// A local folder with `config.json`, `model.safetensors`, `tokenizer.json` of a BERT
    /// (or DeBERTa-v2/v3) model; without it a small Transformer is trained from scratch.
    pub pretrained: Option<PathBuf>,
    /// Fine-tune the pretrained backbone (true) or keep it frozen. Default false.
    pub fine_tune: bool,
    /// An existing `tokenizer.json` for the scratch encoder; without it a WordPiece
    /// tokenizer is trained on the profile texts.
    pub tokenizer: Option<PathBuf>,
    /// WordPiece vocabulary size when training the tokenizer. Default 1000.
    pub vocab_size: usize,
    /// Longest token sequence; longer profiles are truncated. Default 256.
    pub max_tokens: usize,
    /// Scratch encoder width. Default 64.
    pub d_model: usize,
    /// Default 2.
    pub layers: usize,
    /// Default 4.
    pub heads: usize,
    /// Feed-forward width. Default 128.
    pub ff: usize,
}

impl Default for TextConfig {
    fn default() -> Self {
        TextConfig {
            pretrained: None,
            fine_tune: false,
            tokenizer: None,
            vocab_size: 1000,
            max_tokens: 256,
            d_model: 64,
            layers: 2,
            heads: 4,
            ff: 128,
        }
    }
}

/// The route processor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RouteConfig {
    /// Window length k in frames (10 = 2 s at 5 Hz). Default 10.
    pub window: usize,
    /// Frames between training windows' ends. Default 5.
    pub stride: usize,
    /// Frames between evaluation windows' ends. Default 10.
    pub eval_stride: usize,
    /// Default ["state", "action"]; add "image" for the thumbnail CNN.
    pub inputs: Vec<Input>,
    /// Thumbnail size the CNN sees (width, height). Default [32, 16].
    pub image_size: [usize; 2],
    /// Default 64.
    pub d_model: usize,
    /// Default 2.
    pub layers: usize,
    /// Default 4.
    pub heads: usize,
    /// Default 128.
    pub ff: usize,
}

impl Default for RouteConfig {
    fn default() -> Self {
        RouteConfig {
            window: 10,
            stride: 5,
            eval_stride: 10,
            inputs: vec![Input::State, Input::Action],
            image_size: [32, 16],
            d_model: 64,
            layers: 2,
            heads: 4,
            ff: 128,
        }
    }
}

/// Optimizer and schedule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// AdamW learning rate (the paper's). Default 1e-4.
    pub lr: f64,
    /// AdamW decoupled weight decay (the paper's). Default 1e-3.
    pub weight_decay: f64,
    /// Default 0.9.
    pub beta1: f64,
    /// Default 0.999.
    pub beta2: f64,
    /// Default 1e-8.
    pub eps: f64,
    /// Windows per step. Default 128 (each step also runs the profile encoder over every
    /// training driver's profile, most of a step's cost, so larger batches train faster).
    pub batch_size: usize,
    /// Default 20.
    pub epochs: usize,
    /// Linear warm-up steps. Default 100.
    pub warmup_steps: usize,
    /// After warm-up: `cosine` decay to `min_lr_ratio` x lr, or `constant`. Default cosine.
    pub schedule: Schedule,
    /// Default 0.1.
    pub min_lr_ratio: f64,
    /// Global gradient-norm clipping; 0 disables. Default 1.0.
    pub grad_clip: f64,
    /// Default 7.
    pub seed: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Schedule {
    Cosine,
    Constant,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            lr: 1e-4,
            weight_decay: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            batch_size: 128,
            epochs: 20,
            warmup_steps: 100,
            schedule: Schedule::Cosine,
            min_lr_ratio: 0.1,
            grad_clip: 1.0,
            seed: 7,
        }
    }
}

/// Everything that defines a model and its training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EncoderConfig {
    pub text: TextConfig,
    pub route: RouteConfig,
    pub train: TrainConfig,
    /// Default aap.
    pub pooling: Pooling,
    /// Number L of AAP segments; both encoders pool into L segments. Default: the window length.
    pub segments: Option<usize>,
    /// Dimension of z_p and z_b. Default 64.
    pub embedding_dim: usize,
    /// InfoNCE temperature τ (initial value when learned). Default 0.1.
    pub temperature: f64,
    /// Learn τ (as log τ, clamped to [0.01, 1]). Default true.
    pub learn_temperature: bool,
}

impl Default for EncoderConfig {
    fn default() -> Self {
        EncoderConfig {
            text: TextConfig::default(),
            route: RouteConfig::default(),
            train: TrainConfig::default(),
            pooling: Pooling::Aap,
            segments: None,
            embedding_dim: 64,
            temperature: 0.1,
            learn_temperature: true,
        }
    }
}

fn bad(field: &'static str, reason: impl Into<String>) -> EncodersError {
    EncodersError::Params { field, reason: reason.into() }
}

impl EncoderConfig {
    /// Reads a TOML (`.toml`) or JSON config; absent fields keep their defaults.
    pub fn read(path: &Path) -> Result<Self, EncodersError> {
        crate::artifact::read_config_file(path).map_err(|reason| EncodersError::Config { path: path.into(), reason })
    }

    pub fn segments(&self) -> usize {
        self.segments.unwrap_or(self.route.window)
    }

    pub fn check(&self) -> Result<(), EncodersError> {
        let (t, r, o) = (&self.text, &self.route, &self.train);
        if t.pretrained.is_none() {
            if t.d_model == 0 || t.heads == 0 || t.d_model % t.heads != 0 {
                return Err(bad("text.d_model", format!("{} must be a positive multiple of text.heads ({})", t.d_model, t.heads)));
            }
            if t.layers == 0 || t.ff == 0 {
                return Err(bad("text.layers", "layers and ff must be positive"));
            }
            if t.vocab_size < 50 {
                return Err(bad("text.vocab_size", "at least 50 (the alphabet and special tokens)"));
            }
        } else if t.tokenizer.is_some() {
            return Err(bad("text.tokenizer", "a pretrained backbone uses the tokenizer.json of its folder"));
        }
        if t.max_tokens < 2 {
            return Err(bad("text.max_tokens", "at least 2"));
        }
        if r.window == 0 || r.stride == 0 || r.eval_stride == 0 {
            return Err(bad("route.window", "window, stride and eval_stride must be positive"));
        }
        if r.inputs.is_empty() {
            return Err(bad("route.inputs", "name at least one of state, action, image"));
        }
        if r.d_model == 0 || r.heads == 0 || r.d_model % r.heads != 0 || r.layers == 0 || r.ff == 0 {
            return Err(bad(
                "route.d_model",
                format!("{} must be a positive multiple of route.heads ({}); layers and ff positive", r.d_model, r.heads),
            ));
        }
        if r.image_size[0] < 8 || r.image_size[1] < 8 {
            return Err(bad("route.image_size", "at least 8 x 8 pixels"));
        }
        if self.segments() == 0 {
            return Err(bad("segments", "must be positive"));
        }
        if self.embedding_dim == 0 {
            return Err(bad("embedding_dim", "must be positive"));
        }
        if !(0.01..=1.0).contains(&self.temperature) {
            return Err(bad("temperature", format!("{} is outside [0.01, 1]", self.temperature)));
        }
        if !(o.lr > 0.0 && o.lr.is_finite()) {
            return Err(bad("train.lr", "must be positive"));
        }
        if !(o.weight_decay >= 0.0) || !(0.0..1.0).contains(&o.beta1) || !(0.0..1.0).contains(&o.beta2) || !(o.eps > 0.0) {
            return Err(bad("train.weight_decay", "weight_decay >= 0, beta1 and beta2 in [0, 1), eps > 0"));
        }
        if o.batch_size == 0 || o.epochs == 0 {
            return Err(bad("train.batch_size", "batch_size and epochs must be positive"));
        }
        if !(0.0..=1.0).contains(&o.min_lr_ratio) {
            return Err(bad("train.min_lr_ratio", "in [0, 1]"));
        }
        if !(o.grad_clip >= 0.0) {
            return Err(bad("train.grad_clip", "0 (off) or positive"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_check_and_bad_values_name_their_field() {
        EncoderConfig::default().check().unwrap();
        let mut c = EncoderConfig::default();
        c.route.d_model = 30;
        assert!(c.check().unwrap_err().to_string().contains("route.d_model"));
        let mut c = EncoderConfig::default();
        c.temperature = 5.0;
        assert!(c.check().unwrap_err().to_string().contains("temperature"));
        assert_eq!(EncoderConfig::default().segments(), 10);
    }
}
