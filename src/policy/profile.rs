//! How DMW and DMW-Vanilla read the user embedding ([`PolicyConfig::profile_components`],
//! [`PolicyConfig::profile_readout`]): z_p itself (the paper's); its leading principal
//! components over the training drivers, each standardised to unit spread over them; or a
//! ridge readout, the two preference features (MORL-PD-like's) that a ridge regression
//! fitted on the training drivers predicts from z_p.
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
//! and fell on seed 11's PDD (0.77 to 0.68). The readout keeps what of z_p predicts the
//! preferences, whichever directions hold it: it raised the out-of-distribution AS on both
//! PDDs measured and the in-distribution AS on one; it too is an option, off by default. The
//! sweeps are in the README.

use super::data::Preferences;
use super::error::PolicyError;
use super::params::{PolicyConfig, ProfileReadout};
use ndarray::{Array1, Array2, Axis};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The ridge penalties a preference readout chooses from, in units of the training drivers'
/// mean squared distance from their mean z_p (so that the choice does not depend on z_p's
/// scale).
const RIDGE_PENALTIES: [f64; 13] = [1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0];

/// The fitted projection: z ↦ ((z − mean) · component) / scale + offset, one value per
/// component.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProfileProjection {
    /// The training drivers' mean z_p.
    pub mean: Vec<f64>,
    /// The principal axes (unit vectors, z_p's width), largest variance first; for a
    /// preference readout, the ridge weights of each feature.
    pub components: Vec<Vec<f64>>,
    /// Each component's standard deviation over the training drivers (1 for a readout).
    pub scale: Vec<f64>,
    /// Each component's share of z_p's variance over the training drivers; for a readout,
    /// each feature's leave-one-driver-out R² (the share of its variance over the training
    /// drivers that the fit predicts for a driver it was not fitted on).
    pub explained: Vec<f64>,
    /// The drivers it was fitted on.
    pub drivers: Vec<String>,
    /// A readout's features (the preference vector's names); empty for principal components.
    #[serde(default)]
    pub predicts: Vec<String>,
    /// A readout's intercepts (the training drivers' mean of each feature); empty reads as 0.
    #[serde(default)]
    pub offset: Vec<f64>,
    /// A readout's ridge penalty, in units of the drivers' mean squared distance from their
    /// mean z_p, chosen from [`RIDGE_PENALTIES`] by the least leave-one-driver-out error.
    #[serde(default)]
    pub ridge_penalty: Option<f64>,
}

fn data_error(reason: String) -> PolicyError {
    PolicyError::Data { path: "user_embeddings.parquet".into(), reason }
}

/// The sorted training drivers that have a z_p, and their embeddings as rows; an error where
/// one is not finite or not as wide as the others.
fn training_rows(z_p: &BTreeMap<String, Vec<f64>>, prefs: &Preferences) -> Result<(Vec<String>, Array2<f64>), PolicyError> {
    let names: Vec<String> = prefs.raw.keys().filter(|d| z_p.contains_key(*d)).cloned().collect();
    let width = names.first().map_or(0, |d| z_p[d].len());
    let x = Array2::from_shape_fn((names.len(), width), |(i, j)| z_p[&names[i]].get(j).copied().unwrap_or(f64::NAN));
    if x.iter().any(|v| !v.is_finite()) || names.iter().any(|d| z_p[d].len() != width) {
        return Err(data_error("a training driver's z_p is not finite or not as wide as the others".into()));
    }
    Ok((names, x))
}

impl ProfileProjection {
    /// The projection `cfg` asks for, fitted on the embeddings of the drivers of `prefs`
    /// (the training drivers; those found in `z_p`); None where it asks for z_p itself. An
    /// error where too few drivers have an embedding: components + 1 or fewer, or under 3
    /// for a readout.
    pub fn fit(cfg: &PolicyConfig, z_p: &BTreeMap<String, Vec<f64>>, prefs: &Preferences) -> Result<Option<Self>, PolicyError> {
        match cfg.profile_readout {
            ProfileReadout::Embedding if cfg.profile_components == 0 => Ok(None),
            ProfileReadout::Embedding => Self::components(cfg.profile_components, z_p, prefs).map(Some),
            ProfileReadout::Preferences => Self::readout(z_p, prefs).map(Some),
        }
    }

    fn components(m: usize, z_p: &BTreeMap<String, Vec<f64>>, prefs: &Preferences) -> Result<Self, PolicyError> {
        let (names, x) = training_rows(z_p, prefs)?;
        let width = x.ncols();
        if names.len() <= m || width < m {
            return Err(data_error(format!(
                "profile_components = {m} needs more than {m} training drivers with a z_p at least {m} wide; found {} drivers, z_p {width} wide",
                names.len()
            )));
        }
        let (comps, proj, explained) = crate::cluster::algorithm::pca(&x, m);
        let n = names.len() as f64;
        let scale: Vec<f64> = proj.columns().into_iter().map(|c| (c.iter().map(|v| v * v).sum::<f64>() / n).sqrt().max(1e-12)).collect();
        let mean = (0..width).map(|j| x.column(j).sum() / n).collect();
        Ok(ProfileProjection {
            mean,
            components: comps.rows().into_iter().map(|r| r.to_vec()).collect(),
            scale,
            explained,
            drivers: names,
            predicts: Vec::new(),
            offset: Vec::new(),
            ridge_penalty: None,
        })
    }

    /// The ridge regression from z_p to the standardised preference vector, in its dual
    /// form: with the centred rows' Gram matrix K = V diag(e) Vᵀ, a penalty λ gives the hat
    /// matrix H = 11ᵀ/n + V diag(e / (e + λ)) Vᵀ, whose leave-one-out residuals are exactly
    /// (y − Hy) / (1 − H_ii), and the weights Xᵀ V diag(1 / (e + λ)) Vᵀ (y − ȳ).
    fn readout(z_p: &BTreeMap<String, Vec<f64>>, prefs: &Preferences) -> Result<Self, PolicyError> {
        let (names, x) = training_rows(z_p, prefs)?;
        let n = names.len();
        if n < 3 {
            return Err(data_error(format!("profile_readout = \"preferences\" needs at least 3 training drivers with a z_p; found {n}")));
        }
        let y = Array2::from_shape_fn((n, 2), |(i, c)| prefs.vector(&names[i]).map_or(f64::NAN, |v| v[c]));
        let mean = x.mean_axis(Axis(0)).unwrap_or_else(|| Array1::zeros(x.ncols()));
        let offset = y.mean_axis(Axis(0)).unwrap_or_else(|| Array1::zeros(2));
        let (xc, yc) = (&x - &mean, &y - &offset);
        let (vals, vecs) = crate::cluster::algorithm::jacobi_eigen(xc.dot(&xc.t()));
        let unit = (vals.iter().map(|e| e.max(0.0)).sum::<f64>() / n as f64).max(1e-12);
        let shrunk = |lambda: f64, f: &dyn Fn(f64, f64) -> f64| {
            let d = Array1::from_iter(vals.iter().map(|&e| f(e.max(0.0), lambda)));
            (&vecs * &d).dot(&vecs.t())
        };
        let loo = |lambda: f64| -> Array1<f64> {
            let h = shrunk(lambda, &|e, l| e / (e + l)) + 1.0 / n as f64;
            let resid = &y - &(h.dot(&yc) + &offset);
            let mut sse = Array1::zeros(2);
            for i in 0..n {
                let denom = (1.0 - h[[i, i]]).max(1e-12);
                for c in 0..2 {
                    sse[c] += (resid[[i, c]] / denom).powi(2);
                }
            }
            sse
        };
        let first = (RIDGE_PENALTIES[0], loo(RIDGE_PENALTIES[0] * unit));
        let (penalty, sse) = RIDGE_PENALTIES[1..].iter().fold(first, |best, &c| {
            let sse = loo(c * unit);
            if sse.sum() < best.1.sum() {
                (c, sse)
            } else {
                best
            }
        });
        let weights = xc.t().dot(&shrunk(penalty * unit, &|e, l| 1.0 / (e + l)).dot(&yc));
        let explained = (0..2).map(|c| 1.0 - sse[c] / yc.column(c).mapv(|v| v * v).sum().max(1e-300)).collect();
        Ok(ProfileProjection {
            mean: mean.to_vec(),
            components: weights.columns().into_iter().map(|w| w.to_vec()).collect(),
            scale: vec![1.0; 2],
            explained,
            drivers: names,
            predicts: prefs.names.to_vec(),
            offset: offset.to_vec(),
            ridge_penalty: Some(penalty),
        })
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
            .enumerate()
            .map(|(k, (c, s))| {
                z.iter().zip(&self.mean).zip(c).map(|((v, m), a)| (v - m) * a).sum::<f64>() / s + self.offset.get(k).copied().unwrap_or(0.0)
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// Preference vectors for `drivers` (their raw features given by `f`).
    fn prefs<'d>(drivers: impl IntoIterator<Item = &'d str>, f: impl Fn(&str) -> [f64; 2]) -> Preferences {
        Preferences::standardised(drivers.into_iter().map(|d| (d.to_string(), f(d))).collect())
    }

    fn all(z: &BTreeMap<String, Vec<f64>>) -> Preferences {
        prefs(z.keys().map(String::as_str), |_| [1.0, -1.0])
    }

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
        let p = ProfileProjection::fit(&cfg, &z, &all(&z)).unwrap().unwrap();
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
        let q = ProfileProjection::fit(&cfg, &z, &prefs(some, |_| [1.0, -1.0])).unwrap().unwrap();
        assert_eq!(q.drivers.len(), 8);
        assert_eq!(q.project("D11", &z["D11"]).unwrap().len(), 2);
        assert!(q.project("D11", &[0.0; 3]).unwrap_err().to_string().contains("D11"));
    }

    #[test]
    fn zero_components_read_z_p_itself_and_too_few_drivers_are_an_error() {
        let (z, _) = embeddings();
        assert_eq!(ProfileProjection::fit(&PolicyConfig { profile_components: 0, ..PolicyConfig::default() }, &z, &all(&z)).unwrap(), None);
        let cfg = PolicyConfig { profile_components: 2, ..PolicyConfig::default() };
        let err = ProfileProjection::fit(&cfg, &z, &prefs(["D00", "D01"], |_| [1.0, -1.0])).unwrap_err().to_string();
        assert!(err.contains("profile_components = 2") && err.contains("found 2 drivers"), "{err}");
    }

    #[test]
    fn the_preference_readout_predicts_drivers_it_was_not_fitted_on_and_shrinks_what_z_p_cannot_tell() {
        let (z, main) = embeddings();
        let cfg = PolicyConfig { profile_readout: ProfileReadout::Preferences, ..PolicyConfig::default() };
        let along = |d: &str| z[d].iter().zip(main).map(|(a, b)| a * b).sum::<f64>();
        // Planted: the speed preference rises along the main direction, the comfort one falls.
        let planted = |d: &str| [1.0 + 0.1 * along(d), -1.0 - 0.3 * along(d)];
        let fitted: Vec<&str> = z.keys().take(10).map(String::as_str).collect();
        let pr = prefs(fitted.iter().copied(), planted);
        let p = ProfileProjection::fit(&cfg, &z, &pr).unwrap().unwrap();
        assert_eq!((p.dim(), p.drivers.len(), p.predicts.as_slice()), (2, 10, &pr.names[..]));
        assert!(p.explained.iter().all(|r2| *r2 > 0.95), "leave-one-out R²: {:?}", p.explained);
        // The drivers it never saw are predicted as the training fit standardises them.
        for d in ["D10", "D11"] {
            let want = planted(d);
            let got = p.project(d, &z[d]).unwrap();
            for c in 0..2 {
                let want = (want[c] - pr.mean[c]) / pr.std[c];
                assert!((got[c] - want).abs() < 0.1, "{d} feature {c}: {} against {want}", got[c]);
            }
        }
        // Round trip through the written file.
        let back: ProfileProjection = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
        assert_eq!(back.project("D11", &z["D11"]).unwrap(), p.project("D11", &z["D11"]).unwrap());
        // Preferences unrelated to z_p: the least leave-one-out error is near the mean's, so
        // the penalty is large and every prediction sits near the drivers' mean 0.
        let mut rng = Rng::stream(9, &[]);
        let noise: BTreeMap<String, [f64; 2]> = z.keys().map(|d| (d.clone(), [rng.normal(), rng.normal()])).collect();
        let q = ProfileProjection::fit(&cfg, &z, &prefs(z.keys().map(String::as_str), |d| noise[d])).unwrap().unwrap();
        assert!(q.explained.iter().all(|r2| *r2 < 0.2), "{:?}", q.explained);
        assert!(q.ridge_penalty > p.ridge_penalty, "{:?} against the planted fit's {:?}", q.ridge_penalty, p.ridge_penalty);
        let spread = z.iter().map(|(d, v)| q.project(d, v).unwrap().iter().map(|x| x * x).sum::<f64>()).sum::<f64>() / 12.0;
        assert!(spread < 0.5, "predictions' mean square {spread} against the features' 2");
        // Too few drivers, and components asked for beside it, are errors naming the field.
        let err = ProfileProjection::fit(&cfg, &z, &prefs(["D00", "D01"], planted)).unwrap_err().to_string();
        assert!(err.contains("profile_readout") && err.contains("found 2"), "{err}");
        let both = PolicyConfig { profile_components: 1, ..cfg };
        assert!(both.check().unwrap_err().to_string().contains("profile_readout"));
    }
}
