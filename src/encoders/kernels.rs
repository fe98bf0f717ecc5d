//! Fused CPU kernels, each with its backward pass, for the encoders' training step: layer
//! normalisation, the erf GELU, and masked multi-head self-attention read straight from the
//! packed q/k/v projection. Composed from candle's elementwise operations, each of these is
//! five to twenty passes over its tensor, each pass allocating a tensor, and as many again
//! backward; fused, each is one pass forward and one backward, split over the cores.
//!
//! The kernels compute what the composed operations compute (the same formulas, so results
//! agree to float rounding); the tests check each against the composed form and against
//! finite differences. They run on the CPU only: on another device the caller keeps the
//! composed form (`transformer.rs`, `weights::Norm`).

use candle_core::{CpuStorage, CustomOp1, CustomOp3, Layout, Shape, Tensor};
use rayon::prelude::*;

/// Gives candle's pool of elementwise threads a single thread (the caller's) unless
/// `CANDLE_NUM_THREADS` is set. That pool spins between operations beside the rayon threads of
/// the matrix products and of these kernels, and on few cores the two compete: on 2 cores the
/// encoders' training step took 437-460 ms with one elementwise thread and 653-786 ms with
/// candle's default, in one run of `cargo bench --bench encoders` (not measured on more
/// cores). Call it first thing in `main`, before any thread starts and before candle's first
/// operation (candle reads the variable once).
pub fn configure_candle_threads() {
    if std::env::var_os("CANDLE_NUM_THREADS").is_none() {
        std::env::set_var("CANDLE_NUM_THREADS", "1");
    }
}

/// Whether the fused kernels serve `x`: an f32 tensor on the CPU.
pub fn available(x: &Tensor) -> bool {
    x.device().is_cpu() && x.dtype() == candle_core::DType::F32
}

/// GELU (erf form): with `fused`, the fused kernel where [`available`]; else candle's
/// `gelu_erf`.
pub fn gelu(x: &Tensor, fused: bool) -> candle_core::Result<Tensor> {
    if fused && available(x) {
        x.contiguous()?.apply_op1(Gelu)
    } else {
        x.gelu_erf()
    }
}

/// The contiguous f32 slice of a CPU tensor's storage.
fn slice<'a>(s: &'a CpuStorage, l: &Layout, what: &str) -> candle_core::Result<&'a [f32]> {
    let data = match s {
        CpuStorage::F32(v) => v.as_slice(),
        _ => candle_core::bail!("{what}: the fused kernels take f32 tensors"),
    };
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&data[a..b]),
        None => candle_core::bail!("{what}: the fused kernels take contiguous tensors"),
    }
}

/// A CPU tensor's values as one contiguous vector.
fn values(t: &Tensor) -> candle_core::Result<Vec<f32>> {
    t.flatten_all()?.to_vec1::<f32>()
}

/// Rows handed to one rayon task: enough work to amortise the scheduling.
fn rows_per_task(width: usize) -> usize {
    (16384 / width.max(1)).max(1)
}

// ---------------------------------------------------------------------------------------
// Layer normalisation over the last dimension.

/// y = (x − mean) / sqrt(var + eps) · weight + bias, over the last dimension (the biased
/// variance, as `torch.nn.LayerNorm`).
pub struct LayerNorm {
    pub eps: f32,
}

impl LayerNorm {
    /// Mean and 1/sqrt(var + eps) of one row.
    fn stats(&self, row: &[f32]) -> (f32, f32) {
        let d = row.len() as f32;
        let mean = row.iter().sum::<f32>() / d;
        let var = row.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / d;
        (mean, 1.0 / (var + self.eps).sqrt())
    }
}

impl CustomOp3 for LayerNorm {
    fn name(&self) -> &'static str {
        "pdd-layer-norm"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (x, w, b) = (slice(s1, l1, "layer norm input")?, slice(s2, l2, "layer norm weight")?, slice(s3, l3, "layer norm bias")?);
        let d = w.len();
        if d == 0 || l1.dims().last() != Some(&d) || b.len() != d {
            candle_core::bail!("layer norm: input {:?} against weight {} and bias {}", l1.dims(), d, b.len());
        }
        let mut y = vec![0f32; x.len()];
        let chunk = rows_per_task(d) * d;
        y.par_chunks_mut(chunk).zip(x.par_chunks(chunk)).for_each(|(yc, xc)| {
            for (yr, xr) in yc.chunks_mut(d).zip(xc.chunks(d)) {
                let (mean, rstd) = self.stats(xr);
                for j in 0..d {
                    yr[j] = (xr[j] - mean) * rstd * w[j] + b[j];
                }
            }
        });
        Ok((CpuStorage::F32(y), l1.shape().clone()))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        _b: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (xv, wv, gv) = (values(x)?, values(w)?, values(grad)?);
        let d = wv.len();
        let mut dx = vec![0f32; xv.len()];
        let chunk = rows_per_task(d) * d;
        // Per task: dx of its rows, and its partial sums of dweight and dbias.
        let partials: Vec<(Vec<f32>, Vec<f32>)> = dx
            .par_chunks_mut(chunk)
            .zip(xv.par_chunks(chunk).zip(gv.par_chunks(chunk)))
            .map(|(dxc, (xc, gc))| {
                let (mut dw, mut db) = (vec![0f32; d], vec![0f32; d]);
                let mut xhat = vec![0f32; d];
                for ((dxr, xr), gr) in dxc.chunks_mut(d).zip(xc.chunks(d)).zip(gc.chunks(d)) {
                    let (mean, rstd) = self.stats(xr);
                    let (mut s1, mut s2) = (0f32, 0f32);
                    for j in 0..d {
                        xhat[j] = (xr[j] - mean) * rstd;
                        let dxhat = gr[j] * wv[j];
                        s1 += dxhat;
                        s2 += dxhat * xhat[j];
                        dw[j] += gr[j] * xhat[j];
                        db[j] += gr[j];
                    }
                    let (m1, m2) = (s1 / d as f32, s2 / d as f32);
                    for j in 0..d {
                        dxr[j] = rstd * (gr[j] * wv[j] - m1 - xhat[j] * m2);
                    }
                }
                (dw, db)
            })
            .collect();
        let (mut dw, mut db) = (vec![0f32; d], vec![0f32; d]);
        for (pw, pb) in &partials {
            for j in 0..d {
                dw[j] += pw[j];
                db[j] += pb[j];
            }
        }
        let dev = x.device();
        Ok((Some(Tensor::from_vec(dx, x.shape(), dev)?), Some(Tensor::from_vec(dw, d, dev)?), Some(Tensor::from_vec(db, d, dev)?)))
    }
}

// ---------------------------------------------------------------------------------------
// GELU (the erf form).

/// gelu(x) = x/2 · (1 + erf(x/√2)); its derivative 1/2 · (1 + erf(x/√2)) + x · φ(x).
pub struct Gelu;

fn gelu_of(x: f32) -> f32 {
    (candle_core::cpu::erf::erf_f32(x * std::f32::consts::FRAC_1_SQRT_2) + 1.0) * 0.5 * x
}

fn gelu_grad(x: f32) -> f32 {
    const INV_SQRT_2PI: f32 = 0.398_942_3;
    0.5 * (1.0 + candle_core::cpu::erf::erf_f32(x * std::f32::consts::FRAC_1_SQRT_2)) + x * INV_SQRT_2PI * (-0.5 * x * x).exp()
}

impl CustomOp1 for Gelu {
    fn name(&self) -> &'static str {
        "pdd-gelu"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let x = slice(s, l, "gelu input")?;
        let mut y = vec![0f32; x.len()];
        y.par_chunks_mut(16384).zip(x.par_chunks(16384)).for_each(|(yc, xc)| yc.iter_mut().zip(xc).for_each(|(y, &x)| *y = gelu_of(x)));
        Ok((CpuStorage::F32(y), l.shape().clone()))
    }

    fn bwd(&self, x: &Tensor, _res: &Tensor, grad: &Tensor) -> candle_core::Result<Option<Tensor>> {
        let (xv, gv) = (values(x)?, values(grad)?);
        let mut dx = vec![0f32; xv.len()];
        dx.par_chunks_mut(16384)
            .zip(xv.par_chunks(16384).zip(gv.par_chunks(16384)))
            .for_each(|(dc, (xc, gc))| dc.iter_mut().zip(xc.iter().zip(gc)).for_each(|(d, (&x, &g))| *d = g * gelu_grad(x)));
        Ok(Some(Tensor::from_vec(dx, x.shape(), x.device())?))
    }
}

// ---------------------------------------------------------------------------------------
// Masked multi-head self-attention.

/// `dst (m × n) = alpha · dst + beta · lhs (m × k) · rhs (k × n)` on strided views
/// (row stride, column stride), single-threaded (the callers split the work).
///
/// # Safety
/// Every pointer must address the whole strided view it is given; `dst` must not overlap
/// `lhs` or `rhs` and no other thread may write it.
#[allow(clippy::too_many_arguments)]
unsafe fn matmul(
    m: usize,
    n: usize,
    k: usize,
    dst: (*mut f32, isize, isize),
    lhs: (*const f32, isize, isize),
    rhs: (*const f32, isize, isize),
    accumulate: bool,
    beta: f32,
) {
    if m == 0 || n == 0 {
        return;
    }
    gemm::gemm(
        m,
        n,
        k,
        dst.0,
        dst.2,
        dst.1,
        accumulate,
        lhs.0,
        lhs.2,
        lhs.1,
        rhs.0,
        rhs.2,
        rhs.1,
        if accumulate { 1.0 } else { 0.0 },
        beta,
        false,
        false,
        false,
        gemm::Parallelism::None,
    );
}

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
                    matmul(t, n, hd, (p.as_mut_ptr(), n as isize, 1), (q, rs, 1), (k, 1, rs), false, scale);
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
                    matmul(t, hd, n, (yb[hi * hd..].as_mut_ptr(), d as isize, 1), (p.as_ptr(), n as isize, 1), (v, rs, 1), false, 1.0);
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
                    matmul(n, hd, t, (dxb[2 * d + hi * hd..].as_mut_ptr(), rs, 1), (p.as_ptr(), 1, n as isize), (g, d as isize, 1), false, 1.0);
                    matmul(t, n, hd, (ds.as_mut_ptr(), n as isize, 1), (g, d as isize, 1), (v, 1, rs), false, 1.0);
                }
                // ds = p ⊙ (dp − Σ_j dp p) · scale.
                for (dr, pr) in ds.chunks_mut(n).zip(p.chunks(n)) {
                    let dot: f32 = dr.iter().zip(pr).map(|(a, b)| a * b).sum();
                    dr.iter_mut().zip(pr).for_each(|(a, &p)| *a = p * (*a - dot) * scale);
                }
                unsafe {
                    // dq = ds k (t × hd), dk = dsᵀ q (n × hd).
                    matmul(t, hd, n, (dxb[hi * hd..].as_mut_ptr(), rs, 1), (ds.as_ptr(), n as isize, 1), (k, rs, 1), false, 1.0);
                    matmul(n, hd, t, (dxb[d + hi * hd..].as_mut_ptr(), rs, 1), (ds.as_ptr(), 1, n as isize), (q, rs, 1), false, 1.0);
                }
            }
        });
        Ok(Some(Tensor::from_vec(dx, (b, t, 3 * d), qkv.device())?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use candle_core::{Device, Var};

    fn var(shape: &[usize], seed: u64, std: f64) -> Var {
        let mut rng = Rng::stream(seed, &[]);
        let n: usize = shape.iter().product();
        let v: Vec<f32> = (0..n).map(|_| (rng.normal() * std) as f32).collect();
        Var::from_tensor(&Tensor::from_vec(v, shape, &Device::Cpu).unwrap()).unwrap()
    }

    fn close(a: &Tensor, b: &Tensor, tol: f32, what: &str) {
        let (a, b) = (values(a).unwrap(), values(b).unwrap());
        assert_eq!(a.len(), b.len(), "{what}");
        let worst = a.iter().zip(&b).map(|(x, y)| (x - y).abs() / (1.0 + y.abs())).fold(0f32, f32::max);
        assert!(worst <= tol, "{what}: fused and composed differ by {worst} (relative), tolerance {tol}");
    }

    /// A fixed random weighting of the output, so that every output element's gradient differs.
    fn weighted_sum(y: &Tensor, seed: u64) -> Tensor {
        let w = var(y.dims(), seed, 1.0);
        (y * w.as_tensor()).unwrap().sum_all().unwrap()
    }

    #[test]
    fn layer_norm_and_its_gradients_equal_the_composed_form() {
        let x = var(&[3, 5, 8], 1, 2.0);
        let (w, b) = (var(&[8], 2, 1.0), var(&[8], 3, 1.0));
        let norm = crate::encoders::weights::Norm::new(w.as_tensor().clone(), b.as_tensor().clone(), 1e-5);
        let composed = norm.forward_with(&x, false).unwrap();
        let fused = x.apply_op3(&w, &b, LayerNorm { eps: 1e-5 }).unwrap();
        close(&fused, &composed, 1e-5, "layer norm");
        let (gc, gf) = (weighted_sum(&composed, 9).backward().unwrap(), weighted_sum(&fused, 9).backward().unwrap());
        for (name, v) in [("x", &x), ("weight", &w), ("bias", &b)] {
            close(gf.get(v).unwrap(), gc.get(v).unwrap(), 1e-4, &format!("layer norm d{name}"));
        }
    }

    #[test]
    fn gelu_and_its_gradient_equal_the_composed_form() {
        let x = var(&[4, 33], 4, 2.0);
        let (composed, fused) = (x.gelu_erf().unwrap(), x.apply_op1(Gelu).unwrap());
        close(&fused, &composed, 1e-6, "gelu");
        let (gc, gf) = (weighted_sum(&composed, 5).backward().unwrap(), weighted_sum(&fused, 5).backward().unwrap());
        // candle's backward rounds 1/sqrt(2 pi) to 0.398942.
        close(gf.get(&x).unwrap(), gc.get(&x).unwrap(), 1e-5, "gelu dx");
    }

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
