//! The paper's InfoNCE objective and the retrieval metrics. For a window of driver m the
//! logits are sim(z_p^j, z_b) / τ over the candidate drivers j (cosine similarity), and the
//! loss is the cross-entropy on the true driver. Retrieval ranks the candidates by the same
//! similarity: top-k accuracy is the share of windows whose driver is among the k best.

use super::error::EncodersError;
use super::transformer::l2_normalize;
use candle_core::Tensor;

/// (batch, candidates) logits.
pub fn logits(z_b: &Tensor, z_p: &Tensor, tau: &Tensor) -> Result<Tensor, EncodersError> {
    let sim = l2_normalize(z_b)?.matmul(&l2_normalize(z_p)?.t()?)?;
    Ok(sim.broadcast_div(tau)?)
}

/// Mean InfoNCE over the batch; `labels` index the candidates.
pub fn info_nce(z_b: &Tensor, z_p: &Tensor, labels: &[u32], tau: &Tensor) -> Result<Tensor, EncodersError> {
    info_nce_of_logits(&logits(z_b, z_p, tau)?, labels)
}

/// Mean InfoNCE of already computed [`logits`].
pub fn info_nce_of_logits(lg: &Tensor, labels: &[u32]) -> Result<Tensor, EncodersError> {
    let targets = Tensor::from_vec(labels.to_vec(), labels.len(), lg.device())?;
    Ok(candle_nn::loss::cross_entropy(lg, &targets)?)
}

/// Share of rows whose label is among the `k` largest logits (ties count against).
pub fn top_k(logits: &[Vec<f32>], labels: &[u32], k: usize) -> f64 {
    if labels.is_empty() {
        return f64::NAN;
    }
    let hits = logits
        .iter()
        .zip(labels)
        .filter(|(row, &y)| {
            let own = row[y as usize];
            let better = row.iter().enumerate().filter(|&(j, &v)| j != y as usize && v >= own).count();
            better < k
        })
        .count();
    hits as f64 / labels.len() as f64
}

/// The chance level of top-k among `n` candidates.
pub fn chance(k: usize, n: usize) -> f64 {
    if n == 0 {
        f64::NAN
    } else {
        k.min(n) as f64 / n as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn info_nce_matches_a_hand_computation() {
        let dev = Device::Cpu;
        // Two windows, three drivers; embeddings chosen so that cosines are easy to read.
        let z_b = Tensor::new(&[[1f32, 0.0], [0.0, 2.0]], &dev).unwrap();
        let z_p = Tensor::new(&[[3f32, 0.0], [0.0, 1.0], [1.0, 1.0]], &dev).unwrap();
        let tau = Tensor::new(&[0.5f32], &dev).unwrap();
        let loss = info_nce(&z_b, &z_p, &[0, 2], &tau).unwrap().to_scalar::<f32>().unwrap() as f64;
        // cos: window 0 -> [1, 0, 1/sqrt 2], window 1 -> [0, 1, 1/sqrt 2]; divided by 0.5.
        let s = 1.0 / 2f64.sqrt();
        let l0 = -(2.0f64).ln_exp_ratio(&[2.0, 0.0, 2.0 * s]);
        let l1 = -(2.0 * s).ln_exp_ratio(&[0.0, 2.0, 2.0 * s]);
        assert!((loss - (l0 + l1) / 2.0).abs() < 1e-5, "{loss} vs {}", (l0 + l1) / 2.0);
    }

    trait LnExpRatio {
        fn ln_exp_ratio(self, all: &[f64]) -> f64;
    }
    impl LnExpRatio for f64 {
        /// ln(exp(self) / sum exp(all)).
        fn ln_exp_ratio(self, all: &[f64]) -> f64 {
            self - all.iter().map(|v| v.exp()).sum::<f64>().ln()
        }
    }

    #[test]
    fn top_k_counts_rank_and_chance_is_k_over_n() {
        let logits = vec![vec![0.9f32, 0.1, 0.5], vec![0.2, 0.3, 0.25], vec![0.5, 0.5, 0.0]];
        assert_eq!(top_k(&logits, &[0, 0, 1], 1), 1.0 / 3.0);
        assert_eq!(top_k(&logits, &[0, 0, 1], 2), 2.0 / 3.0);
        assert_eq!(top_k(&logits, &[0, 0, 1], 3), 1.0);
        assert_eq!(chance(5, 25), 0.2);
        assert_eq!(chance(5, 3), 1.0);
    }
}
