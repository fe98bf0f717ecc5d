//! `pdd encoders train|eval|embed`.

use super::progress_bar;
use anyhow::{Context, Result};
use clap::{Args, Subcommand, ValueEnum};
use pdd::encoders::{self, EmbedParams, EncoderConfig, Pooling, TrainParams};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct EncodersArgs {
    #[command(subcommand)]
    cmd: EncodersCmd,
}

#[derive(Subcommand, Debug)]
enum EncodersCmd {
    /// Train the profile encoder and route processor with InfoNCE (CPU by default).
    Train(TrainArgs),
    /// Held-out and zero-shot retrieval of a trained model on a dataset.
    Eval(EvalArgs),
    /// Write z_p of every driver (user_embeddings.parquet) and optionally z_b per window.
    Embed(EmbedArgs),
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Backbone {
    /// Keep the pretrained backbone's weights fixed.
    Frozen,
    /// Train the backbone with the rest.
    FineTune,
}

#[derive(Args, Debug)]
struct TrainArgs {
    /// A converted dataset.
    dataset: PathBuf,
    /// Output model folder.
    #[arg(long, default_value = "pdd-encoders")]
    out: PathBuf,
    /// A TOML or JSON file with the configuration (absent fields keep their defaults; see the README).
    #[arg(long)]
    config: Option<PathBuf>,
    /// splits.json of `pdd split` [default: the default split of `pdd split`, kept in the model folder].
    #[arg(long)]
    splits: Option<PathBuf>,
    /// Continue the interrupted run in OUT.partial.
    #[arg(long)]
    resume: bool,
    /// Train at most this many epochs now, leaving OUT.partial for --resume.
    #[arg(long)]
    stop_after: Option<usize>,
    /// Overrides the config: epochs.
    #[arg(long)]
    epochs: Option<usize>,
    /// Overrides the config: seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Overrides the config: AAP (masked Adaptive Average Pooling) or the unmasked mean.
    #[arg(long, value_enum)]
    pooling: Option<Pooling>,
    /// Overrides the config: a local pretrained BERT folder (config.json, model.safetensors, tokenizer.json).
    #[arg(long)]
    pretrained: Option<PathBuf>,
    /// Overrides the config: a frozen or fine-tuned pretrained backbone [config default: frozen].
    #[arg(long, value_enum)]
    backbone: Option<Backbone>,
    /// Replace the output folder if it exists.
    #[arg(long)]
    force: bool,
    #[arg(long, value_name = "DIR", help = pdd::convert::source_root::HELP)]
    source_root: Option<PathBuf>,
    /// Train with candle's composed operations instead of the fused CPU kernels (slower; to
    /// check that the two give the same figures).
    #[arg(long)]
    composed_kernels: bool,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct EvalArgs {
    /// A trained model folder.
    model: PathBuf,
    /// A converted dataset.
    dataset: PathBuf,
    #[arg(long, value_name = "DIR", help = pdd::convert::source_root::HELP)]
    source_root: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct EmbedArgs {
    /// A trained model folder.
    model: PathBuf,
    /// A converted dataset.
    dataset: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "pdd-embeddings")]
    out: PathBuf,
    /// Also write z_b of every window (window_embeddings.parquet).
    #[arg(long)]
    windows: bool,
    /// Replace the output folder if it exists.
    #[arg(long)]
    force: bool,
    #[arg(long, value_name = "DIR", help = pdd::convert::source_root::HELP)]
    source_root: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

pub fn encoders_cmd(a: EncodersArgs) -> Result<i32> {
    match a.cmd {
        EncodersCmd::Train(a) => train(a),
        EncodersCmd::Eval(a) => eval(a),
        EncodersCmd::Embed(a) => embed(a),
    }
}

fn train(a: TrainArgs) -> Result<i32> {
    let mut config = match &a.config {
        Some(p) => EncoderConfig::read(p)?,
        None => EncoderConfig::default(),
    };
    if let Some(e) = a.epochs {
        config.train.epochs = e;
    }
    if let Some(s) = a.seed {
        config.train.seed = s;
    }
    if let Some(p) = a.pooling {
        config.pooling = p;
    }
    if let Some(p) = a.pretrained {
        config.text.pretrained = Some(p);
    }
    if let Some(b) = a.backbone {
        anyhow::ensure!(config.text.pretrained.is_some(), "--backbone needs a pretrained backbone (--pretrained DIR or text.pretrained)");
        config.text.fine_tune = matches!(b, Backbone::FineTune);
    }
    let p = TrainParams {
        dataset: a.dataset,
        out: a.out.clone(),
        config,
        splits: a.splits,
        resume: a.resume,
        stop_after: a.stop_after,
        force: a.force,
        source_root: a.source_root,
        composed_kernels: a.composed_kernels,
    };
    let bar = progress_bar(!a.json, "encoders");
    let json = a.json;
    let mut on_epoch = |m: &encoders::EpochMetrics| {
        if !json {
            bar.suspend(|| eprintln!("{}", encoders::train::epoch_line(m)));
        }
    };
    let report = encoders::run_train(&p, &bar, &mut on_epoch).context("encoders train")?;
    bar.finish_and_clear();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(0);
    }
    let last = report.history.last();
    let speed = last.map_or(String::new(), |m| format!(", {:.1} steps/s, {:.0} windows/s", m.steps_per_s, m.windows_per_s));
    println!("{} parameters ({} trained), {} training windows{speed}", report.parameters, report.trainable_parameters, report.train_windows);
    if let Some(m) = last {
        if let Some(h) = &m.heldout {
            println!("held-out routes: {}", h.line());
        }
        if let Some(o) = &m.ood {
            println!("zero-shot OOD:   {}", o.line());
        }
    }
    if report.missing_images > 0 {
        println!("{} frames had no readable image (black thumbnails)", report.missing_images);
    }
    if report.finished {
        println!("model written to {}", a.out.display());
    } else {
        println!("stopped after epoch {}; continue with --resume ({}.partial)", last.map_or(0, |m| m.epoch), a.out.display());
    }
    Ok(0)
}

fn eval(a: EvalArgs) -> Result<i32> {
    let r = encoders::run_eval(&a.model, &a.dataset, a.source_root.as_deref()).context("encoders eval")?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        match &r.heldout {
            Some(h) => println!("held-out routes: {}", h.line()),
            None => println!("held-out routes: no windows"),
        }
        match &r.ood {
            Some(o) => println!("zero-shot OOD:   {}", o.line()),
            None => println!("zero-shot OOD:   no out-of-distribution drivers"),
        }
    }
    Ok(0)
}

fn embed(a: EmbedArgs) -> Result<i32> {
    let p = EmbedParams { model: a.model, dataset: a.dataset, out: a.out, windows: a.windows, force: a.force, source_root: a.source_root };
    let r = encoders::run_embed(&p, &progress_bar(!a.json, "embed")).context("encoders embed")?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        let w = if a.windows { format!(", z_b of {} windows", r.windows) } else { String::new() };
        println!(
            "z_p ({} dims) of {} drivers ({} ID, {} OOD){w}, written to {}",
            r.embedding_dim,
            r.drivers,
            r.id_drivers,
            r.ood_drivers,
            r.out.display()
        );
    }
    Ok(0)
}
