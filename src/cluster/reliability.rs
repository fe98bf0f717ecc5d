//! How much driver signal each behaviour feature carries: a one-way analysis of variance of
//! the (driver, route) rows, drivers as groups. The intraclass correlation ICC(1) is the
//! share of a single route's variance that lies between drivers; the reliability of a
//! driver's mean over its routes (ICC(k), Spearman-Brown) is the share of the variance of
//! the driver means that is not route-to-route noise. A feature without driver signal has
//! both near 0, yet after standardization it weighs as much as any other, so
//! [`weights`] scales each standardized feature by the square root of its mean's
//! reliability (the signal share of its variance) and drops those whose ICC(1) is below
//! the threshold.

use super::features::FeatureTable;
pub use crate::dataset::clusters::FeatureReliability;
use std::collections::BTreeMap;

/// The decomposition of every feature of `t` (rows keyed (driver, route)), over the rows
/// with a finite value.
pub fn reliability(t: &FeatureTable) -> Vec<FeatureReliability> {
    (0..t.names.len())
        .map(|j| {
            let mut groups: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
            for (i, k) in t.keys.iter().enumerate() {
                let v = t.values[[i, j]];
                if v.is_finite() {
                    groups.entry(k[0].as_str()).or_default().push(v);
                }
            }
            let (icc, mean_reliability, between_var, within_var) = anova(&groups.into_values().collect::<Vec<_>>());
            FeatureReliability { feature: t.names[j].clone(), icc, mean_reliability, between_var, within_var, weight: 1.0 }
        })
        .collect()
}

/// (ICC(1), ICC(k), between-group and within-group variance components) of `groups`.
pub fn anova(groups: &[Vec<f64>]) -> (Option<f64>, Option<f64>, Option<f64>, Option<f64>) {
    let groups: Vec<&Vec<f64>> = groups.iter().filter(|g| !g.is_empty()).collect();
    let a = groups.len();
    let n: usize = groups.iter().map(|g| g.len()).sum();
    if a < 2 || n <= a {
        return (None, None, None, None);
    }
    let grand = groups.iter().flat_map(|g| g.iter()).sum::<f64>() / n as f64;
    let means: Vec<f64> = groups.iter().map(|g| g.iter().sum::<f64>() / g.len() as f64).collect();
    let ssb: f64 = groups.iter().zip(&means).map(|(g, m)| g.len() as f64 * (m - grand).powi(2)).sum();
    let ssw: f64 = groups.iter().zip(&means).map(|(g, m)| g.iter().map(|v| (v - m).powi(2)).sum::<f64>()).sum();
    let (msb, msw) = (ssb / (a - 1) as f64, ssw / (n - a) as f64);
    // The mean group size, corrected for unequal sizes.
    let n0 = (n as f64 - groups.iter().map(|g| (g.len() as f64).powi(2)).sum::<f64>() / n as f64) / (a - 1) as f64;
    let between = ((msb - msw) / n0).max(0.0);
    let (icc, icc_k) =
        if msb <= 1e-300 { (0.0, 0.0) } else { (((msb - msw) / (msb + (n0 - 1.0) * msw)).clamp(0.0, 1.0), (1.0 - msw / msb).clamp(0.0, 1.0)) };
    (Some(icc), Some(icc_k), Some(between), Some(msw))
}

/// Sets each feature's weight: the square root of its mean's reliability, 0 where ICC(1) is
/// below `min_icc`, 1 where it cannot be estimated; if that drops every feature, all weigh 1.
/// Returns the warnings to report (features without driver signal).
pub fn weights(rel: &mut [FeatureReliability], min_icc: f64) -> Vec<String> {
    let mut warnings = Vec::new();
    for r in rel.iter_mut() {
        r.weight = match (r.icc, r.mean_reliability) {
            (Some(icc), _) if icc < min_icc => {
                warnings.push(format!(
                    "feature `{}` carries no driver signal (ICC {icc:.3} < {min_icc}): it varies as much between a driver's own routes as between drivers, and is left out of the clustering",
                    r.feature
                ));
                0.0
            }
            (Some(_), Some(m)) => m.sqrt(),
            _ => 1.0,
        };
    }
    if rel.iter().all(|r| r.weight == 0.0) {
        warnings.push("no feature carries driver signal: every feature is weighted 1".into());
        rel.iter_mut().for_each(|r| r.weight = 1.0);
    }
    warnings
}

/// Warnings for unweighted features that carry no driver signal (`--feature-weighting none`).
pub fn unweighted_warnings(rel: &[FeatureReliability], min_icc: f64) -> Vec<String> {
    rel.iter()
        .filter_map(|r| r.icc.filter(|&icc| icc < min_icc).map(|icc| (r, icc)))
        .map(|(r, icc)| {
            format!(
                "feature `{}` carries no driver signal (ICC {icc:.3} < {min_icc}) but weighs as much as the others (--feature-weighting none)",
                r.feature
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn noisy(seed: u64, drivers: usize, routes: usize, driver_sd: f64, route_sd: f64) -> Vec<Vec<f64>> {
        let mut rng = Rng::stream(seed, &[]);
        (0..drivers)
            .map(|_| {
                let m = driver_sd * rng.normal();
                (0..routes).map(|_| m + route_sd * rng.normal()).collect()
            })
            .collect()
    }

    #[test]
    fn constant_within_drivers_is_reliable_and_pure_noise_is_not() {
        let (icc, k, b, w) = anova(&noisy(1, 30, 10, 1.0, 0.0));
        assert!(icc.unwrap() > 0.999 && k.unwrap() > 0.999 && w.unwrap() < 1e-12 && b.unwrap() > 0.3, "{icc:?} {k:?}");
        let (icc, k, _, w) = anova(&noisy(2, 30, 10, 0.0, 1.0));
        assert!(icc.unwrap() < 0.05 && k.unwrap() < 0.4 && (w.unwrap() - 1.0).abs() < 0.15, "{icc:?} {k:?} {w:?}");
        // Equal driver and route variance: ICC(1) near 1/2, the mean of 10 routes near 10/11.
        let (icc, k, _, _) = anova(&noisy(3, 200, 10, 1.0, 1.0));
        assert!((icc.unwrap() - 0.5).abs() < 0.08 && (k.unwrap() - 10.0 / 11.0).abs() < 0.04, "{icc:?} {k:?}");
        // One route per driver: nothing to separate.
        assert_eq!(anova(&noisy(4, 10, 1, 1.0, 1.0)).0, None);
    }

    #[test]
    fn anova_by_hand() {
        // Groups {1, 3} and {5, 7}: means 2 and 6, grand mean 4; SSB = 2*4 + 2*4 = 16 (1 df),
        // SSW = 4 * 1 = 4 (2 df): MSB 16, MSW 2, n0 = 2; ICC = 14 / 18, ICC(k) = 14 / 16.
        let (icc, k, b, w) = anova(&[vec![1.0, 3.0], vec![5.0, 7.0]]);
        assert!((icc.unwrap() - 14.0 / 18.0).abs() < 1e-12 && (k.unwrap() - 14.0 / 16.0).abs() < 1e-12);
        assert!((b.unwrap() - 7.0).abs() < 1e-12 && (w.unwrap() - 2.0).abs() < 1e-12);
    }

    #[test]
    fn weights_drop_features_without_signal_and_warn() {
        let r = |f: &str, icc: f64, k: f64| FeatureReliability {
            feature: f.into(),
            icc: Some(icc),
            mean_reliability: Some(k),
            between_var: None,
            within_var: None,
            weight: 1.0,
        };
        let mut rel = vec![r("a", 0.6, 0.81), r("noise", 0.01, 0.1)];
        let w = weights(&mut rel, 0.05);
        assert_eq!((rel[0].weight, rel[1].weight), (0.9, 0.0));
        assert!(w.len() == 1 && w[0].contains("`noise`"), "{w:?}");
        let mut all_noise = vec![r("x", 0.0, 0.0)];
        weights(&mut all_noise, 0.05);
        assert_eq!(all_noise[0].weight, 1.0);
    }
}
