//! The paper's driving metrics (its Tables 1–3), defined once: Speed = mean speed,
//! Acceleration = mean |longitudinal acceleration|, Headway = mean distance to the front
//! vehicle while there is one, LC = lane changes per route, TT = travel time per route,
//! Efficiency and Comfort as Bench2Drive defines them. Each metric names its column in
//! `route_stats.parquet` (one route), in the scenario and driver tables (a group's value), and
//! its key in `driving_metrics.parquet` and the evaluation's tables; Comfort's columns follow
//! the comfort mode. `pdd stats`, the policy evaluation and the reports all read them here.

use crate::b2d::comfort::ComfortMode;

/// Which statistics column holds a metric.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Column {
    Fixed {
        route: &'static str,
        group: &'static str,
    },
    /// Comfort: its corrected or Bench2Drive-compatible computation.
    Comfort,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Metric {
    /// The column of `driving_metrics.parquet` and the key in the evaluation's tables.
    pub key: &'static str,
    pub label: &'static str,
    /// The label in the evaluation's wide tables.
    pub short_label: &'static str,
    pub decimals: usize,
    column: Column,
}

impl Metric {
    /// The per-route column of `route_stats.parquet`.
    pub fn route_column(&self, mode: ComfortMode) -> &'static str {
        match (self.column, mode) {
            (Column::Fixed { route, .. }, _) => route,
            (Column::Comfort, ComfortMode::Corrected) => "comfort_corrected",
            (Column::Comfort, ComfortMode::B2dCompatible) => "comfort_b2d",
        }
    }

    /// The column of a group of routes (`scenario_stats.parquet`, `driver_stats.parquet`):
    /// frame-weighted for the per-frame metrics, a mean over routes for the per-route ones.
    pub fn group_column(&self, mode: ComfortMode) -> &'static str {
        match (self.column, mode) {
            (Column::Fixed { group, .. }, _) => group,
            (Column::Comfort, ComfortMode::Corrected) => "comfort_corrected_mean",
            (Column::Comfort, ComfortMode::B2dCompatible) => "comfort_b2d_mean",
        }
    }
}

const fn fixed(
    key: &'static str,
    label: &'static str,
    short_label: &'static str,
    decimals: usize,
    route: &'static str,
    group: &'static str,
) -> Metric {
    Metric { key, label, short_label, decimals, column: Column::Fixed { route, group } }
}

/// The metrics, in the order of `driving_metrics.parquet` and the statistics summary.
pub const METRICS: [Metric; 7] = [
    fixed("speed_mps", "Speed (m/s)", "Speed (m/s)", 2, "speed_mean_mps", "speed_mean_mps"),
    fixed("acceleration_mps2", "Acceleration (m/s²)", "Accel. (m/s²)", 2, "abs_accel_lon_mean_mps2", "abs_accel_lon_mean_mps2"),
    fixed("headway_m", "Headway (m)", "Headway (m)", 1, "headway_mean_m", "headway_mean_m"),
    fixed("lane_changes", "LC", "LC", 2, "lane_changes", "lane_changes_per_route"),
    fixed("travel_time_s", "TT (s)", "TT (s)", 1, "travel_time_s", "travel_time_mean_s"),
    fixed("efficiency_pct", "Efficiency (%)", "Efficiency (%)", 1, "efficiency_pct", "efficiency_mean_pct"),
    Metric { key: "comfort", label: "Comfort", short_label: "Comfort", decimals: 3, column: Column::Comfort },
];

/// The order of the policy evaluation's Table 2, as the paper prints it.
pub const TABLE2_ORDER: [&str; 7] = ["efficiency_pct", "comfort", "speed_mps", "acceleration_mps2", "lane_changes", "headway_m", "travel_time_s"];

/// The metrics of the paper's Table 1.
pub const TABLE1_ORDER: [&str; 3] = ["speed_mps", "acceleration_mps2", "headway_m"];

/// The metric of `key`.
pub fn metric(key: &str) -> Option<&'static Metric> {
    METRICS.iter().find(|m| m.key == key)
}

/// The metrics of `keys`, in that order (keys that name no metric are skipped).
pub fn in_order(keys: &[&str]) -> Vec<&'static Metric> {
    keys.iter().filter_map(|k| metric(k)).collect()
}
