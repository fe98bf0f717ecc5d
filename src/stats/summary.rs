//! The Markdown summary of a stats run: what was read, the driving metrics per driver, and
//! the means per scenario type.

use super::cells::{f64_col, str_col};
use super::error::StatsError;
use super::StatsReport;
use polars::prelude::DataFrame;
use std::fmt::Write as _;

fn cell(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "–".to_string(), |v| format!("{v:.digits$}"))
}

/// The paper's driving metrics: (driving_metrics column, label, decimals).
pub const METRICS: [(&str, &str, usize); 7] = [
    ("speed_mps", "Speed (m/s)", 2),
    ("acceleration_mps2", "Acceleration (m/s²)", 2),
    ("headway_m", "Headway (m)", 1),
    ("lane_changes", "LC", 2),
    ("travel_time_s", "TT (s)", 1),
    ("efficiency_pct", "Efficiency (%)", 1),
    ("comfort", "Comfort", 3),
];

pub fn markdown(report: &StatsReport, metrics: &DataFrame) -> Result<String, StatsError> {
    let mut out = String::new();
    let _ = writeln!(out, "# Driving statistics\n");
    let _ = writeln!(
        out,
        "Dataset `{}`: {} drivers, {} routes, {} frames. Comfort mode: {}.\n",
        report.dataset, report.drivers, report.routes, report.frames, report.comfort_mode
    );
    let drivers = str_col(metrics, "driver_id")?;
    let types = str_col(metrics, "scenario_type")?;
    let cols: Vec<Vec<Option<f64>>> = METRICS.iter().map(|(c, _, _)| f64_col(metrics, c)).collect::<Result<_, _>>()?;

    let _ = writeln!(out, "## Driving metrics per driver (all routes)\n");
    let _ = writeln!(out, "| Driver | {} |", METRICS.iter().map(|m| m.1).collect::<Vec<_>>().join(" | "));
    let _ = writeln!(out, "|---|{}", "---:|".repeat(METRICS.len()));
    for i in (0..drivers.len()).filter(|&i| types[i] == "all") {
        let cells: Vec<String> = METRICS.iter().zip(&cols).map(|((_, _, d), c)| cell(c[i], *d)).collect();
        let _ = writeln!(out, "| {} | {} |", drivers[i], cells.join(" | "));
    }

    let _ = writeln!(out, "\n## Mean over drivers, per scenario type\n");
    let _ = writeln!(out, "| Scenario type | Drivers | {} |", METRICS.iter().map(|m| m.1).collect::<Vec<_>>().join(" | "));
    let _ = writeln!(out, "|---|---:|{}", "---:|".repeat(METRICS.len()));
    let mut kinds: Vec<&String> = types.iter().filter(|t| *t != "all").collect();
    kinds.sort();
    kinds.dedup();
    for t in kinds {
        let rows: Vec<usize> = (0..types.len()).filter(|&i| &types[i] == t).collect();
        let cells: Vec<String> = METRICS
            .iter()
            .zip(&cols)
            .map(|((_, _, d), c)| {
                let vals: Vec<f64> = rows.iter().filter_map(|&i| c[i]).collect();
                cell((!vals.is_empty()).then(|| vals.iter().sum::<f64>() / vals.len() as f64), *d)
            })
            .collect();
        let _ = writeln!(out, "| {t} | {} | {} |", rows.len(), cells.join(" | "));
    }
    let _ = writeln!(
        out,
        "\nSpeed, Acceleration (mean |longitudinal acceleration|) and Headway (mean distance to the \
         front vehicle while there is one) are frame-weighted; LC, TT, Efficiency and Comfort are \
         per-route values averaged over routes. Tables: route_stats.parquet, scenario_stats.parquet, \
         driver_stats.parquet, driving_metrics.parquet; plots: plots/*.svg."
    );
    Ok(out)
}
