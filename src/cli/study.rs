//! `pdd study`: the paper's user studies: clips and a blind, balanced design from an
//! evaluation (or a dataset), a simulated panel, and the ratings scored.

use anyhow::Result;
use clap::{Args, Subcommand};
use pdd::study::{self, ClipsParams, ScoreParams, SimulateParams, StudyConfig};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct StudyArgs {
    #[command(subcommand)]
    command: StudyCommand,
}

#[derive(Subcommand, Debug)]
enum StudyCommand {
    /// Draw the clips of a study (top-down animation with a speed strip, GIF, and a PNG poster) and write its blind, balanced assignment.
    Clips(ClipsArgs),
    /// Answer a study as a panel of simulated evaluators who judge by the driving metrics (marked simulated).
    Simulate(SimulateArgs),
    /// Serve the evaluators' pages on a local web server (answers saved as they come; restarts resume), and write the static version (STUDY_DIR/static).
    Serve(ServeArgs),
    /// Unblind and aggregate a study's answers: mean, std and n per method and criterion, Krippendorff's alpha (ratings.json/md/html).
    Score(ScoreArgs),
}

#[derive(Args, Debug)]
struct ClipsArgs {
    /// `pdd policy eval`'s output folder, or a converted dataset.
    input: PathBuf,
    /// The study folder to write.
    #[arg(long)]
    out: PathBuf,
    /// The study's design (TOML: design, drivers, routes, methods, styles, sources, evaluators, seed, [clip]); every field has a default.
    #[arg(long)]
    design: Option<PathBuf>,
    /// Replace the study folder if it exists.
    #[arg(long)]
    force: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct SimulateArgs {
    /// A study folder made by `pdd study clips`.
    study: PathBuf,
    /// How many of the study's evaluators answer, the first ones [default: all].
    #[arg(long)]
    evaluators: Option<usize>,
    /// Spread of one rating around the evaluator's judgement, in rating points [default: 1].
    #[arg(long)]
    noise: Option<f64>,
    /// Spread of the evaluators' personal offsets, in rating points [default: 0.5].
    #[arg(long)]
    bias: Option<f64>,
    /// Seed of the noise [default: the study's].
    #[arg(long)]
    seed: Option<u64>,
    /// Replace earlier simulated answers.
    #[arg(long)]
    force: bool,
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct ServeArgs {
    /// A study folder made by `pdd study clips`.
    study: PathBuf,
    /// The port; 0 picks a free one [default: 8737].
    #[arg(long)]
    port: Option<u16>,
    /// The address to listen on [default: 127.0.0.1, this machine only; 0.0.0.0 opens it to the network].
    #[arg(long)]
    bind: Option<std::net::IpAddr>,
    /// Only write the static version (STUDY_DIR/static) and exit.
    #[arg(long = "static")]
    static_only: bool,
    /// Print the address and the links as one JSON line once listening.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct ScoreArgs {
    /// A study folder made by `pdd study clips`.
    study: PathBuf,
    /// Answer files (JSON lines, or the static pages' CSV) [default: every answers*.jsonl and answers*.csv in the study folder].
    #[arg(long = "answers", num_args = 1..)]
    answers: Vec<PathBuf>,
    #[arg(long)]
    json: bool,
}

pub fn study_cmd(a: StudyArgs) -> Result<i32> {
    match a.command {
        StudyCommand::Clips(a) => clips_cmd(a),
        StudyCommand::Simulate(a) => simulate_cmd(a),
        StudyCommand::Score(a) => score_cmd(a),
        StudyCommand::Serve(a) => serve_cmd(a),
    }
}

fn serve_cmd(a: ServeArgs) -> Result<i32> {
    if a.static_only {
        let root = study::serve::write_static(&a.study)?;
        println!("static pages: {}/<token>/index.html (one per evaluator; answers come back as answers-<evaluator>.csv)", root.display());
        return Ok(0);
    }
    let mut p = study::serve::ServeParams::new(a.study);
    p.port = a.port.unwrap_or(p.port);
    p.bind = a.bind.unwrap_or(p.bind);
    let json = a.json;
    study::serve::run(&p, |at, links| {
        if json {
            let links: serde_json::Map<String, serde_json::Value> = links.into_iter().map(|(e, l)| (e, l.into())).collect();
            println!("{}", serde_json::json!({ "listening": at.to_string(), "links": links }));
        } else {
            println!("serving on http://{at} (Ctrl-C stops; answers are saved as they come)");
            for (e, l) in links {
                println!("  {e}: {l}");
            }
        }
        use std::io::Write;
        let _ = std::io::stdout().flush();
    })?;
    Ok(0)
}

fn clips_cmd(a: ClipsArgs) -> Result<i32> {
    let (config, base_dir) = match &a.design {
        Some(path) => {
            pdd::error::input_file("design", path, "a study design (TOML)")?;
            let c: StudyConfig = pdd::files::read_config(path)?;
            (c, path.parent().map(PathBuf::from).unwrap_or_default())
        }
        None => (StudyConfig::default(), PathBuf::from(".")),
    };
    let p = ClipsParams { input: a.input, out: a.out, config, base_dir, force: a.force };
    let bar = super::progress_bar(!a.json, "study clips");
    let r = study::run_clips(&p, &bar)?;
    bar.finish_and_clear();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        println!(
            "{} design: {} trials, {} clips ({} frames, {:.1} MB) for {} evaluators; methods {}",
            r.design.as_str(),
            r.trials,
            r.clips,
            r.clip_frames,
            r.clip_bytes as f64 / 1e6,
            r.evaluators,
            r.methods.join(", ")
        );
        for s in &r.skipped {
            println!("  skipped: {s}");
        }
        println!("study folder: {} (evaluators' links in assignment.json)", r.study);
    }
    Ok(0)
}

fn simulate_cmd(a: SimulateArgs) -> Result<i32> {
    let mut p = SimulateParams::new(a.study);
    p.evaluators = a.evaluators;
    p.noise = a.noise.unwrap_or(p.noise);
    p.bias = a.bias.unwrap_or(p.bias);
    p.seed = a.seed;
    p.force = a.force;
    let r = study::simulate::run(&p)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        println!("{} SIMULATED answers from {} evaluators: {}", r.answers, r.evaluators, r.file);
    }
    Ok(0)
}

fn score_cmd(a: ScoreArgs) -> Result<i32> {
    let p = ScoreParams { study: a.study, answers: a.answers };
    let r = study::score::run(&p)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        println!("{}", study::score::provenance(&r));
        for c in &r.criteria {
            let alpha = c.alpha.map_or_else(|| "–".into(), |v| format!("{v:.2}"));
            let means: Vec<String> = c.methods.iter().map(|g| format!("{} {:.2} (n {})", g.method, g.mean, g.n)).collect();
            println!("{} (alpha {alpha}): {}", c.criterion, means.join(", "));
        }
        for x in &r.rejected {
            println!("  refused: {x}");
        }
        println!("ratings: {}", p.study.join("ratings.md").display());
    }
    Ok(if r.rejected.is_empty() { 0 } else { 1 })
}
