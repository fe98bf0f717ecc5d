//! Benchmark of `pdd synth`: wall time and frames written per second for the default
//! 30-driver dataset (target: under 2 minutes on 2 cores), plus a full-resolution
//! 1024x512 run on fewer drivers. Prints medians over the runs.
//!
//! `cargo bench --bench synth` (env: PDD_BENCH_RUNS, default 3; PDD_BENCH_DRIVERS, default 30).

use pdd::synth::{self, SynthConfig, SynthParams};
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn bench(label: &str, params: SynthParams, runs: usize) {
    let mut secs = Vec::new();
    let mut fps = Vec::new();
    let mut last = None;
    for i in 0..runs {
        // A fresh folder per run; deleting the previous output is not part of the timing.
        let run = SynthParams { out: params.out.join(format!("run{i}")), ..params.clone() };
        let t = Instant::now();
        let report = synth::run(&run, &indicatif::ProgressBar::hidden()).expect("synth runs");
        secs.push(t.elapsed().as_secs_f64());
        fps.push(report.frames_per_s);
        std::fs::remove_dir_all(&run.out).expect("remove bench output");
        last = Some(report);
    }
    let r = last.expect("at least one run");
    println!(
        "{label}: {} drivers, {} episodes, {} frames, {:.1} MB; median {:.2} s over {runs} runs ({:.0} frames/s, min {:.2} s, max {:.2} s)",
        r.drivers,
        r.episodes,
        r.frames,
        r.bytes as f64 / 1e6,
        median(secs.clone()),
        median(fps),
        secs.iter().cloned().fold(f64::INFINITY, f64::min),
        secs.iter().cloned().fold(0.0, f64::max),
    );
}

fn main() {
    let runs: usize = std::env::var("PDD_BENCH_RUNS").ok().and_then(|v| v.parse().ok()).unwrap_or(3);
    let drivers: usize = std::env::var("PDD_BENCH_DRIVERS").ok().and_then(|v| v.parse().ok()).unwrap_or(30);
    let dir = tempfile::tempdir().expect("temp dir");
    println!("threads: {}", rayon::current_num_threads());
    let default =
        SynthParams { out: dir.path().join("default"), config: SynthConfig { drivers, ..SynthConfig::default() }, ..SynthParams::default() };
    bench("default 256x128", default, runs);
    let full = SynthParams {
        out: dir.path().join("full"),
        config: SynthConfig { drivers: 1, image_width: 1024, image_height: 512, ..SynthConfig::default() },
        ..SynthParams::default()
    };
    bench("full-resolution 1024x512", full, runs);
}
