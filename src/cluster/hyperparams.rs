//! Parameters of `pdd cluster` (serde, defaults documented) and their checked form.

use super::errors::ClusterError;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The default behaviour features: speed relative to the expert target, acceleration and
/// braking aggressiveness (p95 and p5 of longitudinal acceleration), time headway, TTC
/// exposure, steering activity. Any column of the statistics tables can be named
/// (`schema/README.md`), e.g. `lane_changes_per_route`.
pub const DEFAULT_FEATURES: [&str; 6] =
    ["speed_over_expert_ratio", "accel_lon_p95_mps2", "accel_lon_p5_mps2", "headway_mean_s", "ttc_under_3s_frac", "abs_steer_p95"];

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClusterParams {
    pub dataset: PathBuf,
    /// `splits.json` of `pdd split`: features come from the training routes only.
    pub splits: PathBuf,
    pub out: PathBuf,
    /// A fixed number of clusters; without it k is chosen by silhouette in `k_min..=k_max`.
    pub k: Option<usize>,
    /// Default 2.
    pub k_min: usize,
    /// Default 6.
    pub k_max: usize,
    /// k-means restarts (k-means++ seeding), the best inertia kept. Default 10.
    pub restarts: usize,
    /// Default 300.
    pub max_iterations: u64,
    /// Default 1e-6.
    pub tolerance: f64,
    /// Default 7.
    pub seed: u64,
    pub features: Vec<String>,
    /// Standardize each route's features against how the in-distribution drivers drive that
    /// route before averaging them per driver. Default true.
    pub route_normalization: bool,
    pub force: bool,
}

impl Default for ClusterParams {
    fn default() -> Self {
        ClusterParams {
            dataset: PathBuf::from("pdd-dataset"),
            splits: PathBuf::from("splits.json"),
            out: PathBuf::from("pdd-clusters"),
            k: None,
            k_min: 2,
            k_max: 6,
            restarts: 10,
            max_iterations: 300,
            tolerance: 1e-6,
            seed: 7,
            features: DEFAULT_FEATURES.iter().map(|s| s.to_string()).collect(),
            route_normalization: true,
            force: false,
        }
    }
}

/// Checked parameters: the k values to try.
#[derive(Debug, Clone)]
pub struct CheckedParams {
    pub p: ClusterParams,
    pub ks: Vec<usize>,
}

impl ClusterParams {
    /// Checks the parameters against the number of drivers.
    pub fn check(self, n_drivers: usize) -> Result<CheckedParams, ClusterError> {
        let err = |field, reason: String| Err(ClusterError::Params { field, reason });
        if self.features.is_empty() {
            return err("features", "name at least one feature".into());
        }
        if self.restarts == 0 {
            return err("restarts", "must be at least 1".into());
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return err("tolerance", format!("must be positive, got {}", self.tolerance));
        }
        let ks: Vec<usize> = match self.k {
            Some(k) if k >= 1 && k <= n_drivers => vec![k],
            Some(k) => return err("k", format!("{k} clusters for {n_drivers} drivers")),
            None => {
                // The silhouette needs 2 <= k <= n - 1.
                let hi = self.k_max.min(n_drivers.saturating_sub(1));
                if self.k_min < 2 || self.k_min > hi {
                    return err(
                        "k_range",
                        format!("{}..{} is empty for {n_drivers} drivers (silhouette needs 2 <= k < drivers)", self.k_min, self.k_max),
                    );
                }
                (self.k_min..=hi).collect()
            }
        };
        Ok(CheckedParams { p: self, ks })
    }
}
