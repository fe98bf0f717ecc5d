//! Matrix products on strided views through gemm: what the kernels multiply with, without
//! copying a permuted or transposed operand first.

/// Who computes a product.
#[derive(Clone, Copy)]
pub(super) enum Threads {
    /// The calling thread alone (the caller splits the work).
    One,
    /// Split over rayon's threads by gemm, as candle's own matrix products are.
    Rayon,
}

/// `dst (m × n) = alpha · dst + beta · lhs (m × k) · rhs (k × n)` on strided views
/// (pointer, row stride, column stride); alpha is 1 when `accumulate`, else dst is not read.
///
/// # Safety
/// Every pointer must address the whole strided view it is given; `dst` must not overlap
/// `lhs` or `rhs` and no other thread may write it.
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn matmul(
    m: usize,
    n: usize,
    k: usize,
    dst: (*mut f32, isize, isize),
    lhs: (*const f32, isize, isize),
    rhs: (*const f32, isize, isize),
    accumulate: bool,
    beta: f32,
    threads: Threads,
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
        match threads {
            Threads::One => gemm::Parallelism::None,
            Threads::Rayon => gemm::Parallelism::Rayon(rayon::current_num_threads()),
        },
    );
}
