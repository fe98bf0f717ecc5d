//! Training speed of the encoders with the default configuration: median step time,
//! steps/s and windows/s of full training steps (both encoders forward and backward, AdamW),
//! and how a step divides between the profile encoder and the route processor.
//!
//! `cargo bench --bench encoders` writes the default 30-driver synthetic PDD first (about a
//! minute); `PDD_BENCH_DATASET=DIR` uses a converted dataset instead, `PDD_BENCH_STEPS`
//! (default 30) sets the number of timed steps.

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
    let (mut full, mut text, mut route) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..steps + 3 {
        let start = (i * b) % corpus.train.len().saturating_sub(b).max(1);
        let batch = &corpus.train[start..(start + b).min(corpus.train.len())];
        let t = Instant::now();
        let z_p = model.profiles(&corpus.id_profiles).expect("z_p");
        let z_b = model.windows(&corpus.tensors(batch, &cfg, &dev).expect("batch")).expect("z_b");
        let l = loss::info_nce(&z_b, &z_p, &corpus.labels(batch), &model.temperature().expect("tau")).expect("loss");
        let grads = l.backward().expect("backward");
        opt.step(&grads, cfg.train.lr).expect("step");
        let dt = t.elapsed().as_secs_f64();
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
            text.push(dt_text);
            route.push(dt_route);
        }
    }
    let step = median(full);
    let per_epoch = corpus.train.len().div_ceil(b);
    println!(
        "encoders, default config: {} training windows ({} per epoch in steps of {b}), {} profile tokens per step",
        corpus.train.len(),
        per_epoch,
        corpus.id_profiles.ids.len()
    );
    println!("  data load: {load_s:.2} s");
    println!("  step (median of {steps}): {:.1} ms -> {:.2} steps/s, {:.0} windows/s", step * 1e3, 1.0 / step, b as f64 / step);
    println!("  profile encoder fwd+bwd: {:.1} ms, route processor fwd+bwd: {:.1} ms (medians)", median(text) * 1e3, median(route) * 1e3);
    println!(
        "  an epoch of training: about {:.0} s; {} epochs: about {:.0} s (evaluation not included)",
        step * per_epoch as f64,
        cfg.train.epochs,
        step * (per_epoch * cfg.train.epochs) as f64
    );
}
