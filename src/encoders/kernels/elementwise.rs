//! Layer normalisation over the last dimension and the erf GELU, each one pass forward and
//! one backward.

use super::{available, rows_per_task, slice, values, TASK_ELEMENTS};
use candle_core::{CpuStorage, CustomOp1, CustomOp3, Layout, Shape, Tensor};
use rayon::prelude::*;

/// GELU (erf form): with `fused`, the fused kernel where [`available`]; else candle's
/// `gelu_erf`.
pub fn gelu(x: &Tensor, fused: bool) -> candle_core::Result<Tensor> {
    if fused && available(x) {
        x.contiguous()?.apply_op1(Gelu)
    } else {
        x.gelu_erf()
    }
}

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
        y.par_chunks_mut(TASK_ELEMENTS)
            .zip(x.par_chunks(TASK_ELEMENTS))
            .for_each(|(yc, xc)| yc.iter_mut().zip(xc).for_each(|(y, &x)| *y = gelu_of(x)));
        Ok((CpuStorage::F32(y), l.shape().clone()))
    }

    fn bwd(&self, x: &Tensor, _res: &Tensor, grad: &Tensor) -> candle_core::Result<Option<Tensor>> {
        let (xv, gv) = (values(x)?, values(grad)?);
        let mut dx = vec![0f32; xv.len()];
        dx.par_chunks_mut(TASK_ELEMENTS)
            .zip(xv.par_chunks(TASK_ELEMENTS).zip(gv.par_chunks(TASK_ELEMENTS)))
            .for_each(|(dc, (xc, gc))| dc.iter_mut().zip(xc.iter().zip(gc)).for_each(|(d, (&x, &g))| *d = g * gelu_grad(x)));
        Ok(Some(Tensor::from_vec(dx, x.shape(), x.device())?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::encoders::kernels::testing::{close, var, weighted_sum};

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
}
