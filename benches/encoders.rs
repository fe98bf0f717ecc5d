//! Training speed of the encoders with the default configuration: median step time,
//! steps/s and windows/s of full training steps (both encoders forward and backward, AdamW),
//! and how a step divides between the profile encoder and the route processor; alternating
//! with it, the same step from outside rayon's pool and with candle's composed operations
//! (`Model::use_fused_kernels(false)`, the implementation before the fused kernels).
//!
//! `cargo bench --bench encoders` writes the default 30-driver synthetic PDD first (about a
//! minute); `PDD_BENCH_DATASET=DIR` uses a converted dataset instead, `PDD_BENCH_STEPS`
//! (default 30) sets the number of timed steps. The same step in PyTorch
//! (`benches/encoders_reference.py`, optional: skipped with a message without torch) is timed
//! at the dataset's shapes in the same run; `PDD_BENCH_PYTHON` names its interpreter.

use pdd::dataset::Dataset;
use pdd::encoders::batch::{Corpus, Profiles};
use pdd::encoders::model::{Model, TextSource};
use pdd::encoders::optim::AdamW;
use pdd::encoders::{loss, tokenizer, EncoderConfig};
use std::path::PathBuf;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn dataset(tmp: &std::path::Path) -> PathBuf {
    if let Ok(d) = std::env::var("PDD_BENCH_DATASET") {
        return PathBuf::from(d);
    }
    let hidden = indicatif::ProgressBar::hidden();
    let raw = tmp.join("raw");
    pdd::synth::run(&pdd::synth::SynthParams { out: raw.clone(), ..Default::default() }, &hidden).expect("synth");
    let ds = tmp.join("ds");
    pdd::convert::run(&pdd::convert::ConvertParams { raw, out: ds.clone(), ..Default::default() }, &hidden).expect("convert");
    ds
}

fn main() {
    // As the `pdd` binary does (`CANDLE_NUM_THREADS` overrides it).
    pdd::encoders::kernels::configure_candle_threads();
    let tmp = tempfile::tempdir().expect("tempdir");
    let root = dataset(tmp.path());
    let steps: usize = std::env::var("PDD_BENCH_STEPS").ok().and_then(|s| s.parse().ok()).unwrap_or(30);
    let cfg = EncoderConfig::default();
    let ds = Dataset::open(&root).expect("dataset");
    let splits = pdd::split::compute(&ds, &Default::default()).expect("split");
    let profiles = Profiles::read(&ds).expect("profiles");
    let tok = tokenizer::train(&profiles.texts(&splits.id_drivers).expect("profiles"), cfg.text.vocab_size).expect("tokenizer");
    let t = Instant::now();
    let corpus = Corpus::load(&ds, &profiles, &splits, &cfg, &tok, None).expect("corpus");
    let load_s = t.elapsed().as_secs_f64();
    let dev = candle_core::Device::Cpu;
    let model = Model::new(&cfg, TextSource::Scratch, tok.get_vocab_size(true), corpus.names.len(), &dev).expect("model");
    let mut opt = AdamW::new(model.trainable(), &cfg.train).expect("optimizer");
    let b = cfg.train.batch_size;
    let mut phases: Vec<[f64; 6]> = Vec::new();
    let (mut full, mut text, mut route) = (Vec::new(), Vec::new(), Vec::new());
    let (mut outside, mut composed) = (Vec::new(), Vec::new());
    for i in 0..steps + 3 {
        let start = (i * b) % corpus.train.len().saturating_sub(b).max(1);
        let batch = &corpus.train[start..(start + b).min(corpus.train.len())];
        // On one of rayon's threads, as `pdd encoders train` runs its steps; then, alternating
        // in the same run, the same step from outside rayon's pool, and with candle's composed
        // operations from outside it (the implementation before the fused kernels).
        let (dt, phase) = pdd::encoders::kernels::on_rayon_thread(|| timed_step(&model, &mut opt, &corpus, batch, &cfg));
        let (dt_outside, _) = timed_step(&model, &mut opt, &corpus, batch, &cfg);
        model.use_fused_kernels(false);
        let (dt_composed, _) = timed_step(&model, &mut opt, &corpus, batch, &cfg);
        model.use_fused_kernels(true);
        // The two encoders alone, forward and backward.
        let t = Instant::now();
        let _ = model.profiles(&corpus.id_profiles).expect("z_p").sqr().and_then(|x| x.sum_all()).and_then(|x| x.backward()).expect("text backward");
        let dt_text = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let _ = model
            .windows(&corpus.tensors(batch, &cfg, &dev).expect("batch"))
            .expect("z_b")
            .sqr()
            .and_then(|x| x.sum_all())
            .and_then(|x| x.backward())
            .expect("route backward");
        let dt_route = t.elapsed().as_secs_f64();
        if i >= 3 {
            full.push(dt);
            outside.push(dt_outside);
            composed.push(dt_composed);
            text.push(dt_text);
            route.push(dt_route);
            phases.push(phase);
        }
    }
    let step = median(full);
    let per_epoch = corpus.train.len().div_ceil(b);
    let ids = &corpus.id_profiles;
    println!(
        "encoders, default config: {} training windows ({} per epoch in steps of {b}), {} profiles of {} to {} tokens padded to {}",
        corpus.train.len(),
        per_epoch,
        ids.lengths.len(),
        ids.lengths.iter().min().unwrap_or(&0),
        ids.lengths.iter().max().unwrap_or(&0),
        ids.t
    );
    println!("  data load: {load_s:.2} s");
    println!("  step (median of {steps}): {:.1} ms -> {:.2} steps/s, {:.0} windows/s", step * 1e3, 1.0 / step, b as f64 / step);
    println!(
        "  the same step from outside rayon's pool: {:.1} ms; with candle's composed operations (before the fused kernels): {:.1} ms (medians, alternating)",
        median(outside) * 1e3,
        median(composed) * 1e3
    );
    let names = ["data", "profile encoder forward", "route processor forward", "loss", "backward (both)", "optimizer"];
    let parts: Vec<String> =
        names.iter().enumerate().map(|(j, n)| format!("{n} {:.1}", median(phases.iter().map(|p| p[j]).collect()) * 1e3)).collect();
    println!("  the step's parts (medians, ms): {}", parts.join(", "));
    println!("  profile encoder fwd+bwd: {:.1} ms, route processor fwd+bwd: {:.1} ms (medians)", median(text) * 1e3, median(route) * 1e3);
    println!(
        "  an epoch of training: about {:.0} s; {} epochs: about {:.0} s (evaluation not included)",
        step * per_epoch as f64,
        cfg.train.epochs,
        step * (per_epoch * cfg.train.epochs) as f64
    );
    reference(tmp.path(), &cfg, &corpus, tok.get_vocab_size(true), steps, step);
}

/// One training step on `batch` at the default learning rate: its wall time and its parts
/// (data, profile encoder forward, route processor forward, loss, backward, optimizer).
fn timed_step(model: &Model, opt: &mut AdamW, corpus: &Corpus, batch: &[pdd::encoders::data::Window], cfg: &EncoderConfig) -> (f64, [f64; 6]) {
    let dev = &model.weights.device;
    let t = Instant::now();
    let mut clock = Instant::now();
    let mut lap = || {
        let dt = clock.elapsed().as_secs_f64();
        clock = Instant::now();
        dt
    };
    let windows = corpus.tensors(batch, cfg, dev).expect("batch");
    let labels = corpus.labels(batch);
    let t_data = lap();
    let z_p = model.profiles(&corpus.id_profiles).expect("z_p");
    let t_text = lap();
    let z_b = model.windows(&windows).expect("z_b");
    let t_route = lap();
    let l = loss::info_nce(&z_b, &z_p, &labels, &model.temperature().expect("tau")).expect("loss");
    let t_loss = lap();
    let grads = l.backward().expect("backward");
    let t_backward = lap();
    opt.step(&grads, cfg.train.lr).expect("step");
    let t_opt = lap();
    (t.elapsed().as_secs_f64(), [t_data, t_text, t_route, t_loss, t_backward, t_opt])
}

/// Times the same step in PyTorch (`benches/encoders_reference.py`, run by `PDD_BENCH_PYTHON`,
/// default `python3`) at this dataset's shapes, and prints pdd's ratio to it.
fn reference(tmp: &std::path::Path, cfg: &EncoderConfig, corpus: &Corpus, vocab: usize, steps: usize, pdd_step: f64) {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let shapes = serde_json::json!({
        "vocab": vocab,
        "lengths": corpus.id_profiles.lengths,
        "t": corpus.id_profiles.t,
        "text": cfg.text,
        "route": cfg.route,
        "train": cfg.train,
        "segments": cfg.segments(),
        "embedding_dim": cfg.embedding_dim,
        "temperature": cfg.temperature,
        "features": corpus.names.len(),
        "batch": cfg.train.batch_size,
        "steps": steps,
        "threads": threads,
    });
    let path = tmp.join("shapes.json");
    std::fs::write(&path, shapes.to_string()).expect("shapes file");
    let python = std::env::var("PDD_BENCH_PYTHON").unwrap_or_else(|_| "python3".into());
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/encoders_reference.py");
    let out = match std::process::Command::new(&python).arg(script).arg(&path).output() {
        Ok(o) => o,
        Err(e) => return println!("  PyTorch reference skipped: cannot run {python}: {e}"),
    };
    if !out.status.success() {
        return println!("  PyTorch reference skipped: {}", String::from_utf8_lossy(&out.stderr).trim());
    }
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).expect("the reference prints one JSON object");
    let ms = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
    println!(
        "  PyTorch {} ({} threads), same shapes: step {:.1} ms (profile encoder fwd+bwd {:.1} ms, route processor fwd+bwd {:.1} ms)",
        r["torch"].as_str().unwrap_or("?"),
        r["threads"],
        ms("step_ms"),
        ms("profile_encoder_ms"),
        ms("route_processor_ms")
    );
    println!("  pdd / PyTorch median step: {:.2}x", pdd_step * 1e3 / ms("step_ms"));
}
