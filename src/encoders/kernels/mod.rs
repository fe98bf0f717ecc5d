//! Fused CPU kernels, each with its backward pass, for the encoders' training step: layer
//! normalisation and the erf GELU (`elementwise.rs`), the linear layers (`linear.rs`), and
//! masked multi-head self-attention read straight from the packed q/k/v projection
//! (`attention.rs`), over gemm's matrix products on strided views (`matmul.rs`). Composed
//! from candle's operations, each of these is several passes over its tensor forward (five to
//! twenty for the elementwise ones), each allocating a tensor, and as many again backward;
//! fused, each is one pass forward and one backward, split over the cores.
//!
//! The kernels compute what the composed operations compute (the same formulas, so results
//! agree to float rounding); the tests check each against the composed form and against
//! finite differences. They run on the CPU only: on another device the caller keeps the
//! composed form (`transformer.rs`, `weights::Norm`).

mod attention;
mod elementwise;
mod linear;
mod matmul;

pub use attention::Attention;
pub use elementwise::{gelu, Gelu, LayerNorm};
pub use linear::{linear, Dense};

use candle_core::{CpuStorage, Layout, Tensor};

/// Gives candle's pool of elementwise threads a single thread (the caller's) unless
/// `CANDLE_NUM_THREADS` is set. That pool spins between operations beside the rayon threads of
/// the matrix products and of these kernels, and on few cores the two compete: on 2 cores the
/// encoders' training step took 437-460 ms with one elementwise thread and 653-786 ms with
/// candle's default, in one run of `cargo bench --bench encoders` at 721f412, before the fused
/// linear layers (not measured since, nor on more cores). Call it first thing in `main`, before any thread starts and before candle's first
/// operation (candle reads the variable once).
pub fn configure_candle_threads() {
    if std::env::var_os("CANDLE_NUM_THREADS").is_none() {
        std::env::set_var("CANDLE_NUM_THREADS", "1");
    }
}

/// Runs `f` on one of rayon's threads and waits for it: the encoders' training step and
/// evaluation. The matrix products and these kernels split their work over rayon's pool;
/// from one of its threads their tasks go to that thread's own queue, where the others
/// steal them, instead of each operation injecting its tasks into the pool from outside and
/// blocking until they are done.
pub fn on_rayon_thread<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    rayon::scope(|_| f())
}

/// Whether the fused kernels serve `x`: an f32 tensor on the CPU.
pub fn available(x: &Tensor) -> bool {
    x.device().is_cpu() && x.dtype() == candle_core::DType::F32
}

/// The contiguous f32 slice of a CPU tensor's storage.
pub(super) fn slice<'a>(s: &'a CpuStorage, l: &Layout, what: &str) -> candle_core::Result<&'a [f32]> {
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
pub(super) fn values(t: &Tensor) -> candle_core::Result<Vec<f32>> {
    t.flatten_all()?.to_vec1::<f32>()
}

/// Elements handed to one rayon task: enough work to amortise the scheduling.
pub(super) const TASK_ELEMENTS: usize = 16384;

/// Rows of `width` handed to one rayon task.
pub(super) fn rows_per_task(width: usize) -> usize {
    (TASK_ELEMENTS / width.max(1)).max(1)
}

/// What the kernels' tests share.
#[cfg(test)]
pub(super) mod testing {
    use super::values;
    use crate::rng::Rng;
    use candle_core::{Device, Tensor, Var};

    pub fn var(shape: &[usize], seed: u64, std: f64) -> Var {
        let mut rng = Rng::stream(seed, &[]);
        let n: usize = shape.iter().product();
        let v: Vec<f32> = (0..n).map(|_| (rng.normal() * std) as f32).collect();
        Var::from_tensor(&Tensor::from_vec(v, shape, &Device::Cpu).unwrap()).unwrap()
    }

    pub fn close(a: &Tensor, b: &Tensor, tol: f32, what: &str) {
        let (a, b) = (values(a).unwrap(), values(b).unwrap());
        assert_eq!(a.len(), b.len(), "{what}");
        let worst = a.iter().zip(&b).map(|(x, y)| (x - y).abs() / (1.0 + y.abs())).fold(0f32, f32::max);
        assert!(worst <= tol, "{what}: fused and composed differ by {worst} (relative), tolerance {tol}");
    }

    /// A fixed random weighting of the output, so that every output element's gradient differs.
    pub fn weighted_sum(y: &Tensor, seed: u64) -> Tensor {
        let w = var(y.dims(), seed, 1.0);
        (y * w.as_tensor()).unwrap().sum_all().unwrap()
    }
}
