//! `pdd pipeline init|run`, `pdd demo` and `pdd report`.

use super::progress_bar;
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use pdd::pipeline::{self, PipelineConfig, Selection};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct PipelineArgs {
    #[command(subcommand)]
    command: PipelineCommand,
}

#[derive(Subcommand, Debug)]
enum PipelineCommand {
    /// Write a config documenting every parameter with its default.
    Init {
        /// The config file to write.
        #[arg(long, default_value = "pdd.toml")]
        out: PathBuf,
        /// Replace the file if it exists.
        #[arg(long)]
        force: bool,
        /// Print the result as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Run the stages (synth, convert, validate, stats, split, cluster, align-score, export, report),
    /// skipping those whose inputs and parameters are unchanged.
    Run {
        #[command(flatten)]
        args: pipeline::RunArgs,
        /// Print the outcome as JSON.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Run directory.
    #[arg(long, default_value = "pdd-demo")]
    out: PathBuf,
    /// Epochs of the encoders' training, for a quicker look [default: the default config's 20].
    #[arg(long)]
    encoder_epochs: Option<usize>,
    /// Print the outcome as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
pub struct ReportArgs {
    /// A pipeline run directory.
    run_dir: PathBuf,
    /// Study folders scored by `pdd study score` (studies of the run's policy evaluation): their ratings fill the evaluation tables' Ratings columns.
    #[arg(long, value_name = "STUDY_DIR", num_args = 1..)]
    ratings: Vec<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
}

fn run_and_print(cfg: &PipelineConfig, sel: &Selection, json: bool) -> Result<i32> {
    let bar = progress_bar(!json, "pipeline");
    let r = pipeline::run(cfg, sel, &bar)?;
    bar.finish_and_clear();
    if json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        for s in &r.stages {
            let t = if s.status == "ran" { format!(" ({:.1} s)", s.seconds) } else { String::new() };
            println!("{:<12} {:<12} {}{t}", s.stage, s.status, s.summary);
        }
        println!("report: {}", r.report);
    }
    Ok(0)
}

pub fn pipeline_cmd(a: PipelineArgs) -> Result<i32> {
    match a.command {
        PipelineCommand::Init { out, force, json } => {
            pdd::staging::refuse_existing(&out, force)?;
            std::fs::write(&out, pipeline::template::template()).with_context(|| format!("writing {}", out.display()))?;
            if json {
                println!("{}", serde_json::json!({ "config": out }));
            } else {
                println!("wrote {}; edit it, then: pdd pipeline run --config {}", out.display(), out.display());
            }
            Ok(0)
        }
        PipelineCommand::Run { args, json } => {
            let (cfg, sel) = args.load()?;
            run_and_print(&cfg, &sel, json)
        }
    }
}

pub fn demo_cmd(a: DemoArgs) -> Result<i32> {
    let mut cfg = PipelineConfig { run_dir: a.out, ..PipelineConfig::default() };
    if let Some(e) = a.encoder_epochs {
        cfg.encoders.model.train.epochs = e;
    }
    run_and_print(&cfg, &Selection::default(), a.json)
}

pub fn report_cmd(a: ReportArgs) -> Result<i32> {
    let path = pipeline::report::write_with_ratings(&a.run_dir, &a.ratings)?;
    if a.json {
        println!("{}", serde_json::json!({ "report": path, "markdown": path.with_extension("md") }));
    } else {
        println!("{}", path.display());
    }
    Ok(0)
}
