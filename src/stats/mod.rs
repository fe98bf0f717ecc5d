//! `pdd stats`: route-level action statistics, the paper's driving metrics, Bench2Drive's
//! Comfort and Efficiency, and dataset feature statistics, computed with polars lazy
//! queries over a converted dataset.
//!
//! Outputs (in `<out>`, written as `<out>.partial` and renamed when complete):
//! `route_stats.parquet` (one row per driver and route), `scenario_stats.parquet` (per
//! driver and scenario type), `driver_stats.parquet` (per driver), `driving_metrics.parquet`
//! (the paper's metrics per driver and scenario type, and `all`), `stats.json` (feature
//! statistics, also written beside the dataset's manifest), `summary.md`, `summary.json`
//! and `plots/*.svg`. Column definitions and weighting: `schema/README.md`.

pub mod aggregate;
pub mod derived;
pub mod episode;
pub mod error;
pub mod features;
pub mod metrics;
pub mod params;
pub mod plots;
pub mod route;
pub mod summary;

pub use error::StatsError;
pub use params::{StatsConfig, StatsParams};

use crate::b2d::comfort::ComfortMode;
use crate::dataset::stats_tables::{write_table, DRIVING_METRICS_FILE, ROUTE_STATS_FILE};
use crate::dataset::{keys, Dataset, PolarsContext};
use crate::error::io_at;
use crate::staging::{Resume, Staging};
use polars::prelude::*;
use serde::Serialize;
use std::path::Path;

/// What a stats run read and wrote.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StatsReport {
    pub dataset: String,
    pub drivers: u64,
    pub routes: u64,
    pub frames: u64,
    pub comfort_mode: String,
    /// Routes too short for Comfort (under 3 frames).
    pub routes_without_comfort: u64,
    /// Routes without surrounding traffic, so without Efficiency.
    pub routes_without_efficiency: u64,
    /// Numeric frame columns with no value in the dataset (a log without a control key, an
    /// expert or target points): left out of stats.json, their route statistics null.
    pub columns_without_values: Vec<String>,
    pub files: Vec<String>,
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), StatsError> {
    Ok(std::fs::write(path, bytes).map_err(io_at(path))?)
}

pub fn run(p: &StatsParams, progress: &indicatif::ProgressBar) -> Result<StatsReport, StatsError> {
    p.check()?;
    crate::staging::refuse_existing(&p.out, p.force)?;
    let c = &p.config;
    let ds = Dataset::open(&p.dataset)?;
    progress.set_message("reading frames");
    let frames = derived::frames_derived(&ds, c)?.collect().at(&ds.root)?;
    progress.set_message("comfort and efficiency per route");
    let comfort = episode::comfort_table(&frames, &ds)?;
    let k = keys();
    let per_route = comfort.lazy().join(episode::efficiency_table(&ds, c)?, k.clone(), k, JoinArgs::new(JoinType::Left));
    progress.set_message("aggregating");
    let mut t = aggregate::tables(&frames, per_route, ds.routes()?, c, &ds.root)?;
    progress.set_message("feature statistics");
    let (feature_stats, columns_without_values) = features::dataset_stats(&ds)?;

    let staging = Staging::start(&p.out, p.force, Resume::No)?;
    let dir = staging.tmp.clone();
    std::fs::create_dir_all(dir.join("plots")).map_err(io_at(&dir))?;
    let mut files = Vec::new();
    for (name, df) in [
        (ROUTE_STATS_FILE, &mut t.route_stats),
        ("scenario_stats.parquet", &mut t.scenario_stats),
        ("driver_stats.parquet", &mut t.driver_stats),
        (DRIVING_METRICS_FILE, &mut t.driving_metrics),
    ] {
        write_table(df, &dir.join(name))?;
        files.push(name.to_string());
    }
    let stats_json = serde_json::to_vec_pretty(&feature_stats).expect("feature statistics serialize");
    write(&dir.join("stats.json"), &stats_json)?;
    files.push("stats.json".into());

    let plots = [
        ("plots/speed_by_driver.svg", plots::distribution_by_driver(&t.driver_stats, "speed", "_mps", "speed per driver: p5–p95 and median")?),
        (
            "plots/accel_lon_by_driver.svg",
            plots::distribution_by_driver(&t.driver_stats, "accel_lon", "_mps2", "longitudinal acceleration per driver: p5–p95 and median")?,
        ),
        ("plots/speed_vs_expert_heatmap.svg", plots::expert_ratio_heatmap(&t.scenario_stats)?),
        ("plots/headway_vs_speed.svg", plots::headway_vs_speed(&t.route_stats)?),
    ];
    for (name, svg) in &plots {
        write(&dir.join(name), svg.as_bytes())?;
        files.push(name.to_string());
    }

    let count_null = |name: &str| t.route_stats.column(name).map(|c| c.null_count() as u64).at(&ds.root);
    let report = StatsReport {
        dataset: ds.root.display().to_string(),
        drivers: t.driver_stats.height() as u64,
        routes: t.route_stats.height() as u64,
        frames: frames.height() as u64,
        comfort_mode: match c.comfort_mode {
            ComfortMode::Corrected => "corrected".into(),
            ComfortMode::B2dCompatible => "b2d-compatible".into(),
        },
        routes_without_comfort: count_null("comfort_corrected")?,
        routes_without_efficiency: count_null("efficiency_pct")?,
        columns_without_values,
        files: {
            files.extend(["summary.md".to_string(), "summary.json".to_string()]);
            files
        },
    };
    write(&dir.join("summary.md"), summary::markdown(&report, &t.driving_metrics)?.as_bytes())?;
    crate::files::write_json(&dir.join("summary.json"), &report)?;
    staging.finish()?;

    if p.write_dataset_stats {
        crate::files::write_atomic(&ds.root.join("stats.json"), &stats_json)?;
    }
    Ok(report)
}
