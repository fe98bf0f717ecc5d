//! Parameters of `pdd cluster`: [`ClusterConfig`], the features and the k-means settings
//! (the pipeline's `[cluster]` section, the command's flags), and [`ClusterParams`], what a
//! run reads and writes. `check()` validates the config; [`ClusterConfig::ks`] the k values
//! it leaves to try for a number of drivers.

use crate::error::{ensure, ParamError};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The default behaviour features: speed relative to the expert target, acceleration and
/// braking aggressiveness (p95 and p5 of longitudinal acceleration), time headway, TTC
/// exposure, steering activity. Any column of the statistics tables can be named
/// (`schema/README.md`), e.g. `lane_changes_per_route`.
pub const DEFAULT_FEATURES: [&str; 6] =
    ["speed_over_expert_ratio", "accel_lon_p95_mps2", "accel_lon_p5_mps2", "headway_mean_s", "ttc_under_3s_frac", "abs_steer_p95"];

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema, clap::Args)]
#[serde(default, deny_unknown_fields)]
pub struct ClusterConfig {
    /// A fixed number of clusters; unset, k is chosen by silhouette in `k_min..=k_max`.
    #[arg(long)]
    #[schemars(example = 3)]
    pub k: Option<usize>,
    /// The smallest k the silhouette choice tries.
    #[arg(long, default_value_t = Self::default().k_min)]
    pub k_min: usize,
    /// The largest k the silhouette choice tries.
    #[arg(long, default_value_t = Self::default().k_max)]
    pub k_max: usize,
    /// k-means restarts (k-means++ seeding); the lowest inertia is kept.
    #[arg(long, default_value_t = Self::default().restarts)]
    pub restarts: usize,
    /// k-means iterations at most.
    #[arg(long, default_value_t = Self::default().max_iterations)]
    pub max_iterations: u64,
    /// k-means convergence tolerance.
    #[arg(long, default_value_t = Self::default().tolerance)]
    pub tolerance: f64,
    /// Seed of the k-means++ seeding.
    #[arg(long, default_value_t = Self::default().seed)]
    pub seed: u64,
    /// Behaviour features: columns of the statistics tables (`schema/README.md`;
    /// comma-separated on the command line).
    #[arg(long, value_delimiter = ',', default_values_t = Self::default().features)]
    pub features: Vec<String>,
    /// Standardize each route's features against how the in-distribution drivers drive that
    /// route before averaging them per driver (`--no-route-normalization` turns it off).
    #[arg(long = "no-route-normalization", action = clap::ArgAction::SetFalse)]
    pub route_normalization: bool,
    /// Other k values also fitted and reported beside the chosen one (the Alignment Score is
    /// given at each; comma-separated; those the drivers do not allow are skipped).
    #[arg(long, value_delimiter = ',', default_values_t = Self::default().also_k)]
    pub also_k: Vec<usize>,
    /// How the standardized features weigh in the clustering: `reliability` (each by the
    /// square root of its driver means' reliability; those with ICC(1) under `min_icc` left
    /// out) or `none` (all equal).
    #[arg(long, value_enum, default_value_t = Self::default().feature_weighting)]
    pub feature_weighting: FeatureWeighting,
    /// A feature whose ICC(1), the share of one route's variance that lies between drivers,
    /// is below this carries no driver signal: it is named in a warning (and left out under
    /// `reliability` weighting).
    #[arg(long, default_value_t = Self::default().min_icc)]
    pub min_icc: f64,
    /// Bootstrap resamples of each driver's training routes for the stability of each k
    /// (mean adjusted Rand index against the clustering of all routes); 0 turns it off.
    #[arg(long, default_value_t = Self::default().bootstrap)]
    pub bootstrap: usize,
}

/// How the behaviour features are weighted after standardization.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FeatureWeighting {
    /// By the driver signal each feature carries (`clusters.json`'s `feature_reliability`).
    #[default]
    Reliability,
    /// Every standardized feature weighs 1.
    None,
}

impl Default for ClusterConfig {
    fn default() -> Self {
        ClusterConfig {
            k: None,
            k_min: 2,
            k_max: 6,
            restarts: 10,
            max_iterations: 300,
            tolerance: 1e-6,
            seed: 7,
            features: DEFAULT_FEATURES.iter().map(|s| s.to_string()).collect(),
            route_normalization: true,
            also_k: vec![3],
            feature_weighting: FeatureWeighting::Reliability,
            min_icc: 0.05,
            bootstrap: 20,
        }
    }
}

impl ClusterConfig {
    pub fn check(&self) -> Result<(), ParamError> {
        ensure(!self.features.is_empty(), "features", || "name at least one feature".into())?;
        ensure(self.restarts > 0, "restarts", || format!("must be at least 1, got {:?}", self.restarts))?;
        ensure((0.0..1.0).contains(&self.min_icc), "min_icc", || format!("must be in [0, 1), got {}", self.min_icc))?;
        ensure(self.tolerance.is_finite() && self.tolerance > 0.0, "tolerance", || format!("must be positive, got {}", self.tolerance))
    }

    /// The k values to try for `n_drivers` drivers.
    pub fn ks(&self, n_drivers: usize) -> Result<Vec<usize>, ParamError> {
        match self.k {
            Some(k) if k >= 1 && k <= n_drivers => Ok(vec![k]),
            Some(k) => Err(ParamError::new("k", format!("{k} clusters for {n_drivers} drivers"))),
            None => {
                // The silhouette needs 2 <= k <= n - 1.
                let hi = self.k_max.min(n_drivers.saturating_sub(1));
                if self.k_min < 2 || self.k_min > hi {
                    return Err(ParamError::new(
                        "k_range",
                        format!("{}..{} is empty for {n_drivers} drivers (silhouette needs 2 <= k < drivers)", self.k_min, self.k_max),
                    ));
                }
                Ok((self.k_min..=hi).collect())
            }
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, clap::Args)]
#[serde(default, deny_unknown_fields)]
pub struct ClusterParams {
    /// A converted dataset.
    pub dataset: PathBuf,
    /// `splits.json` of `pdd split`: features come from the training routes only.
    #[arg(long, default_value_os_t = Self::default().splits)]
    pub splits: PathBuf,
    /// Output folder (clusters.json, pca.svg, artifact.json).
    #[arg(long, default_value_os_t = Self::default().out)]
    pub out: PathBuf,
    /// Replace the output folder if it exists.
    #[arg(long)]
    pub force: bool,
    #[serde(flatten)]
    #[command(flatten)]
    pub config: ClusterConfig,
}

impl Default for ClusterParams {
    fn default() -> Self {
        ClusterParams {
            dataset: PathBuf::from("pdd-dataset"),
            splits: PathBuf::from("splits.json"),
            out: PathBuf::from("pdd-clusters"),
            force: false,
            config: ClusterConfig::default(),
        }
    }
}
