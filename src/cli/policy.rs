//! `pdd policy train|eval|folds|instructions`.

use super::progress_bar;
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use pdd::policy::eval::EvalConfig;
use pdd::policy::{self, PolicyConfig, TrainParams, Variant};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct PolicyArgs {
    #[command(subcommand)]
    cmd: PolicyCmd,
}

#[derive(Subcommand, Debug)]
enum PolicyCmd {
    /// Behaviour cloning then GRPO of the personalized policy and its baselines (CPU).
    Train(TrainArgs),
    /// Closed-loop evaluation of the trained variants in the log-replay simulator: roll-outs
    /// on every test route for every driver and style, converted, measured and scored (AS).
    Eval(EvalArgs),
    /// Merge the evaluations of a driver-level cross-validation (one per `pdd split --fold`):
    /// every driver's out-of-distribution AS from the fold that held it out.
    Folds(FoldsArgs),
    /// Held-out accuracy of the instruction -> style classifier on the instruction set.
    Instructions(InstructionsArgs),
}

#[derive(Args, Debug)]
struct EvalArgs {
    /// POLICY_DIR of `pdd policy train`.
    policy: PathBuf,
    /// The converted dataset whose test routes are replayed.
    dataset: PathBuf,
    /// splits.json [default: the one POLICY_DIR was trained with].
    #[arg(long)]
    splits: Option<PathBuf>,
    /// EMB_DIR of `pdd encoders embed` (z_p for dmw and vanilla).
    #[arg(long)]
    embeddings: Option<PathBuf>,
    /// `pdd cluster`'s output; with it every roll-out gets its Alignment Score (Table 3).
    #[arg(long)]
    clusters: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value_os_t = policy::eval::EvalParams::default().out)]
    out: PathBuf,
    /// Evaluate only these variants (repeatable) [default: every trained variant].
    #[arg(long, value_enum)]
    variant: Vec<Variant>,
    /// Instruction styles for the variants that read them (repeatable) [default: all three].
    #[arg(long, value_enum)]
    style: Vec<policy::Style>,
    /// Which of a style's instructions: 0 explicit, 1 implicit, 2 very implicit.
    #[arg(long, default_value_t = EvalConfig::default().directness)]
    directness: usize,
    /// Conditioning drivers (repeatable) [default: every ID and OOD driver of the split].
    #[arg(long)]
    driver: Vec<String>,
    /// The world: auto (the synthetic world on a synthetic PDD, else the log replay),
    /// replay or synthetic.
    #[arg(long, value_enum, default_value = "auto")]
    world: pdd::sim::WorldChoice,
    /// Log replay: vehicles behind the ego follow it (IDM) instead of replaying their logs.
    #[arg(long)]
    reactive: bool,
    /// Skip the human replay (the logged controls).
    #[arg(long)]
    no_human_replay: bool,
    /// Skip the expert and the drivers' own models (reference rows of the synthetic world).
    #[arg(long)]
    no_references: bool,
    /// Skip the base alone (the first variant's base with the identity residual).
    #[arg(long)]
    no_base_alone: bool,
    /// Episodes advanced in lock step through one network call.
    #[arg(long, default_value_t = EvalConfig::default().batch)]
    batch: usize,
    /// Keep the raw roll-outs (pdd-raw layout) beside their converted datasets.
    #[arg(long)]
    keep_raw: bool,
    /// Replace the output folder if it exists.
    #[arg(long)]
    force: bool,
    #[arg(long, value_name = "DIR", help = pdd::convert::source_root::HELP)]
    source_root: Option<PathBuf>,
    /// Study folders scored by `pdd study score`: their ratings of these roll-outs fill the tables' Ratings columns.
    #[arg(long, value_name = "STUDY_DIR", num_args = 1..)]
    ratings: Vec<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct TrainArgs {
    /// A converted dataset.
    dataset: PathBuf,
    /// EMB_DIR of `pdd encoders embed` (user_embeddings.parquet).
    #[arg(long)]
    embeddings: PathBuf,
    /// The output folder of `pdd augment` (augmented.parquet).
    #[arg(long)]
    augment: PathBuf,
    /// Output policy folder.
    #[arg(long, default_value = "pdd-policy")]
    out: PathBuf,
    /// A TOML or JSON configuration (absent fields keep their defaults; see the README).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Overrides the config: train only these variants (repeatable) [config default: all five].
    #[arg(long, value_enum)]
    variant: Vec<Variant>,
    /// splits.json of `pdd split` [default: the default split of `pdd split`].
    #[arg(long)]
    splits: Option<PathBuf>,
    /// Continue the interrupted run in OUT.partial.
    #[arg(long)]
    resume: bool,
    /// Run at most this many checkpoints (BC epochs or GRPO chunks) now, leaving OUT.partial.
    #[arg(long)]
    stop_after: Option<usize>,
    /// Overrides the config: seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Replace the output folder if it exists.
    #[arg(long)]
    force: bool,
    #[arg(long, value_name = "DIR", help = pdd::convert::source_root::HELP)]
    source_root: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct FoldsArgs {
    /// EVAL_DIR of `pdd policy eval`, one per fold.
    #[arg(required = true, num_args = 2..)]
    evals: Vec<PathBuf>,
    /// Output folder (folds.json, folds.md).
    #[arg(long, default_value = "pdd-folds")]
    out: PathBuf,
    /// Replace the output folder if it exists.
    #[arg(long)]
    force: bool,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct InstructionsArgs {
    /// Print the evaluation as JSON.
    #[arg(long)]
    json: bool,
}

pub fn policy_cmd(a: PolicyArgs) -> Result<i32> {
    match a.cmd {
        PolicyCmd::Train(a) => train(a),
        PolicyCmd::Eval(a) => eval(a),
        PolicyCmd::Folds(a) => folds(a),
        PolicyCmd::Instructions(a) => instructions(a),
    }
}

fn folds(a: FoldsArgs) -> Result<i32> {
    let p = policy::eval::folds::FoldsParams { evals: a.evals, out: a.out.clone(), force: a.force };
    let r = policy::eval::folds::run(&p).context("policy folds")?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{}", policy::eval::folds::markdown(&r));
        println!("\nreport: {}", a.out.join("folds.md").display());
    }
    Ok(0)
}

fn eval(a: EvalArgs) -> Result<i32> {
    let mut p = policy::eval::EvalParams {
        policy: a.policy,
        dataset: a.dataset,
        splits: a.splits,
        embeddings: a.embeddings,
        clusters: a.clusters,
        out: a.out.clone(),
        force: a.force,
        source_root: a.source_root,
        ratings: a.ratings,
        ..policy::eval::EvalParams::default()
    };
    let c = &mut p.config;
    (c.variants, c.directness, c.drivers, c.human_replay, c.batch, c.keep_raw) =
        (a.variant, a.directness, a.driver, !a.no_human_replay, a.batch, a.keep_raw);
    if !a.style.is_empty() {
        c.styles = a.style;
    }
    c.sim.reactive = a.reactive;
    c.world = a.world;
    c.references = !a.no_references;
    c.base_alone = !a.no_base_alone;
    let bar = progress_bar(!a.json, "episodes");
    let r = policy::eval::run(&p, &bar).context("policy eval")?;
    bar.finish_and_clear();
    let code = i32::from(!r.missing.is_empty() || r.sources.iter().any(|s| s.convert_diagnostics > 0));
    if a.json {
        let mut v = serde_json::to_value(&r)?;
        v["timing"] = serde_json::to_value(&r.timing)?;
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(code);
    }
    for t in &r.tables.table2 {
        let s = &t.summary;
        let m = |k: &str| s.metrics.get(k).copied().flatten().map_or("–".to_string(), |v| format!("{v:.2}"));
        println!(
            "{:<22} {:<12} {:>4} episodes  DS {:>5.1}  SR {:>5.1} %  speed {} m/s  accel {} m/s²  collisions {}{}",
            t.method,
            t.style,
            s.episodes,
            s.driving_score.unwrap_or(f64::NAN),
            s.success_rate_pct.unwrap_or(f64::NAN),
            m("speed_mps"),
            m("acceleration_mps2"),
            s.collisions,
            s.aligned_share.map_or(String::new(), |a| format!("  in own cluster {a:.2}"))
        );
    }
    if let Some(t3) = &r.tables.table3 {
        for c in &t3.columns {
            let g =
                |m: &std::collections::BTreeMap<String, Option<f64>>| m.get(c).copied().flatten().map_or("–".to_string(), |v| format!("{v:.2}"));
            println!("AS {:<28} ID {}  OOD {}", policy::eval::tables::method_name(c), g(&t3.id_mean), g(&t3.ood_mean));
        }
        println!("AS chance level {:.2}", r.chance.unwrap_or(f64::NAN));
    }
    let g = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{v:.2}"));
    for a in &r.tables.alignment {
        println!("at k = {} ({}): balanced AS (a constant scores {:.2})", a.k, a.k_method, a.chance_uniform);
        for row in &a.rows {
            println!(
                "  {:<28} AS ID {} OOD {}  balanced ID {} OOD {}  without collisions ID {} OOD {}",
                row.source,
                g(row.id),
                g(row.ood),
                g(row.balanced_id),
                g(row.balanced_ood),
                g(row.id_without_collisions),
                g(row.ood_without_collisions)
            );
        }
    }
    let t = &r.timing;
    println!(
        "{:.0} simulated s in {:.1} s of simulation ({:.0}x real time); {:.1} s in all",
        r.sim_time_s, t.sim_wall_s, t.real_time_factor, t.wall_s
    );
    if !r.missing.is_empty() {
        println!("missing from the dataset: {}", r.missing.join(", "));
    }
    println!("report: {}", a.out.join("eval.md").display());
    Ok(code)
}

fn train(a: TrainArgs) -> Result<i32> {
    let mut config = match &a.config {
        Some(p) => PolicyConfig::read(p)?,
        None => PolicyConfig::default(),
    };
    if !a.variant.is_empty() {
        config.variants = a.variant.clone();
    }
    if let Some(s) = a.seed {
        config.seed = s;
    }
    let p = TrainParams {
        dataset: a.dataset,
        embeddings: a.embeddings,
        augment: a.augment,
        out: a.out.clone(),
        config,
        splits: a.splits,
        resume: a.resume,
        stop_after: a.stop_after,
        force: a.force,
        source_root: a.source_root,
    };
    let bar = progress_bar(!a.json, "policy");
    let report = policy::run_train(&p, &bar).context("policy train")?;
    bar.finish_and_clear();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(0);
    }
    let c = &report.classifier;
    println!("instruction classifier: held-out accuracy {:.3} (chance {:.3}), {}", c.accuracy, c.chance, c.protocol);
    println!("{} training frames, {} held-out frames", report.train_frames, report.heldout_frames);
    for v in &report.variants {
        let (Some(b), Some(l)) = (&v.after_bc, &v.last) else { continue };
        println!(
            "{:<12} BC {:.0} s ({:.1} steps/s): speed RMSE {:.2} m/s (constant {:.2}), steer RMSE {:.3} (constant {:.3}); GRPO {:.0} s ({:.1} steps/s)",
            v.variant.as_str(),
            v.bc_seconds,
            v.bc_steps_per_s,
            b.speed_rmse_mps,
            b.baseline_speed_rmse_mps,
            b.steer_rmse,
            b.baseline_steer_rmse,
            v.grpo_seconds,
            v.grpo_steps_per_s
        );
        let style = |h: &policy::evaluate::HeldOut| {
            h.style.iter().map(|(s, e)| format!("{s} {:.3}/x{:.2}", e.reward, e.speed_scale)).collect::<Vec<_>>().join(", ")
        };
        println!("{:<12} style reward/speed scale after BC: {}", "", style(b));
        println!("{:<12}                         at the end: {}", "", style(l));
        println!(
            "{:<12} residual accuracy {:.3} -> {:.3}, distance to the driver's action {:.3} -> {:.3} (base alone {:.3})",
            "", b.residual_accuracy, l.residual_accuracy, b.own_action_distance, l.own_action_distance, l.base_action_distance
        );
    }
    if report.finished {
        println!("policy written to {}", a.out.display());
    } else {
        println!("stopped; continue with --resume ({}.partial)", a.out.display());
    }
    Ok(0)
}

fn instructions(a: InstructionsArgs) -> Result<i32> {
    let e = policy::run_instructions();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&e)?);
        return Ok(0);
    }
    println!("{} instructions, {}", e.instructions, e.protocol);
    println!("accuracy {:.3} (chance {:.3})", e.accuracy, e.chance);
    for (d, acc) in &e.by_directness {
        println!("  {d:<14} {acc:.3}");
    }
    println!("confusion (rows: true conservative, neutral, aggressive; columns: predicted)");
    for row in e.confusion {
        println!("  {:>4} {:>4} {:>4}", row[0], row[1], row[2]);
    }
    Ok(0)
}
