//! clap commands, progress bars, `--json` output and exit codes
//! (0 ok, 1 finished with rejected inputs, 2 failed).

mod analysis;
mod encoders;
mod eval;
mod export;
mod inspect;
mod pipeline;
mod policy;
mod sim;
mod study;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use pdd::questionnaire::{render_profile_text, Questionnaire};
use pdd::raw::ProfileFile;
use pdd::synth::{self, SynthParams};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(name = "pdd", version, about = "Toolkit for the Personalized Driving Dataset (PDD)")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Write a synthetic PDD in the raw format (profiles, routes, camera frames, annotations).
    Synth(SynthArgs),
    /// Convert a raw PDD into a validated, Hive-partitioned Parquet dataset.
    Convert(ConvertArgs),
    /// Combine the outputs of `convert --shard K/N` into one dataset.
    Merge(MergeArgs),
    /// Describe a folder of recordings without converting it: its layout, drivers, routes, steps, fields, and the convert command.
    Inspect(inspect::InspectArgs),
    /// Check a raw PDD (every check convert makes, writing nothing), a converted dataset, or an artifact for leakage.
    Validate(ValidateArgs),
    /// Validate driver questionnaires and print their profile texts.
    Profiles(ProfilesArgs),
    /// Route-level action statistics, driving metrics, Comfort/Efficiency and feature statistics of a dataset.
    Stats(analysis::StatsArgs),
    /// Bench2Drive's metrics on leaderboard result files.
    B2d(analysis::B2dArgs),
    /// Split drivers into in- and out-of-distribution and routes into train and test (splits.json).
    Split(eval::SplitArgs),
    /// Cluster drivers by behaviour features from their training-route logs (k-means).
    Cluster(eval::ClusterArgs),
    /// Alignment Score of roll-outs (and of the human logs) against the driver clusters.
    AlignScore(eval::AlignArgs),
    /// Counter-driver augmentation: scale each driver's actions towards the least similar driver's route averages.
    Augment(eval::AugmentArgs),
    /// User embeddings: train the profile encoder and route processor (InfoNCE), evaluate retrieval, export z_p.
    Encoders(encoders::EncodersArgs),
    /// The downstream personalized policy: behaviour cloning and GRPO (train), the instruction classifier (instructions).
    Policy(policy::PolicyArgs),
    /// One closed-loop episode on a logged route: the replayed human controls or a trained policy at the wheel.
    Sim(sim::SimArgs),
    /// The paper's user studies: clips of roll-outs and logs, a blind balanced design, a simulated panel, the ratings scored.
    Study(study::StudyArgs),
    /// Write training shards (WebDataset tar or Parquet) of windows of frames, grouped by split.
    Export(export::ExportArgs),
    /// Run every stage from one config (pdd.toml), skipping unchanged ones.
    Pipeline(pipeline::PipelineArgs),
    /// The whole pipeline on a 30-driver synthetic PDD with the default config; prints the report's path.
    Demo(pipeline::DemoArgs),
    /// Write the HTML and Markdown report of a pipeline run directory.
    Report(pipeline::ReportArgs),
}

#[derive(Args, Debug)]
struct MergeArgs {
    /// Shard datasets written by `pdd convert --shard K/N`.
    #[arg(required = true)]
    shards: Vec<PathBuf>,
    /// Output dataset folder.
    #[arg(long, default_value = "pdd-dataset")]
    out: PathBuf,
    /// Replace the output folder if it exists.
    #[arg(long)]
    force: bool,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct ValidateArgs {
    /// A raw PDD root, a converted dataset folder, or an artifact folder (with artifact.json:
    /// checked for leakage of test routes and out-of-distribution drivers).
    dir: PathBuf,
    #[arg(long, value_name = "DIR", help = pdd::convert::source_root::HELP)]
    source_root: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct ConvertArgs {
    #[command(flatten)]
    params: pdd::convert::ConvertParams,
    /// Shorthand for --thumb-width and --thumb-height, as WIDTHxHEIGHT.
    #[arg(long)]
    thumb_size: Option<String>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct SynthArgs {
    #[command(flatten)]
    params: SynthParams,
    /// Shorthand for --image-width and --image-height, as WIDTHxHEIGHT (PDD records 1024x512).
    #[arg(long)]
    image_size: Option<String>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct ProfilesArgs {
    /// A folder of recordings (its profiles/, personal_info/ or user_profile_data/personal_info/
    /// JSON files), a converted dataset, or a survey CSV export.
    input: PathBuf,
    /// Questionnaire definition (TOML); defaults to the built-in pdd-profile-v1.
    #[arg(long)]
    questionnaire: Option<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
}

fn parse_size(flag: &str, s: &str) -> Result<(u32, u32)> {
    let (w, h) = s.split_once(['x', 'X']).with_context(|| format!("{flag} `{s}`: expected WIDTHxHEIGHT"))?;
    Ok((
        w.trim().parse().with_context(|| format!("{flag} `{s}`: bad width"))?,
        h.trim().parse().with_context(|| format!("{flag} `{s}`: bad height"))?,
    ))
}

pub(crate) fn progress_bar(enabled: bool, what: &str) -> indicatif::ProgressBar {
    if !enabled || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

fn synth_cmd(a: SynthArgs) -> Result<i32> {
    let mut params = a.params;
    if let Some(size) = &a.image_size {
        (params.config.image_width, params.config.image_height) = parse_size("--image-size", size)?;
    }
    let report = synth::run(&params, &progress_bar(!a.json, "synth"))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "wrote {} drivers x {} routes = {} episodes, {} frames ({:.1} MB) to {} in {:.1} s ({:.0} frames/s)",
            report.drivers,
            report.routes,
            report.episodes,
            report.frames,
            report.bytes as f64 / 1e6,
            report.out.display(),
            report.elapsed_s,
            report.frames_per_s
        );
    }
    Ok(0)
}

fn convert_cmd(a: ConvertArgs) -> Result<i32> {
    let mut params = a.params;
    if let Some(size) = &a.thumb_size {
        (params.config.thumb_width, params.config.thumb_height) = parse_size("--thumb-size", size)?;
    }
    let report = pdd::convert::run(&params, &progress_bar(!a.json, "convert"))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let c = &report.counts;
        println!(
            "converted {} drivers, {} routes, {} frames, {} actor rows, {} signal rows into {} in {:.1} s ({:.0} frames/s)",
            c.drivers,
            c.routes,
            c.frames,
            c.actors,
            c.signals,
            report.out.display(),
            report.elapsed_s,
            report.frames_per_s
        );
        if c.diagnostics > 0 {
            println!(
                "{} diagnostics ({} of them info, {} frames and {} routes rejected); see diagnostics.jsonl, first ones:",
                c.diagnostics, c.info, c.rejected_frames, c.rejected_routes
            );
            for d in &report.first_diagnostics {
                let frame = d.frame.map(|f| format!(" frame {f}")).unwrap_or_default();
                let field = d.field.as_deref().map(|f| format!(" field {f}")).unwrap_or_default();
                println!("  {}{frame}{field}: {} ({:?})", d.path, d.reason, d.action);
            }
        }
    }
    Ok(if report.counts.problems() > 0 { 1 } else { 0 })
}

fn merge_cmd(a: MergeArgs) -> Result<i32> {
    let report = pdd::convert::merge::run(&a.shards, &a.out, a.force)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let c = &report.counts;
        println!("merged {} shards: {} drivers, {} routes, {} frames into {}", report.shards, c.drivers, c.routes, c.frames, report.out.display());
    }
    Ok(if report.counts.problems() > 0 { 1 } else { 0 })
}

fn validate_cmd(a: ValidateArgs) -> Result<i32> {
    if a.dir.join(pdd::dataset::artifact::ARTIFACT_FILE).exists() {
        return eval::validate_artifact_cmd(&a.dir, a.json);
    }
    let report = pdd::convert::validate::run(&a.dir, a.source_root.as_deref())?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        for d in &report.diagnostics {
            let frame = d.frame.map(|f| format!(" frame {f}")).unwrap_or_default();
            let field = d.field.as_deref().map(|f| format!(" field {f}")).unwrap_or_default();
            println!("{}{frame}{field}: {}", d.path, d.reason);
        }
        println!(
            "{} {}: {} routes, {} frames, {} files checked, {} problems",
            report.kind,
            a.dir.display(),
            report.routes,
            report.frames,
            report.files_checked,
            report.diagnostics.len()
        );
    }
    Ok(if report.diagnostics.is_empty() { 0 } else { 1 })
}

/// The profile texts of a converted dataset (its questionnaires were checked by convert).
fn dataset_profiles(dir: &Path, json: bool) -> Result<i32> {
    let ds = pdd::dataset::Dataset::open(dir)?;
    let texts = ds.profile_texts()?;
    let source = dir.join("drivers.parquet").display().to_string();
    let out: Vec<serde_json::Value> =
        texts.iter().map(|(d, t)| serde_json::json!({"source": source, "driver_id": d, "valid": true, "issues": [], "profile_text": t})).collect();
    if json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        for (d, t) in &texts {
            println!("== {d} ({source})\n{}\n", t.as_deref().unwrap_or("(no profile text)"));
        }
        println!("{} profiles of a converted dataset (checked when it was converted)", texts.len());
    }
    Ok(0)
}

fn profiles_cmd(a: ProfilesArgs) -> Result<i32> {
    if a.input.join("manifest.json").is_file() {
        return dataset_profiles(&a.input, a.json);
    }
    let q = match &a.questionnaire {
        Some(p) => Questionnaire::load(p)?,
        None => Questionnaire::builtin(),
    };
    let mut profiles: Vec<(String, ProfileFile)> = Vec::new();
    // Files of another shape: (file, the driver it is named after, its free text), as convert reads them.
    let mut free: Vec<(String, String, String)> = Vec::new();
    if a.input.is_file() {
        let text = std::fs::read_to_string(&a.input).with_context(|| format!("reading {}", a.input.display()))?;
        for p in q.parse_csv(&text, &a.input.display().to_string())? {
            profiles.push((a.input.display().to_string(), p));
        }
    } else {
        let Some(sub) = pdd::convert::drivers::profile_dir(&a.input) else {
            let what = pdd::files::what_it_is(&a.input, "profiles/ folder");
            let looked = pdd::convert::drivers::PROFILE_DIRS.join("/, ");
            bail!(
                "{} {what}; expected a raw PDD root or another folder of recordings with profile JSON files (looked in {looked}/), a converted dataset or a survey CSV export",
                a.input.display()
            );
        };
        let dir = a.input.join(sub);
        let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
            .with_context(|| format!("reading {}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "json"))
            .collect();
        paths.sort();
        for path in paths {
            let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
            let v: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
            match serde_json::from_value::<ProfileFile>(v.clone()) {
                Ok(p) => profiles.push((path.display().to_string(), p)),
                Err(_) => {
                    let stem = path.file_stem().unwrap_or_default().to_string_lossy().to_string();
                    free.push((path.display().to_string(), stem, pdd::questionnaire::render_free_text(&v)));
                }
            }
        }
    }
    if profiles.is_empty() && free.is_empty() {
        bail!("{}: no profiles found", a.input.display());
    }
    let mut rejected = 0;
    let mut out = Vec::new();
    for (source, p) in &profiles {
        let mut issues = q.validate(&p.answers);
        if p.questionnaire != q.id {
            issues.push(pdd::questionnaire::AnswerIssue {
                question: "questionnaire".into(),
                reason: format!("`{}` is not `{}`", p.questionnaire, q.id),
            });
        }
        if !issues.is_empty() {
            rejected += 1;
        }
        out.push(serde_json::json!({
            "source": source, "driver_id": p.driver_id, "valid": issues.is_empty(),
            "issues": issues, "profile_text": render_profile_text(&p.answers),
        }));
        if !a.json {
            println!("== {} ({source})", p.driver_id);
            for i in &issues {
                println!("  invalid answer `{}`: {}", i.question, i.reason);
            }
            println!("{}\n", render_profile_text(&p.answers));
        }
    }
    for (source, driver_id, text) in &free {
        out.push(serde_json::json!({
            "source": source, "driver_id": driver_id, "valid": true, "issues": [], "profile_text": text, "free_text": true,
        }));
        if !a.json {
            println!("== {driver_id} ({source}; not a questionnaire of answers: read as free text, as convert does)\n{text}\n");
        }
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        let read_free = if free.is_empty() { String::new() } else { format!(", {} read as free text", free.len()) };
        println!("{} profiles, {} with invalid answers{read_free}", profiles.len() + free.len(), rejected);
    }
    Ok(if rejected > 0 { 1 } else { 0 })
}

pub fn main() -> i32 {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Synth(a) => synth_cmd(a),
        Command::Convert(a) => convert_cmd(a),
        Command::Merge(a) => merge_cmd(a),
        Command::Validate(a) => validate_cmd(a),
        Command::Inspect(a) => inspect::inspect_cmd(a),
        Command::Profiles(a) => profiles_cmd(a),
        Command::Stats(a) => analysis::stats_cmd(a),
        Command::B2d(a) => analysis::b2d_cmd(a),
        Command::Split(a) => eval::split_cmd(a),
        Command::Cluster(a) => eval::cluster_cmd(a),
        Command::AlignScore(a) => eval::align_cmd(a),
        Command::Augment(a) => eval::augment_cmd(a),
        Command::Encoders(a) => encoders::encoders_cmd(a),
        Command::Policy(a) => policy::policy_cmd(a),
        Command::Sim(a) => sim::sim_cmd(a),
        Command::Study(a) => study::study_cmd(a),
        Command::Export(a) => export::export_cmd(a),
        Command::Pipeline(a) => pipeline::pipeline_cmd(a),
        Command::Demo(a) => pipeline::demo_cmd(a),
        Command::Report(a) => pipeline::report_cmd(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            report_error(&e, std::env::args().any(|a| a == "--json"));
            2
        }
    }
}

/// The error chain as one line, each cause once (a cause a message already quotes is not
/// repeated).
pub fn render_error(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let m = cause.to_string();
        if m.is_empty() || out.contains(&m) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&m);
    }
    out
}

/// Prints a failed command's error on stderr: `error: ...`, or with `--json` one JSON object
/// `{"error": ..., "field": ..., "path": ...}` (the parameter and the path where the error
/// names them, else null).
fn report_error(e: &anyhow::Error, json: bool) {
    let message = render_error(e);
    if !json {
        eprintln!("error: {message}");
        return;
    }
    let param = e.chain().find_map(|c| c.downcast_ref::<pdd::error::ParamError>());
    let field = param.map(|p| p.field.clone()).or_else(|| pdd::error::ParamError::field_in(&message));
    let param_path = param.and_then(|p| p.path.as_ref()).map(|p| p.display().to_string());
    let path = param_path.or_else(|| {
        e.chain().find_map(|c| match c.downcast_ref::<pdd::error::CommonError>() {
            Some(
                pdd::error::CommonError::Io { path, .. }
                | pdd::error::CommonError::Json { path, .. }
                | pdd::error::CommonError::WrongKind { path, .. },
            ) => Some(path.display().to_string()),
            Some(pdd::error::CommonError::Exists(path)) => Some(path.display().to_string()),
            _ => match c.downcast_ref::<pdd::dataset::DatasetError>() {
                Some(pdd::dataset::DatasetError::NotADataset { path, .. } | pdd::dataset::DatasetError::Data { path, .. }) => {
                    Some(path.display().to_string())
                }
                Some(pdd::dataset::DatasetError::SourceNotFound { dataset, .. }) => Some(dataset.display().to_string()),
                _ => None,
            },
        })
    });
    eprintln!("{}", serde_json::json!({"error": message, "field": field, "path": path}));
}
