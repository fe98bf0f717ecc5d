//! Savitzky–Golay filtering with the edge handling of SciPy's `savgol_filter(mode="interp")`:
//! every output sample is the value (or derivative) at that sample of the least-squares
//! polynomial fitted to a window of `window` samples, the window centred on the sample where
//! it fits and pushed inside the signal at both ends.

/// Filter parameters. `delta` is the sample spacing used for derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SavGol {
    pub window: usize,
    pub order: usize,
    pub deriv: usize,
    pub delta: f64,
}

impl SavGol {
    /// Filters `y`. The window is `min(window, y.len())` (as Bench2Drive's comfort code
    /// does); `None` when that window cannot hold a polynomial of the order.
    pub fn apply(&self, y: &[f64]) -> Option<Vec<f64>> {
        let n = y.len();
        let w = self.window.min(n);
        if w <= self.order || self.deriv > self.order {
            return None;
        }
        let coeffs = window_coefficients(w, self.order, self.deriv, self.delta)?;
        let half = w / 2;
        let out = (0..n)
            .map(|i| {
                let start = i.saturating_sub(half).min(n - w);
                let row = &coeffs[i - start];
                row.iter().zip(&y[start..start + w]).map(|(c, v)| c * v).sum()
            })
            .collect();
        Some(out)
    }
}

/// `c[k][j]`: the weight of window sample `j` in the fitted value (or derivative) at window
/// position `k`. Positions are centred on the window for conditioning.
fn window_coefficients(w: usize, order: usize, deriv: usize, delta: f64) -> Option<Vec<Vec<f64>>> {
    let m = order + 1;
    let centre = (w as f64 - 1.0) / 2.0;
    let xs: Vec<f64> = (0..w).map(|j| j as f64 - centre).collect();
    // Normal matrix AᵀA (m×m) of the Vandermonde matrix A (w×m).
    let mut ata = vec![vec![0.0; m]; m];
    for (r, row) in ata.iter_mut().enumerate() {
        for (c, cell) in row.iter_mut().enumerate() {
            *cell = xs.iter().map(|x| x.powi((r + c) as i32)).sum();
        }
    }
    let inv = invert(ata)?;
    // Basis row at x for the requested derivative: d^deriv/dx^deriv of x^p.
    let basis = |x: f64| -> Vec<f64> {
        (0..m)
            .map(|p| {
                if p < deriv {
                    0.0
                } else {
                    let falling: f64 = (0..deriv).map(|q| (p - q) as f64).product();
                    falling * x.powi((p - deriv) as i32)
                }
            })
            .collect()
    };
    let scale = delta.powi(deriv as i32);
    let rows = xs
        .iter()
        .map(|&xk| {
            let b = basis(xk);
            // (b · inv) · Aᵀ
            let bi: Vec<f64> = (0..m).map(|c| (0..m).map(|r| b[r] * inv[r][c]).sum()).collect();
            xs.iter().map(|&xj| (0..m).map(|c| bi[c] * xj.powi(c as i32)).sum::<f64>() / scale).collect()
        })
        .collect();
    Some(rows)
}

/// Gauss–Jordan inverse with partial pivoting; `None` when singular.
fn invert(mut a: Vec<Vec<f64>>) -> Option<Vec<Vec<f64>>> {
    let n = a.len();
    let mut inv: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| f64::from(u8::from(i == j))).collect()).collect();
    for col in 0..n {
        let pivot = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col].abs() < 1e-12 {
            return None;
        }
        a.swap(col, pivot);
        inv.swap(col, pivot);
        let p = a[col][col];
        for j in 0..n {
            a[col][j] /= p;
            inv[col][j] /= p;
        }
        for i in 0..n {
            if i != col {
                let f = a[i][col];
                for j in 0..n {
                    a[i][j] -= f * a[col][j];
                    inv[i][j] -= f * inv[col][j];
                }
            }
        }
    }
    Some(inv)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMOOTH: SavGol = SavGol { window: 7, order: 2, deriv: 0, delta: 1.0 };

    #[test]
    fn quadratics_pass_through_unchanged_and_derive_exactly() {
        let dt = 0.2;
        let y: Vec<f64> = (0..15)
            .map(|i| {
                let t = i as f64 * dt;
                1.0 - 2.0 * t + 0.5 * t * t
            })
            .collect();
        let s = SMOOTH.apply(&y).unwrap();
        for (a, b) in s.iter().zip(&y) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
        let d = SavGol { deriv: 1, delta: dt, ..SMOOTH }.apply(&y).unwrap();
        for (i, v) in d.iter().enumerate() {
            let t = i as f64 * dt;
            assert!((v - (-2.0 + t)).abs() < 1e-9, "at {i}: {v}");
        }
    }

    #[test]
    fn interior_matches_the_classic_convolution_weights() {
        // The textbook 7-point quadratic smoothing weights: (-2, 3, 6, 7, 6, 3, -2) / 21.
        let y: Vec<f64> = (0..11).map(|i| ((i * 37 % 11) as f64).sin()).collect();
        let s = SMOOTH.apply(&y).unwrap();
        let w = [-2.0, 3.0, 6.0, 7.0, 6.0, 3.0, -2.0];
        for i in 3..8 {
            let expect: f64 = (0..7).map(|j| w[j] * y[i - 3 + j]).sum::<f64>() / 21.0;
            assert!((s[i] - expect).abs() < 1e-12);
        }
        // Derivative weights (-3..3) / 28.
        let d = SavGol { deriv: 1, ..SMOOTH }.apply(&y).unwrap();
        for i in 3..8 {
            let expect: f64 = (0..7).map(|j| (j as f64 - 3.0) * y[i - 3 + j]).sum::<f64>() / 28.0;
            assert!((d[i] - expect).abs() < 1e-12);
        }
    }

    #[test]
    fn short_signals_shrink_the_window_or_are_refused() {
        assert!(SMOOTH.apply(&[1.0, 2.0]).is_none());
        let s = SMOOTH.apply(&[1.0, 2.0, 4.0, 8.0]).unwrap();
        assert_eq!(s.len(), 4);
    }
}
