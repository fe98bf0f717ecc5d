//! Parameters of `pdd stats` (serde, with the defaults documented), checked before a run.

use super::error::StatsError;
use crate::b2d::comfort::ComfortMode;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StatsParams {
    /// The converted dataset (`pdd convert`'s output).
    pub dataset: PathBuf,
    /// Output folder; written as `<out>.partial` and renamed when complete.
    pub out: PathBuf,
    /// Replace an existing output folder.
    pub force: bool,
    /// TTC exposure thresholds (s): the share of frames with ttc_s below each. Default 1.5 and 3.
    pub ttc_thresholds_s: Vec<f64>,
    /// A stop is a frame below this speed after a frame at or above it (m/s). Default 0.3.
    pub stop_speed_mps: f64,
    /// Frames whose expert target speed is below this are left out of the speed / expert
    /// ratio (m/s). Default 0.5.
    pub min_expert_target_mps: f64,
    /// Surrounding traffic for Efficiency: vehicles within this distance of the ego (m). Default 50.
    pub traffic_radius_m: f64,
    /// Surrounding traffic slower than this on average is not compared with (m/s). Default 0.5.
    pub min_traffic_speed_mps: f64,
    /// Comfort mode of the tables' `comfort` column (the other mode goes to `comfort_alt`).
    /// Default `corrected`.
    pub comfort_mode: ComfortMode,
    /// Also write stats.json beside the dataset's manifest. Default true.
    pub write_dataset_stats: bool,
}

impl Default for StatsParams {
    fn default() -> Self {
        StatsParams {
            dataset: PathBuf::from("pdd-dataset"),
            out: PathBuf::from("pdd-stats"),
            force: false,
            ttc_thresholds_s: vec![1.5, 3.0],
            stop_speed_mps: 0.3,
            min_expert_target_mps: 0.5,
            traffic_radius_m: 50.0,
            min_traffic_speed_mps: 0.5,
            comfort_mode: ComfortMode::Corrected,
            write_dataset_stats: true,
        }
    }
}

impl StatsParams {
    pub fn validate(&self) -> Result<(), StatsError> {
        let positive = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(StatsError::Params { field, reason: format!("must be a positive number, got {v}") })
            }
        };
        if self.ttc_thresholds_s.is_empty() {
            return Err(StatsError::Params { field: "ttc_thresholds_s", reason: "give at least one threshold".into() });
        }
        for &t in &self.ttc_thresholds_s {
            positive("ttc_thresholds_s", t)?;
        }
        positive("stop_speed_mps", self.stop_speed_mps)?;
        positive("min_expert_target_mps", self.min_expert_target_mps)?;
        positive("traffic_radius_m", self.traffic_radius_m)?;
        positive("min_traffic_speed_mps", self.min_traffic_speed_mps)?;
        if self.out == self.dataset {
            return Err(StatsError::Params { field: "out", reason: "must differ from the dataset folder".into() });
        }
        Ok(())
    }
}

/// Column-name form of a threshold: 1.5 -> "1p5", 3 -> "3".
pub fn threshold_tag(t: f64) -> String {
    let s = format!("{t}");
    s.replace('.', "p")
}
