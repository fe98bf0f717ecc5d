//! The policy network (candle). The base ("motion") part sees the standardised ego state
//! and target point, optionally CNN features of the frame's thumbnail; its motion head
//! predicts the base target speed (standardised with the expert's mean and std on the
//! training frames), and the base steer is geometric (pure pursuit towards the route target
//! point, [`super::residual::pursuit_steer`]). The residual decoder sees the base part's hidden features and the conditioning
//! vector (user embedding, instruction embedding, style label or preference vector, by
//! variant) and gives logits over the 49 residual cells. Weights are named `base.*` and
//! `residual.*`; GRPO trains only `residual.*`.

use super::error::PolicyError;
use super::residual::CELLS;
use crate::encoders::model::{ImageCnn, CNN_FEATURES};
use crate::encoders::weights::Weights;
use candle_core::{Device, Tensor, D};
use candle_nn::{Linear, Module};

pub struct PolicyNet {
    pub weights: Weights,
    cnn: Option<ImageCnn>,
    trunk1: Linear,
    trunk2: Linear,
    motion: Linear,
    pub residual: ResidualHead,
    pub cond_dim: usize,
}

/// The residual decoder: an MLP over [hidden, conditioning].
pub struct ResidualHead {
    l1: Linear,
    l2: Linear,
}

impl ResidualHead {
    pub fn forward(&self, h: &Tensor, cond: &Tensor) -> Result<Tensor, PolicyError> {
        let x = if cond.dim(1)? == 0 { h.clone() } else { Tensor::cat(&[h, cond], 1)? };
        Ok(self.l2.forward(&self.l1.forward(&x)?.relu()?)?)
    }

    /// A frozen copy (the behaviour-cloned reference of GRPO's KL term).
    pub fn frozen_copy(&self) -> Result<ResidualHead, PolicyError> {
        let copy = |l: &Linear| -> Result<Linear, PolicyError> {
            Ok(Linear::new(l.weight().copy()?.detach(), l.bias().map(|b| b.copy().map(|b| b.detach())).transpose()?))
        };
        Ok(ResidualHead { l1: copy(&self.l1)?, l2: copy(&self.l2)? })
    }
}

/// Inputs of a batch.
pub struct Obs {
    /// (B, N_STATE) standardised.
    pub state: Tensor,
    /// (B, 3, h, w) in [0, 1] with the image input.
    pub images: Option<Tensor>,
    /// (B, cond_dim).
    pub cond: Tensor,
}

impl PolicyNet {
    pub fn new(n_state: usize, image: bool, hidden: usize, cond_dim: usize, seed: u64, device: &Device) -> Result<Self, PolicyError> {
        let mut w = Weights::new(seed, device.clone());
        let cnn = if image { Some(ImageCnn::new(&mut w, "base.cnn")?) } else { None };
        let d_in = n_state + if image { CNN_FEATURES } else { 0 };
        let trunk1 = w.linear("base.trunk1", d_in, hidden)?;
        let trunk2 = w.linear("base.trunk2", hidden, hidden)?;
        let motion = w.linear("base.motion", hidden, 2)?;
        let l1 = w.linear("residual.l1", hidden + cond_dim, hidden)?;
        // The last layer starts at zero: the untrained decoder is uniform over the cells.
        let l2w = w.constant("residual.l2.weight", &[CELLS, hidden], 0.0)?;
        let l2b = w.constant("residual.l2.bias", &[CELLS], 0.0)?;
        Ok(PolicyNet { weights: w, cnn, trunk1, trunk2, motion, residual: ResidualHead { l1, l2: Linear::new(l2w, Some(l2b)) }, cond_dim })
    }

    pub fn has_image(&self) -> bool {
        self.cnn.is_some()
    }

    /// Hidden features of the base part, (B, hidden).
    pub fn hidden(&self, obs: &Obs) -> Result<Tensor, PolicyError> {
        let x = match (&self.cnn, &obs.images) {
            (Some(cnn), Some(img)) => Tensor::cat(&[&obs.state, &cnn.forward(img)?], 1)?,
            _ => obs.state.clone(),
        };
        Ok(self.trunk2.forward(&self.trunk1.forward(&x)?.relu()?)?.relu()?)
    }

    /// (B, 2): the standardised target speed and the correction added to the pure-pursuit
    /// steer.
    pub fn motion(&self, h: &Tensor) -> Result<Tensor, PolicyError> {
        Ok(self.motion.forward(h)?)
    }

    /// Residual logits (B, 49).
    pub fn residual_logits(&self, h: &Tensor, cond: &Tensor) -> Result<Tensor, PolicyError> {
        self.residual.forward(h, cond)
    }
}

/// Log-softmax over the last dimension.
/// The image input of `n` RGB thumbnails of `size` ([width, height], u8, row-major, one after
/// another) as the network reads it: (n, 3, height, width), scaled to [0, 1]. Training and the
/// simulator both build it here.
pub fn image_tensor(pixels: impl Iterator<Item = u8>, n: usize, size: [usize; 2], device: &Device) -> Result<Tensor, PolicyError> {
    let [w, h] = size;
    let v: Vec<f32> = pixels.map(|b| b as f32 / 255.0).collect();
    Ok(Tensor::from_vec(v, (n, h, w, 3), device)?.permute((0, 3, 1, 2))?.contiguous()?)
}

pub fn log_softmax(x: &Tensor) -> Result<Tensor, PolicyError> {
    Ok(candle_nn::ops::log_softmax(x, D::Minus1)?)
}
