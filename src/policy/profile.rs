//! How DMW and DMW-Vanilla read the user embedding ([`PolicyConfig::profile_components`]):
//! z_p itself (the paper's), or its leading principal components over the training drivers,
//! each standardised to unit spread over them.
//!
//! Why: z_p is 64 wide, and only the in-distribution drivers (25 on the default demo)
//! condition the residual in training. On the default demo the first two components carry
//! 91 % of z_p's variance over those drivers, and the first alone correlates 0.96 with the
//! driver's speed over the expert's target and −0.90 with its mean |acceleration|
//! (MORL-PD-like's two preference features; a ridge regression from all of z_p predicts them
//! at 0.97 and 0.93, one driver left out). Yet DMW drove each driver less like its own logs
//! than MORL-PD-like did (AS 0.65 against 0.75 in distribution): with so few drivers the
//! network also fits the embeddings' other directions. Read through the first component
//! alone, DMW's AS rose on the default demo (median 0.69 to 0.75 over three training seeds)
//! and fell on seed 11's PDD (0.77 to 0.68): so it is an option, off by default. The sweep
//! is in the README.

use super::error::PolicyError;
use super::params::PolicyConfig;
use ndarray::Array2;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The fitted projection: z ↦ ((z − mean) · component) / scale, one value per component.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProfileProjection {
    /// The training drivers' mean z_p.
    pub mean: Vec<f64>,
    /// The principal axes (unit vectors, z_p's width), largest variance first.
    pub components: Vec<Vec<f64>>,
    /// Each component's standard deviation over the training drivers.
    pub scale: Vec<f64>,
    /// Each component's share of z_p's variance over the training drivers.
    pub explained: Vec<f64>,
    /// The drivers it was fitted on.
    pub drivers: Vec<String>,
}

impl ProfileProjection {
    /// The projection `cfg` asks for, fitted on the embeddings of `drivers` (those found in
    /// `z_p`); None where it asks for z_p itself. An error where fewer drivers than
    /// components + 1 have an embedding, or z_p is narrower than the components asked for.
    pub fn fit<'d>(
        cfg: &PolicyConfig,
        z_p: &BTreeMap<String, Vec<f64>>,
        drivers: impl IntoIterator<Item = &'d str>,
    ) -> Result<Option<Self>, PolicyError> {
        let m = cfg.profile_components;
        if m == 0 {
            return Ok(None);
        }
        let mut names: Vec<String> = drivers.into_iter().filter(|d| z_p.contains_key(*d)).map(str::to_string).collect();
        names.sort();
        names.dedup();
        let width = names.first().map_or(0, |d| z_p[d].len());
        if names.len() <= m || width < m {
            return Err(PolicyError::Data {
                path: "user_embeddings.parquet".into(),
                reason: format!(
                    "profile_components = {m} needs more than {m} training drivers with a z_p at least {m} wide; found {} drivers, z_p {width} wide",
                    names.len()
                ),
            });
        }
        let x = Array2::from_shape_fn((names.len(), width), |(i, j)| z_p[&names[i]].get(j).copied().unwrap_or(f64::NAN));
        if x.iter().any(|v| !v.is_finite()) {
            return Err(PolicyError::Data {
                path: "user_embeddings.parquet".into(),
                reason: "a training driver's z_p is not finite or not as wide as the others".into(),
            });
        }
        let (comps, proj, explained) = crate::cluster::algorithm::pca(&x, m);
        let n = names.len() as f64;
        let scale: Vec<f64> = proj.columns().into_iter().map(|c| (c.iter().map(|v| v * v).sum::<f64>() / n).sqrt().max(1e-12)).collect();
        let mean = (0..width).map(|j| x.column(j).sum() / n).collect();
        Ok(Some(ProfileProjection { mean, components: comps.rows().into_iter().map(|r| r.to_vec()).collect(), scale, explained, drivers: names }))
    }

    /// The width of what it gives.
    pub fn dim(&self) -> usize {
        self.components.len()
    }

    /// `z` projected; an error naming `driver` where its width is not z_p's.
    pub fn project(&self, driver: &str, z: &[f64]) -> Result<Vec<f64>, PolicyError> {
        if z.len() != self.mean.len() {
            return Err(PolicyError::Data {
                path: "user_embeddings.parquet".into(),
                reason: format!("z_p of {driver} has {} values, the policy's projection reads {}", z.len(), self.mean.len()),
            });
        }
        Ok(self
            .components
            .iter()
            .zip(&self.scale)
            .map(|(c, s)| z.iter().zip(&self.mean).zip(c).map(|((v, m), a)| (v - m) * a).sum::<f64>() / s)
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// 12 drivers whose 8-wide embeddings vary mostly along one direction, a little along a
    /// second, and by noise.
    fn embeddings() -> (BTreeMap<String, Vec<f64>>, [f64; 8]) {
        let mut rng = Rng::stream(5, &[]);
        let main = [0.5, -0.5, 0.5, 0.0, 0.0, 0.5, 0.0, 0.0];
        let second = [0.0, 0.0, 0.0, 0.6, 0.8, 0.0, 0.0, 0.0];
        let z = (0..12)
            .map(|i| {
                let (a, b) = (3.0 * rng.normal(), rng.normal());
                (format!("D{i:02}"), (0..8).map(|j| 1.0 + a * main[j] + b * second[j] + 0.05 * rng.normal()).collect())
            })
            .collect();
        (z, main)
    }

    #[test]
    fn the_components_are_standardised_over_the_training_drivers_and_follow_their_spread() {
        let (z, main) = embeddings();
        let cfg = PolicyConfig { profile_components: 2, ..PolicyConfig::default() };
        let p = ProfileProjection::fit(&cfg, &z, z.keys().map(String::as_str)).unwrap().unwrap();
        assert_eq!(p.dim(), 2);
        assert!(p.explained[0] > 0.8 && p.explained[0] > p.explained[1], "{:?}", p.explained);
        let cos = p.components[0].iter().zip(main).map(|(a, b)| a * b).sum::<f64>().abs();
        assert!(cos > 0.99, "the first axis is the main direction: {cos}");
        let rows: Vec<Vec<f64>> = z.iter().map(|(d, v)| p.project(d, v).unwrap()).collect();
        for c in 0..2 {
            let mean = rows.iter().map(|r| r[c]).sum::<f64>() / 12.0;
            let var = rows.iter().map(|r| (r[c] - mean).powi(2)).sum::<f64>() / 12.0;
            assert!(mean.abs() < 1e-9 && (var - 1.0).abs() < 1e-9, "component {c}: mean {mean}, variance {var}");
        }
        // The first value is the drivers' position along the main direction, up to sign.
        let along: Vec<f64> = z.values().map(|v| v.iter().zip(main).map(|(a, b)| a * b).sum()).collect();
        let first: Vec<f64> = rows.iter().map(|r| r[0]).collect();
        let (ma, mf) = (along.iter().sum::<f64>() / 12.0, first.iter().sum::<f64>() / 12.0);
        let cov: f64 = along.iter().zip(&first).map(|(a, f)| (a - ma) * (f - mf)).sum();
        let r = cov / (along.iter().map(|a| (a - ma).powi(2)).sum::<f64>() * first.iter().map(|f| (f - mf).powi(2)).sum::<f64>()).sqrt();
        assert!(r.abs() > 0.99, "{r}");
        // Fitted on a subset, a driver outside it is projected all the same; a wrong width
        // is named.
        let some: Vec<&str> = z.keys().take(8).map(String::as_str).collect();
        let q = ProfileProjection::fit(&cfg, &z, some).unwrap().unwrap();
        assert_eq!(q.drivers.len(), 8);
        assert_eq!(q.project("D11", &z["D11"]).unwrap().len(), 2);
        assert!(q.project("D11", &[0.0; 3]).unwrap_err().to_string().contains("D11"));
    }

    #[test]
    fn zero_components_read_z_p_itself_and_too_few_drivers_are_an_error() {
        let (z, _) = embeddings();
        assert_eq!(
            ProfileProjection::fit(&PolicyConfig { profile_components: 0, ..PolicyConfig::default() }, &z, z.keys().map(String::as_str)).unwrap(),
            None
        );
        let cfg = PolicyConfig { profile_components: 2, ..PolicyConfig::default() };
        let err = ProfileProjection::fit(&cfg, &z, ["D00", "D01"]).unwrap_err().to_string();
        assert!(err.contains("profile_components = 2") && err.contains("found 2 drivers"), "{err}");
    }
}
