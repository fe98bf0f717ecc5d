//! Group Relative Policy Optimization (Shao et al., 2024) over the residual cells: per
//! state, G sampled cells and their rewards; advantages normalised within the group,
//! A = (r - mean) / (std + ε) with the population std; the clipped policy-ratio objective
//! min(ρA, clip(ρ, 1-ε, 1+ε)A) with ρ = π_θ(a)/π_old(a); and the exact KL divergence
//! KL(π_θ || π_ref) of the categorical head to the behaviour-cloned reference, weighted per
//! state (a state without an instruction can be held nearer the reference).

use super::error::PolicyError;
use crate::rng::Rng;
use candle_core::{Tensor, D};

/// Group-normalised advantages of `rewards` laid out as consecutive groups of `group`.
pub fn group_advantages(rewards: &[f64], group: usize, eps: f64) -> Vec<f64> {
    assert!(group > 0 && rewards.len() % group == 0, "rewards come in whole groups");
    rewards
        .chunks(group)
        .flat_map(|g| {
            let m = g.iter().sum::<f64>() / group as f64;
            let sd = (g.iter().map(|r| (r - m) * (r - m)).sum::<f64>() / group as f64).sqrt();
            g.iter().map(move |r| (r - m) / (sd + eps))
        })
        .collect()
}

/// Mean clipped surrogate objective (to maximise) and the fraction of clipped ratios.
pub fn clipped_objective(logp_new: &Tensor, logp_old: &Tensor, adv: &Tensor, eps: f64) -> Result<(Tensor, f64), PolicyError> {
    let ratio = (logp_new - logp_old)?.exp()?;
    let clipped = ratio.clamp(1.0 - eps, 1.0 + eps)?;
    let obj = (&ratio * adv)?.minimum(&(&clipped * adv)?)?.mean_all()?;
    let r = ratio.to_vec1::<f32>()?;
    let frac = r.iter().filter(|x| ((**x as f64) - 1.0).abs() > eps).count() as f64 / r.len().max(1) as f64;
    Ok((obj, frac))
}

/// KL(p || q) of each row (B) of row-wise log-probabilities (B, C).
fn row_kl(logp: &Tensor, logq: &Tensor) -> Result<Tensor, PolicyError> {
    Ok((logp.exp()? * (logp - logq)?)?.sum(D::Minus1)?)
}

/// From one pass over the rows: the mean over rows of KL(p || q) (what training reports) and
/// the mean of `weights[row]` · KL(p || q) (the KL penalty with a weight per state).
pub fn weighted_kl(logp: &Tensor, logq: &Tensor, weights: &Tensor) -> Result<(Tensor, Tensor), PolicyError> {
    let rows = row_kl(logp, logq)?;
    Ok((rows.mean_all()?, (rows * weights)?.mean_all()?))
}

/// A cell drawn from `probs` (which sum to 1 up to rounding).
pub fn sample(probs: &[f32], rng: &mut Rng) -> usize {
    let u = rng.uniform() * probs.iter().map(|p| *p as f64).sum::<f64>();
    let mut acc = 0.0;
    for (i, p) in probs.iter().enumerate() {
        acc += *p as f64;
        if u < acc {
            return i;
        }
    }
    probs.len() - 1
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn advantages_match_a_hand_computation() {
        // Group 1: 1, 2, 3, 6: mean 3, population std sqrt((4+1+0+9)/4) = sqrt(3.5).
        // Group 2: equal rewards -> all zero.
        let a = group_advantages(&[1.0, 2.0, 3.0, 6.0, 0.5, 0.5, 0.5, 0.5], 4, 1e-6);
        let sd = 3.5f64.sqrt() + 1e-6;
        let want = [-2.0 / sd, -1.0 / sd, 0.0, 3.0 / sd, 0.0, 0.0, 0.0, 0.0];
        for (g, w) in a.iter().zip(want) {
            assert!((g - w).abs() < 1e-12, "{a:?}");
        }
        assert!(a[..4].iter().sum::<f64>().abs() < 1e-12);
    }

    #[test]
    fn clipped_objective_matches_a_hand_computation() {
        let dev = Device::Cpu;
        // Ratios 1.5, 0.5, 1.1, 0.9 with advantages +1, +1, -1, -2, ε = 0.2:
        // min(1.5, 1.2) = 1.2; min(0.5, 0.8) = 0.5; min(-1.1, -1.1) = -1.1; min(-1.8, -1.8) = -1.8.
        let old = Tensor::new(&[0.2f32, 0.4, 0.1, 0.5].map(|x: f32| x.ln()), &dev).unwrap();
        let new = Tensor::new(&[0.3f32, 0.2, 0.11, 0.45].map(|x: f32| x.ln()), &dev).unwrap();
        let adv = Tensor::new(&[1.0f32, 1.0, -1.0, -2.0], &dev).unwrap();
        let (obj, frac) = clipped_objective(&new, &old, &adv, 0.2).unwrap();
        let want = (1.2 + 0.5 - 1.1 - 1.8) / 4.0;
        assert!((obj.to_scalar::<f32>().unwrap() as f64 - want).abs() < 1e-5);
        assert_eq!(frac, 0.5);
    }

    #[test]
    fn kl_of_categoricals_matches_the_definition_and_has_a_gradient() {
        let dev = Device::Cpu;
        let p = [0.5f64, 0.25, 0.25];
        let q = [0.25f64, 0.5, 0.25];
        let lp = candle_core::Var::new(&p.map(|x| x.ln() as f32), &dev).unwrap();
        let lq = Tensor::new(&q.map(|x| x.ln() as f32), &dev).unwrap();
        let one = Tensor::new(&[1.0f32], &dev).unwrap();
        let kl = |a: &Tensor, b: &Tensor| weighted_kl(&a.unsqueeze(0).unwrap(), &b.unsqueeze(0).unwrap(), &one).unwrap();
        let (kl_pq, weighted_pq) = kl(lp.as_tensor(), &lq);
        let want: f64 = p.iter().zip(q).map(|(a, b)| a * (a / b).ln()).sum();
        assert!((kl_pq.to_scalar::<f32>().unwrap() as f64 - want).abs() < 1e-6);
        assert!((weighted_pq.to_scalar::<f32>().unwrap() as f64 - want).abs() < 1e-6, "a unit weight is the plain KL");
        assert!(weighted_pq.backward().unwrap().get(lp.as_tensor()).is_some());
        assert!(kl(&lq, &lq).0.to_scalar::<f32>().unwrap().abs() < 1e-7);
        // Weighted per row: rows (p, q) and (q, q) with weights 3 and 5 give 3·KL / 2.
        let rows = Tensor::stack(&[lp.as_tensor(), &lq], 0).unwrap();
        let refs = Tensor::stack(&[&lq, &lq], 0).unwrap();
        let w = Tensor::new(&[3.0f32, 5.0], &dev).unwrap();
        let (plain, weighted) = weighted_kl(&rows, &refs, &w).unwrap();
        let (plain, weighted) = (plain.to_scalar::<f32>().unwrap() as f64, weighted.to_scalar::<f32>().unwrap() as f64);
        assert!((weighted - 1.5 * want).abs() < 1e-6, "{weighted} against {}", 1.5 * want);
        assert!((plain - 0.5 * want).abs() < 1e-6, "{plain} against {}", 0.5 * want);
    }

    #[test]
    fn sampling_follows_the_probabilities() {
        let mut rng = Rng::stream(1, &[2]);
        let probs = [0.1f32, 0.0, 0.6, 0.3];
        let mut n = [0usize; 4];
        for _ in 0..20000 {
            n[sample(&probs, &mut rng)] += 1;
        }
        assert_eq!(n[1], 0);
        for (c, p) in n.iter().zip(probs) {
            assert!((*c as f64 / 20000.0 - p as f64).abs() < 0.015, "{n:?}");
        }
    }
}
