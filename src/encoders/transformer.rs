//! A small pre-LayerNorm Transformer encoder (multi-head self-attention with an optional
//! key-padding mask, GELU feed-forward), shared by the scratch profile encoder and the
//! route processor. On the CPU, attention, the linear layers, layer normalisation and GELU
//! run as the fused kernels of `kernels/`; elsewhere as candle's composed operations.

use super::error::EncodersError;
use super::kernels;
use super::weights::Norm;
use super::weights::Weights;
use candle_core::{Module, Tensor, D};
use candle_nn::Linear;

struct Block {
    ln1: Norm,
    qkv: Linear,
    out: Linear,
    ln2: Norm,
    ff1: Linear,
    ff2: Linear,
    heads: usize,
}

pub struct Encoder {
    blocks: Vec<Block>,
    ln_final: Norm,
}

impl Encoder {
    pub fn new(w: &mut Weights, prefix: &str, d: usize, layers: usize, heads: usize, ff: usize) -> Result<Self, EncodersError> {
        let mut blocks = Vec::new();
        for l in 0..layers {
            let p = format!("{prefix}.layer{l}");
            blocks.push(Block {
                ln1: w.layer_norm(&format!("{p}.ln1"), d, 1e-5)?,
                qkv: w.linear(&format!("{p}.qkv"), d, 3 * d)?,
                out: w.linear(&format!("{p}.out"), d, d)?,
                ln2: w.layer_norm(&format!("{p}.ln2"), d, 1e-5)?,
                ff1: w.linear(&format!("{p}.ff1"), d, ff)?,
                ff2: w.linear(&format!("{p}.ff2"), ff, d)?,
                heads,
            });
        }
        Ok(Encoder { blocks, ln_final: w.layer_norm(&format!("{prefix}.ln_final"), d, 1e-5)? })
    }

    /// `x`: (batch, time, d). `lengths`: the real (unpadded) positions of each sequence,
    /// whose keys alone are attended to, or None when nothing is padded. `fused`: the fused
    /// kernels where they are available, else candle's composed operations.
    pub fn forward(&self, x: &Tensor, lengths: Option<&[usize]>, fused: bool) -> Result<Tensor, EncodersError> {
        let (_, t, _) = x.dims3()?;
        let fused = fused && kernels::available(x);
        let bias = match lengths {
            Some(l) if !fused => Some(key_bias(l, t, x.device())?),
            _ => None,
        };
        let mut h = x.clone();
        for b in &self.blocks {
            let x = b.ln1.forward_with(&h, fused)?;
            let a = if fused { b.fused_attention(&x, lengths)? } else { b.attention(&x, bias.as_ref())? };
            h = (&h + a)?;
            let x = b.ln2.forward_with(&h, fused)?;
            let f = kernels::linear(&kernels::gelu(&kernels::linear(&x, &b.ff1, fused)?, fused)?, &b.ff2, fused)?;
            h = (&h + f)?;
        }
        Ok(self.ln_final.forward_with(&h, fused)?)
    }
}

impl Block {
    /// Attention in one kernel from the fused projection, the projections fused too (CPU).
    fn fused_attention(&self, x: &Tensor, lengths: Option<&[usize]>) -> Result<Tensor, EncodersError> {
        let qkv = kernels::linear(x, &self.qkv, true)?;
        let y = qkv.apply_op1(kernels::Attention::new(self.heads, lengths.map(<[usize]>::to_vec)))?;
        Ok(kernels::linear(&y, &self.out, true)?)
    }

    /// Attention composed from candle's operations; `key_bias` (batch, 1, 1, time) is 0 for
    /// real positions and a large negative number for padding.
    fn attention(&self, x: &Tensor, key_bias: Option<&Tensor>) -> Result<Tensor, EncodersError> {
        Ok(self.out.forward(&composed_attention(&self.qkv.forward(x)?, self.heads, key_bias)?)?)
    }
}

/// softmax(q kᵀ / √d_head + key_bias) v from the fused projection `qkv` (batch, t, 3·d),
/// composed from candle's operations: what [`kernels::Attention`] computes in one kernel.
pub(crate) fn composed_attention(qkv: &Tensor, heads: usize, key_bias: Option<&Tensor>) -> candle_core::Result<Tensor> {
    let (b, t, d3) = qkv.dims3()?;
    let (d, hd) = (d3 / 3, d3 / 3 / heads);
    let qkv = qkv.reshape((b, t, 3, heads, hd))?.permute((2, 0, 3, 1, 4))?;
    let (q, k, v) = (qkv.get(0)?.contiguous()?, qkv.get(1)?.contiguous()?, qkv.get(2)?.contiguous()?);
    let mut scores = (q.matmul(&k.t()?)? / (hd as f64).sqrt())?;
    if let Some(bias) = key_bias {
        scores = scores.broadcast_add(bias)?;
    }
    let att = candle_nn::ops::softmax(&scores, D::Minus1)?;
    att.matmul(&v)?.permute((0, 2, 1, 3))?.reshape((b, t, d))
}

/// The additive key mask of `lengths` real positions out of `t`: (batch, 1, 1, t).
pub fn key_bias(lengths: &[usize], t: usize, device: &candle_core::Device) -> Result<Tensor, EncodersError> {
    let mut v = Vec::with_capacity(lengths.len() * t);
    for &n in lengths {
        v.extend((0..t).map(|i| if i < n { 0f32 } else { -1e9 }));
    }
    Ok(Tensor::from_vec(v, (lengths.len(), 1, 1, t), device)?)
}

/// Row-wise L2 normalisation (for cosine similarities).
pub fn l2_normalize(x: &Tensor) -> Result<Tensor, EncodersError> {
    let n = x.sqr()?.sum_keepdim(D::Minus1)?.affine(1.0, 1e-12)?.sqrt()?;
    Ok(x.broadcast_div(&n)?)
}
