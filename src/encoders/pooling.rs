//! Pooling of a feature sequence before a projection head. Masked Adaptive Average Pooling
//! splits the real (unpadded) positions of each sequence into L contiguous segments as
//! PyTorch's `AdaptiveAvgPool1d` does over length n (segment i covers
//! floor(i n / L) .. ceil((i + 1) n / L)) and averages each; padding gets weight zero, so it
//! cannot change the result. The paper's ablation is the unmasked global mean.

use super::error::EncodersError;
use candle_core::{Device, Tensor};

/// Segment bounds of masked AAP over `n` real positions into `l` segments.
pub fn segment(i: usize, n: usize, l: usize) -> (usize, usize) {
    let start = (i * n) / l;
    let end = ((i + 1) * n).div_ceil(l);
    (start, end.max(start + 1).min(n.max(1)))
}

/// The (batch, L, T) averaging matrix of masked AAP for sequences of `lengths` real
/// positions padded to `t`.
pub fn aap_matrix(lengths: &[usize], t: usize, l: usize, device: &Device) -> Result<Tensor, EncodersError> {
    let mut w = vec![0f32; lengths.len() * l * t];
    for (b, &n) in lengths.iter().enumerate() {
        let n = n.clamp(1, t);
        for i in 0..l {
            let (s, e) = segment(i, n, l);
            let inv = 1.0 / (e - s) as f32;
            for j in s..e {
                w[(b * l + i) * t + j] = inv;
            }
        }
    }
    Ok(Tensor::from_vec(w, (lengths.len(), l, t), device)?)
}

/// Masked AAP: (batch, T, D) -> (batch, L, D).
pub fn aap(x: &Tensor, lengths: &[usize], l: usize) -> Result<Tensor, EncodersError> {
    let (_, t, _) = x.dims3()?;
    let m = aap_matrix(lengths, t, l, x.device())?;
    Ok(m.matmul(&x.contiguous()?)?)
}

/// The unmasked global mean: (batch, T, D) -> (batch, 1, D).
pub fn global_mean(x: &Tensor) -> Result<Tensor, EncodersError> {
    Ok(x.mean_keepdim(1)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_cover_every_position_like_adaptive_avg_pool() {
        for n in 1..40 {
            for l in 1..12 {
                let mut covered = vec![false; n];
                for i in 0..l {
                    let (s, e) = segment(i, n, l);
                    assert!(s < e && e <= n, "n {n} l {l} i {i}: {s}..{e}");
                    covered[s..e].iter_mut().for_each(|c| *c = true);
                }
                assert!(covered.iter().all(|&c| c));
            }
        }
        // PyTorch's AdaptiveAvgPool1d(3) over 10 positions: 0..4, 3..7, 6..10.
        assert_eq!((0..3).map(|i| segment(i, 10, 3)).collect::<Vec<_>>(), vec![(0, 4), (3, 7), (6, 10)]);
    }

    #[test]
    fn aap_ignores_padding_and_mean_does_not() {
        let dev = Device::Cpu;
        let real: Vec<f32> = (0..5 * 2).map(|i| i as f32).collect();
        let short = Tensor::from_vec(real.clone(), (1, 5, 2), &dev).unwrap();
        let mut padded_v = real.clone();
        padded_v.extend([99f32; 6]);
        let padded = Tensor::from_vec(padded_v, (1, 8, 2), &dev).unwrap();
        let a = aap(&short, &[5], 3).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let b = aap(&padded, &[5], 3).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert_eq!(a, b);
        // Segment 0 of 5 over 3: positions 0..2 -> mean of rows 0, 1.
        assert_eq!(&a[..2], &[1.0, 2.0]);
        let ma = global_mean(&short).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let mb = global_mean(&padded).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert_ne!(ma, mb);
    }
}
