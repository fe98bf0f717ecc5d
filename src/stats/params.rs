//! Parameters of `pdd stats`: [`StatsConfig`], the definitions the statistics are computed
//! with (the pipeline's `[stats]` section, the command's flags), and [`StatsParams`], what a
//! run reads and writes. Defaults are the `Default` impls; `check()` names a bad field.

use crate::b2d::comfort::ComfortMode;
use crate::error::{ensure, ParamError};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema, clap::Args)]
#[serde(default, deny_unknown_fields)]
pub struct StatsConfig {
    /// TTC exposure thresholds (s): the share of frames with a TTC below each.
    #[arg(long, alias = "ttc-thresholds", value_delimiter = ',', default_values_t = Self::default().ttc_thresholds_s)]
    pub ttc_thresholds_s: Vec<f64>,
    /// A stop is a frame below this speed after a frame at or above it (m/s).
    #[arg(long, alias = "stop-speed", default_value_t = Self::default().stop_speed_mps)]
    pub stop_speed_mps: f64,
    /// Frames whose expert target speed is below this are left out of the speed / expert
    /// ratio (m/s).
    #[arg(long, default_value_t = Self::default().min_expert_target_mps)]
    pub min_expert_target_mps: f64,
    /// Surrounding traffic for Efficiency: vehicles within this distance of the ego (m).
    #[arg(long, alias = "traffic-radius", default_value_t = Self::default().traffic_radius_m)]
    pub traffic_radius_m: f64,
    /// Surrounding traffic slower than this on average is not compared with (m/s).
    #[arg(long, default_value_t = Self::default().min_traffic_speed_mps)]
    pub min_traffic_speed_mps: f64,
    /// Comfort as the tables' `comfort` column reports it; route_stats always holds both
    /// (`comfort_corrected`, `comfort_b2d`).
    #[arg(long, value_enum, default_value_t = Self::default().comfort_mode)]
    pub comfort_mode: ComfortMode,
}

impl Default for StatsConfig {
    fn default() -> Self {
        StatsConfig {
            ttc_thresholds_s: vec![1.5, 3.0],
            stop_speed_mps: 0.3,
            min_expert_target_mps: 0.5,
            traffic_radius_m: 50.0,
            min_traffic_speed_mps: 0.5,
            comfort_mode: ComfortMode::Corrected,
        }
    }
}

impl StatsConfig {
    pub fn check(&self) -> Result<(), ParamError> {
        let positive = |field: &str, v: f64| ensure(v.is_finite() && v > 0.0, field, || format!("must be a positive number, got {v}"));
        ensure(!self.ttc_thresholds_s.is_empty(), "ttc_thresholds_s", || "give at least one threshold".into())?;
        for &t in &self.ttc_thresholds_s {
            positive("ttc_thresholds_s", t)?;
        }
        positive("stop_speed_mps", self.stop_speed_mps)?;
        positive("min_expert_target_mps", self.min_expert_target_mps)?;
        positive("traffic_radius_m", self.traffic_radius_m)?;
        positive("min_traffic_speed_mps", self.min_traffic_speed_mps)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, clap::Args)]
#[serde(default, deny_unknown_fields)]
pub struct StatsParams {
    /// The converted dataset (`pdd convert`'s output).
    pub dataset: PathBuf,
    /// Output folder for the tables, stats.json, summary.md and plots/; written as
    /// `<out>.partial` and renamed when complete.
    #[arg(long, default_value_os_t = Self::default().out)]
    pub out: PathBuf,
    /// Replace the output folder if it exists.
    #[arg(long)]
    pub force: bool,
    /// Also write stats.json beside the dataset's manifest (`--no-dataset-stats` turns it off).
    #[arg(long = "no-dataset-stats", action = clap::ArgAction::SetFalse)]
    pub write_dataset_stats: bool,
    #[serde(flatten)]
    #[command(flatten)]
    pub config: StatsConfig,
}

impl Default for StatsParams {
    fn default() -> Self {
        StatsParams {
            dataset: PathBuf::from("pdd-dataset"),
            out: PathBuf::from("pdd-stats"),
            force: false,
            write_dataset_stats: true,
            config: StatsConfig::default(),
        }
    }
}

impl StatsParams {
    pub fn check(&self) -> Result<(), ParamError> {
        self.config.check()?;
        ensure(self.out != self.dataset, "out", || "must differ from the dataset folder".into())
    }
}

/// Column-name form of a threshold: 1.5 -> "1p5", 3 -> "3".
pub fn threshold_tag(t: f64) -> String {
    let s = format!("{t}");
    s.replace('.', "p")
}
