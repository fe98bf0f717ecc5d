//! The Markdown summary of a stats run: what was read, the driving metrics per driver, and
//! the means per scenario type.

use super::error::StatsError;
use super::metrics::METRICS;
use super::StatsReport;
use crate::dataset::columns::{f64_col, str_col};
use polars::prelude::DataFrame;
use std::fmt::Write as _;

fn cell(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "–".to_string(), |v| format!("{v:.digits$}"))
}

pub fn markdown(report: &StatsReport, metrics: &DataFrame) -> Result<String, StatsError> {
    let mut out = String::new();
    let _ = writeln!(out, "# Driving statistics\n");
    let _ = writeln!(
        out,
        "Dataset `{}`: {} drivers, {} routes, {} frames. Comfort mode: {}.\n",
        report.dataset, report.drivers, report.routes, report.frames, report.comfort_mode
    );
    if !report.columns_without_values.is_empty() {
        let _ = writeln!(
            out,
            "Left out, having no value in this dataset: {} (not in stats.json; their per-route statistics are null).\n",
            report.columns_without_values.join(", ")
        );
    }
    let drivers = str_col(metrics, "driver_id")?;
    let types = str_col(metrics, "scenario_type")?;
    let cols: Vec<Vec<Option<f64>>> = METRICS.iter().map(|m| f64_col(metrics, m.key)).collect::<Result<_, _>>()?;

    let _ = writeln!(out, "## Driving metrics per driver (all routes)\n");
    let _ = writeln!(out, "| Driver | {} |", METRICS.iter().map(|m| m.label).collect::<Vec<_>>().join(" | "));
    let _ = writeln!(out, "|---|{}", "---:|".repeat(METRICS.len()));
    for i in (0..drivers.len()).filter(|&i| types[i] == "all") {
        let cells: Vec<String> = METRICS.iter().zip(&cols).map(|(m, c)| cell(c[i], m.decimals)).collect();
        let _ = writeln!(out, "| {} | {} |", drivers[i], cells.join(" | "));
    }

    let _ = writeln!(out, "\n## Mean over drivers, per scenario type\n");
    let _ = writeln!(out, "| Scenario type | Drivers | {} |", METRICS.iter().map(|m| m.label).collect::<Vec<_>>().join(" | "));
    let _ = writeln!(out, "|---|---:|{}", "---:|".repeat(METRICS.len()));
    let mut kinds: Vec<&String> = types.iter().filter(|t| *t != "all").collect();
    kinds.sort();
    kinds.dedup();
    for t in kinds {
        let rows: Vec<usize> = (0..types.len()).filter(|&i| &types[i] == t).collect();
        let cells: Vec<String> = METRICS
            .iter()
            .zip(&cols)
            .map(|(m, c)| {
                let vals: Vec<f64> = rows.iter().filter_map(|&i| c[i]).collect();
                cell((!vals.is_empty()).then(|| vals.iter().sum::<f64>() / vals.len() as f64), m.decimals)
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
