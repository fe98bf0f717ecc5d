//! The analysis commands: `pdd stats` and `pdd b2d score`.

use super::progress_bar;
use anyhow::Result;
use clap::{Args, Subcommand};
use pdd::b2d::comfort::ComfortMode;
use pdd::b2d::score::{score_file, BENCH2DRIVE_ROUTES};
use pdd::stats::{self, StatsParams};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct StatsArgs {
    #[command(flatten)]
    params: StatsParams,
    /// Shorthand for --comfort-mode b2d-compatible: Comfort as Bench2Drive's tool computes it.
    #[arg(long, conflicts_with = "comfort_mode")]
    b2d_compatible: bool,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
pub struct B2dArgs {
    #[command(subcommand)]
    command: B2dCommand,
}

#[derive(Subcommand, Debug)]
enum B2dCommand {
    /// Driving Score, Success Rate, Efficiency and per-ability success of a leaderboard
    /// result file (`_checkpoint.records`), as Bench2Drive's tools compute them.
    Score(ScoreArgs),
}

#[derive(Args, Debug)]
struct ScoreArgs {
    /// A merged leaderboard result JSON file.
    results: PathBuf,
    /// Number of benchmark routes (routes missing from the file count as 0).
    #[arg(long, default_value_t = BENCH2DRIVE_ROUTES)]
    routes: usize,
    /// Print the scores as JSON.
    #[arg(long)]
    json: bool,
}

pub fn stats_cmd(a: StatsArgs) -> Result<i32> {
    let mut params = a.params;
    if a.b2d_compatible {
        params.config.comfort_mode = ComfortMode::B2dCompatible;
    }
    let started = std::time::Instant::now();
    let bar = progress_bar(!a.json, "stats");
    let report = stats::run(&params, &bar)?;
    bar.finish_and_clear();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "statistics of {} drivers, {} routes, {} frames written to {} in {:.1} s (see summary.md)",
            report.drivers,
            report.routes,
            report.frames,
            params.out.display(),
            started.elapsed().as_secs_f64()
        );
        if !report.columns_without_values.is_empty() {
            println!("left out, having no value in this dataset: {}", report.columns_without_values.join(", "));
        }
    }
    Ok(0)
}

pub fn b2d_cmd(a: B2dArgs) -> Result<i32> {
    match a.command {
        B2dCommand::Score(s) => {
            let scores = score_file(&s.results, s.routes)?;
            if s.json {
                println!("{}", serde_json::to_string_pretty(&scores)?);
            } else {
                println!("{}: {} records of {} routes", scores.source, scores.records, scores.benchmark_routes);
                println!("Driving Score  {:.4}", scores.driving_score);
                println!("Success Rate   {:.5} ({} routes)", scores.success_rate, scores.successes);
                match scores.efficiency_pct {
                    Some(e) => println!("Efficiency     {e:.4} (over {} routes)", scores.efficiency_routes),
                    None => println!("Efficiency     - (no min-speed records)"),
                }
                for ab in &scores.abilities {
                    match (ab.success_rate, &ab.note) {
                        (Some(r), _) => println!("  {:<16} {r:.4} ({}/{})", ab.ability, ab.successes, ab.routes),
                        (None, Some(n)) => println!("  {:<16} - ({n})", ab.ability),
                        (None, None) => println!("  {:<16} - (no routes)", ab.ability),
                    }
                }
                if !scores.unknown_scenarios.is_empty() {
                    println!("{} records have a scenario outside Bench2Drive's ability lists", scores.unknown_scenarios.len());
                }
            }
            Ok(0)
        }
    }
}
