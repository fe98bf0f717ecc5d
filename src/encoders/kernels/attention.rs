//! Masked multi-head self-attention from the packed q/k/v projection: per sequence and head,
//! only its real keys are multiplied, and the attention weights are kept for backward.

use super::matmul::{matmul, Threads};
use super::{slice, values};
use candle_core::{CpuStorage, CustomOp1, Layout, Shape, Tensor};
use rayon::prelude::*;

/// softmax(q kᵀ / √d_head + key mask) v for every head, read from the fused projection
/// `qkv` (batch, t, 3·d) — q, k and v side by side, each as `heads` blocks of d/heads — and
/// written as (batch, t, d) with the heads side by side. Keys at or past a sequence's
/// length are masked out (their weight is exactly zero, as with an additive −1e9 bias);
/// queries are not, as in the composed form. The attention weights are kept for the
/// backward pass.
pub struct Attention {
    heads: usize,
    /// Real positions per sequence; None: every position.
    lengths: Option<Vec<usize>>,
    probs: std::sync::Mutex<Vec<f32>>,
}

impl Attention {
    pub fn new(heads: usize, lengths: Option<Vec<usize>>) -> Self {
        Attention { heads, lengths, probs: Default::default() }
    }

    fn keys(&self, b: usize, t: usize) -> usize {
        self.lengths.as_ref().map_or(t, |l| l[b].clamp(1, t))
    }

    fn dims(&self, l: &Layout) -> candle_core::Result<(usize, usize, usize)> {
        let (b, t, d3) = l.shape().dims3()?;
        if d3 % (3 * self.heads) != 0 || self.lengths.as_ref().is_some_and(|v| v.len() != b) {
            candle_core::bail!("attention: qkv {:?} with {} heads and {:?} lengths", l.dims(), self.heads, self.lengths.as_ref().map(Vec::len));
        }
        Ok((b, t, d3 / 3))
    }
}

impl CustomOp1 for Attention {
    fn name(&self) -> &'static str {
        "pdd-attention"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let qkv = slice(s, l, "attention qkv")?;
        let (b, t, d) = self.dims(l)?;
        let (h, hd) = (self.heads, d / self.heads);
        let scale = 1.0 / (hd as f32).sqrt();
        let mut y = vec![0f32; b * t * d];
        let mut probs = vec![0f32; b * h * t * t];
        let rs = 3 * d as isize;
        y.par_chunks_mut(t * d).zip(probs.par_chunks_mut(h * t * t)).enumerate().for_each(|(bi, (yb, pb))| {
            let n = self.keys(bi, t);
            let x = &qkv[bi * t * 3 * d..(bi + 1) * t * 3 * d];
            for hi in 0..h {
                let p = &mut pb[hi * t * t..hi * t * t + t * n];
                let (q, k, v) = (x[hi * hd..].as_ptr(), x[d + hi * hd..].as_ptr(), x[2 * d + hi * hd..].as_ptr());
                // SAFETY: q, k, v are (t × hd) views of this sequence's rows (row stride 3d);
                // p is a t × n buffer and yb's head block a (t × hd) view (row stride d),
                // both owned by this task.
                unsafe {
                    matmul(t, n, hd, (p.as_mut_ptr(), n as isize, 1), (q, rs, 1), (k, 1, rs), false, scale, Threads::One);
                }
                for row in p.chunks_mut(n) {
                    let max = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                    let mut sum = 0f32;
                    for v in row.iter_mut() {
                        *v = (*v - max).exp();
                        sum += *v;
                    }
                    let inv = 1.0 / sum;
                    row.iter_mut().for_each(|v| *v *= inv);
                }
                unsafe {
                    matmul(t, hd, n, (yb[hi * hd..].as_mut_ptr(), d as isize, 1), (p.as_ptr(), n as isize, 1), (v, rs, 1), false, 1.0, Threads::One);
                }
            }
        });
        *self.probs.lock().expect("attention weights lock") = probs;
        Ok((CpuStorage::F32(y), Shape::from((b, t, d))))
    }

    fn bwd(&self, qkv: &Tensor, _res: &Tensor, grad: &Tensor) -> candle_core::Result<Option<Tensor>> {
        let (b, t, d) = self.dims(qkv.layout())?;
        let (h, hd) = (self.heads, d / self.heads);
        let scale = 1.0 / (hd as f32).sqrt();
        let (x, dy) = (values(qkv)?, values(grad)?);
        let probs = self.probs.lock().expect("attention weights lock");
        if probs.len() != b * h * t * t {
            candle_core::bail!("attention: backward before forward");
        }
        let mut dx = vec![0f32; b * t * 3 * d];
        let rs = 3 * d as isize;
        dx.par_chunks_mut(t * 3 * d).enumerate().for_each(|(bi, dxb)| {
            let n = self.keys(bi, t);
            let xb = &x[bi * t * 3 * d..(bi + 1) * t * 3 * d];
            let dyb = &dy[bi * t * d..(bi + 1) * t * d];
            let mut ds = vec![0f32; t * n];
            for hi in 0..h {
                let p = &probs[(bi * h + hi) * t * t..(bi * h + hi) * t * t + t * n];
                let (q, k, v) = (xb[hi * hd..].as_ptr(), xb[d + hi * hd..].as_ptr(), xb[2 * d + hi * hd..].as_ptr());
                let g = dyb[hi * hd..].as_ptr();
                // SAFETY: as in the forward pass; dxb's q, k and v head blocks are disjoint
                // (t × hd) views of this task's rows, and ds is this task's t × n buffer.
                unsafe {
                    // dv = pᵀ dy (n × hd), dp = dy vᵀ (t × n).
                    matmul(
                        n,
                        hd,
                        t,
                        (dxb[2 * d + hi * hd..].as_mut_ptr(), rs, 1),
                        (p.as_ptr(), 1, n as isize),
                        (g, d as isize, 1),
                        false,
                        1.0,
                        Threads::One,
                    );
                    matmul(t, n, hd, (ds.as_mut_ptr(), n as isize, 1), (g, d as isize, 1), (v, 1, rs), false, 1.0, Threads::One);
                }
                // ds = p ⊙ (dp − Σ_j dp p) · scale.
                for (dr, pr) in ds.chunks_mut(n).zip(p.chunks(n)) {
                    let dot: f32 = dr.iter().zip(pr).map(|(a, b)| a * b).sum();
                    dr.iter_mut().zip(pr).for_each(|(a, &p)| *a = p * (*a - dot) * scale);
                }
                unsafe {
                    // dq = ds k (t × hd), dk = dsᵀ q (n × hd).
                    matmul(t, hd, n, (dxb[hi * hd..].as_mut_ptr(), rs, 1), (ds.as_ptr(), n as isize, 1), (k, rs, 1), false, 1.0, Threads::One);
                    matmul(n, hd, t, (dxb[d + hi * hd..].as_mut_ptr(), rs, 1), (ds.as_ptr(), 1, n as isize), (q, rs, 1), false, 1.0, Threads::One);
                }
            }
        });
        Ok(Some(Tensor::from_vec(dx, (b, t, 3 * d), qkv.device())?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::encoders::kernels::testing::{close, var, weighted_sum};
    use candle_core::Device;

    /// The attention composed from candle's operations, with the additive key bias.
    fn composed_attention(qkv: &Tensor, heads: usize, lengths: &[usize]) -> Tensor {
        let t = qkv.dim(1).unwrap();
        let bias = crate::encoders::transformer::key_bias(lengths, t, &Device::Cpu).unwrap();
        crate::encoders::transformer::composed_attention(qkv, heads, Some(&bias)).unwrap()
    }

    #[test]
    fn attention_and_its_gradient_equal_the_composed_form_with_padding() {
        // Three sequences of 7 positions, 7, 4 and 1 of them real; 2 heads of 4.
        let qkv = var(&[3, 7, 24], 6, 1.0);
        let lengths = [7, 4, 1];
        let composed = composed_attention(&qkv, 2, &lengths);
        let fused = qkv.apply_op1(Attention::new(2, Some(lengths.to_vec()))).unwrap();
        close(&fused, &composed, 1e-5, "attention");
        let (gc, gf) = (weighted_sum(&composed, 7).backward().unwrap(), weighted_sum(&fused, 7).backward().unwrap());
        close(gf.get(&qkv).unwrap(), gc.get(&qkv).unwrap(), 1e-4, "attention dqkv");
        // Nothing flows into the padded keys and values.
        let g = values(gf.get(&qkv).unwrap()).unwrap();
        let row = |b: usize, i: usize| &g[(b * 7 + i) * 24..(b * 7 + i + 1) * 24];
        assert!(row(1, 5)[8..].iter().all(|&v| v == 0.0) && row(2, 3)[8..].iter().all(|&v| v == 0.0));
        assert!(row(1, 2)[8..].iter().any(|&v| v != 0.0));
        // Unmasked, it is plain attention over every position.
        let open = qkv.apply_op1(Attention::new(2, None)).unwrap();
        close(&open, &composed_attention(&qkv, 2, &[7, 7, 7]), 1e-5, "attention without a mask");
    }

    #[test]
    fn attention_gradient_equals_finite_differences() {
        let qkv = var(&[2, 5, 18], 8, 1.0);
        let lengths = vec![5, 3];
        let f = |t: &Tensor| weighted_sum(&t.apply_op1(Attention::new(3, Some(lengths.clone()))).unwrap(), 10).to_scalar::<f32>().unwrap() as f64;
        let g = values(weighted_sum(&qkv.apply_op1(Attention::new(3, Some(lengths.clone()))).unwrap(), 10).backward().unwrap().get(&qkv).unwrap())
            .unwrap();
        let base = values(&qkv).unwrap();
        let eps = 1e-2f32;
        for i in (0..base.len()).step_by(7) {
            let at = |delta: f32| {
                let mut v = base.clone();
                v[i] += delta;
                f(&Tensor::from_vec(v, (2, 5, 18), &Device::Cpu).unwrap())
            };
            let fd = (at(eps) - at(-eps)) / (2.0 * eps as f64);
            assert!((fd - g[i] as f64).abs() <= 2e-3 + 1e-2 * fd.abs(), "element {i}: finite difference {fd}, kernel {}", g[i]);
        }
    }
}
