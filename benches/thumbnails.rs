//! Thumbnail extraction per image: DCT-scaled decode (what `pdd convert --images thumbnails`
//! does) against a full decode plus the same resize, on 1024x512 synthetic camera frames.
//! Prints the median time per image of each and the ratio.
//!
//! `cargo bench --bench thumbnails`

use pdd::convert::images::{thumbnail, thumbnail_full_decode};
use pdd::synth::{self, SynthConfig, SynthParams};
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let dir = tempfile::tempdir().expect("temp dir");
    let raw = dir.path().join("raw");
    let config = SynthConfig { drivers: 1, image_width: 1024, image_height: 512, duration_scale: 0.2, ..SynthConfig::default() };
    let p = SynthParams { out: raw.clone(), config, ..SynthParams::default() };
    synth::run(&p, &indicatif::ProgressBar::hidden()).expect("synth runs");
    let mut jpegs = Vec::new();
    for route in std::fs::read_dir(raw.join("routes/D01")).expect("routes") {
        let rgb = route.expect("entry").path().join("rgb");
        for f in std::fs::read_dir(rgb).expect("rgb").take(10) {
            jpegs.push(std::fs::read(f.expect("entry").path()).expect("jpeg"));
        }
    }
    for (w, h) in [(64u32, 32u32), (128, 64), (256, 128)] {
        let (mut fast, mut slow) = (Vec::new(), Vec::new());
        for j in &jpegs {
            let t = Instant::now();
            std::hint::black_box(thumbnail(j, w, h).expect("decodes"));
            fast.push(t.elapsed().as_secs_f64() * 1e3);
            let t = Instant::now();
            std::hint::black_box(thumbnail_full_decode(j, w, h).expect("decodes"));
            slow.push(t.elapsed().as_secs_f64() * 1e3);
        }
        let (f, s) = (median(fast), median(slow));
        println!(
            "{} images 1024x512 -> {w}x{h}: DCT-scaled {f:.2} ms, full decode + resize {s:.2} ms per image (median), {:.1}x faster",
            jpegs.len(),
            s / f
        );
    }
}
