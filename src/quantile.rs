//! The one definition of a quantile that pdd's statistics use: linear interpolation between
//! the two nearest ranks (polars' `QuantileMethod::Linear`, numpy's default), of plain values
//! or of (value, count) runs.

/// The `q` quantile of ascending values, interpolated linearly between the two nearest ranks
/// (polars' `QuantileMethod::Linear`, numpy's default); NaN when there are none.
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    quantile_of_runs(&sorted.iter().map(|v| (*v, 1)).collect::<Vec<_>>(), q)
}

/// [`quantile_sorted`] of values given as ascending (value, repeat count) runs, as if each
/// value were repeated: the quantiles of a column that is constant over groups of rows.
pub fn quantile_of_runs(runs: &[(f64, u64)], q: f64) -> f64 {
    let n: u64 = runs.iter().map(|r| r.1).sum();
    if n == 0 {
        return f64::NAN;
    }
    let pos = q.clamp(0.0, 1.0) * (n - 1) as f64;
    let (lo, hi) = (pos.floor() as u64, pos.ceil() as u64);
    let at = |rank: u64| {
        let mut seen = 0;
        for (v, c) in runs {
            seen += c;
            if rank < seen {
                return *v;
            }
        }
        runs.last().map_or(f64::NAN, |r| r.0)
    };
    let (a, b) = (at(lo), at(hi));
    a + (b - a) * (pos - lo as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_runs_equal_those_of_the_repeated_values() {
        let runs = [(-1.0, 3), (0.5, 1), (2.0, 4), (7.0, 2)];
        let flat: Vec<f64> = runs.iter().flat_map(|(v, c)| std::iter::repeat_n(*v, *c as usize)).collect();
        // numpy.quantile(flat, q) for these q.
        for (q, want) in [(0.0, -1.0), (0.1, -1.0), (0.35, 0.725), (0.5, 2.0), (0.9, 7.0), (0.95, 7.0), (1.0, 7.0)] {
            assert!((quantile_of_runs(&runs, q) - want).abs() < 1e-12, "q {q}");
            assert!((quantile_sorted(&flat, q) - want).abs() < 1e-12, "q {q}");
        }
        assert!(quantile_sorted(&[], 0.5).is_nan());
    }
}
