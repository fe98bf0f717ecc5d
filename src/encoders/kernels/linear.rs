//! Linear layers, `x · weightᵀ + bias`, as one matrix product forward and three backward.

use super::matmul::{matmul, Threads};
use super::{available, rows_per_task, slice, values};
use candle_core::{CpuStorage, CustomOp3, Layout, Shape, Tensor};
use rayon::prelude::*;

/// `x · weightᵀ + bias` of a linear layer: with `fused`, the fused kernel where
/// [`available`] (the layer has a bias); else candle-nn's `Linear`.
pub fn linear(x: &Tensor, layer: &candle_nn::Linear, fused: bool) -> candle_core::Result<Tensor> {
    match layer.bias() {
        Some(b) if fused && available(x) => x.contiguous()?.apply_op3(&layer.weight().contiguous()?, &b.contiguous()?, Dense),
        _ => candle_core::Module::forward(layer, x),
    }
}

/// y = x · weightᵀ + bias over the last dimension of x (any leading dimensions), with
/// weight (out, in) and bias (out). As one matrix product over every row, its backward is
/// three: dx = dy · weight, dweight = dyᵀ · x over all rows at once, dbias the column sums of
/// dy. candle's composed form multiplies each leading index apart for dweight and sums the
/// products and the bias gradient as strided reductions.
pub struct Dense;

impl Dense {
    fn dims(x: &Layout, w: &Layout, b: usize) -> candle_core::Result<(usize, usize, usize)> {
        let (out, d_in) = w.shape().dims2()?;
        if x.dims().last() != Some(&d_in) || b != out {
            candle_core::bail!("linear: input {:?} against weight {:?} and bias {}", x.dims(), w.dims(), b);
        }
        Ok((x.shape().elem_count() / d_in.max(1), d_in, out))
    }
}

impl CustomOp3 for Dense {
    fn name(&self) -> &'static str {
        "pdd-linear"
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
        let (x, w, b) = (slice(s1, l1, "linear input")?, slice(s2, l2, "linear weight")?, slice(s3, l3, "linear bias")?);
        let (m, d_in, out) = Self::dims(l1, l2, b.len())?;
        let mut y: Vec<f32> = Vec::with_capacity(m * out);
        for _ in 0..m {
            y.extend_from_slice(b);
        }
        // SAFETY: y is m × out, x m × d_in and w (out × d_in) read as its transpose, all
        // contiguous and alive for the call.
        unsafe {
            matmul(
                m,
                out,
                d_in,
                (y.as_mut_ptr(), out as isize, 1),
                (x.as_ptr(), d_in as isize, 1),
                (w.as_ptr(), 1, d_in as isize),
                true,
                1.0,
                Threads::Rayon,
            );
        }
        let mut dims = l1.dims().to_vec();
        *dims.last_mut().expect("linear input has a last dimension") = out;
        Ok((CpuStorage::F32(y), Shape::from(dims)))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        b: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (m, d_in, out) = Self::dims(x.layout(), w.layout(), b.elem_count())?;
        let (xv, wv, gv) = (values(x)?, values(w)?, values(grad)?);
        let (mut dx, mut dw) = (vec![0f32; m * d_in], vec![0f32; out * d_in]);
        // SAFETY: dx is m × d_in, dw out × d_in, dy m × out (read as its transpose for dw), x
        // m × d_in and w out × d_in, all contiguous vectors owned here.
        unsafe {
            matmul(
                m,
                d_in,
                out,
                (dx.as_mut_ptr(), d_in as isize, 1),
                (gv.as_ptr(), out as isize, 1),
                (wv.as_ptr(), d_in as isize, 1),
                false,
                1.0,
                Threads::Rayon,
            );
            matmul(
                out,
                d_in,
                m,
                (dw.as_mut_ptr(), d_in as isize, 1),
                (gv.as_ptr(), 1, out as isize),
                (xv.as_ptr(), d_in as isize, 1),
                false,
                1.0,
                Threads::Rayon,
            );
        }
        // Column sums of dy, in fixed row blocks summed in order (the same bytes on any
        // number of threads).
        let partials: Vec<Vec<f32>> = gv
            .par_chunks(rows_per_task(out) * out)
            .map(|c| {
                let mut s = vec![0f32; out];
                for r in c.chunks(out) {
                    s.iter_mut().zip(r).for_each(|(a, v)| *a += v);
                }
                s
            })
            .collect();
        let mut db = vec![0f32; out];
        for p in &partials {
            db.iter_mut().zip(p).for_each(|(a, v)| *a += v);
        }
        let dev = x.device();
        Ok((Some(Tensor::from_vec(dx, x.shape(), dev)?), Some(Tensor::from_vec(dw, (out, d_in), dev)?), Some(Tensor::from_vec(db, out, dev)?)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::encoders::kernels::testing::{close, var, weighted_sum};

    #[test]
    fn linear_and_its_gradients_equal_candle_nn_linear() {
        let (w, b) = (var(&[5, 8], 11, 0.5), var(&[5], 12, 0.5));
        let layer = candle_nn::Linear::new(w.as_tensor().clone(), Some(b.as_tensor().clone()));
        // A batch of sequences (the encoders) and a plain batch of rows (the heads).
        for (shape, seed) in [(vec![3usize, 7, 8], 13u64), (vec![4, 8], 14)] {
            let x = var(&shape, seed, 1.0);
            let (composed, fused) = (linear(&x, &layer, false).unwrap(), linear(&x, &layer, true).unwrap());
            assert_eq!(fused.dims()[..shape.len() - 1], shape[..shape.len() - 1]);
            close(&fused, &composed, 1e-5, "linear");
            let (gc, gf) = (weighted_sum(&composed, 15).backward().unwrap(), weighted_sum(&fused, 15).backward().unwrap());
            for (name, v) in [("x", &x), ("weight", &w), ("bias", &b)] {
                close(gf.get(v).unwrap(), gc.get(v).unwrap(), 1e-5, &format!("linear d{name} of {shape:?}"));
            }
        }
        // A transposed (non-contiguous) input is made contiguous first.
        let xt = var(&[8, 6], 16, 1.0);
        let x = xt.as_tensor().t().unwrap();
        close(&linear(&x, &layer, true).unwrap(), &linear(&x, &layer, false).unwrap(), 1e-5, "linear of a transposed input");
    }
}
