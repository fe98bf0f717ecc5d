//! `pdd synth`: writes a realistic synthetic PDD in the exact raw format recordings use.
//!
//! Drivers get latent styles ([`style`]) and questionnaire answers that follow them
//! ([`answers`]); every (driver, route) pair is a closed-loop episode ([`episode`]) of the
//! human driver model and the expert on the route's scripted world ([`scene`]), logged at
//! 5 Hz with a rendered camera frame ([`render`]). Episodes run in parallel; every random
//! draw comes from a stream keyed by (seed, driver, route), so output bytes depend only on
//! the parameters. Output is written to `<out>.partial` and renamed when complete.

pub mod actors;
pub mod answers;
pub mod closed_loop;
pub mod driver;
pub mod episode;
pub mod error;
pub mod expert;
pub mod logger;
pub mod params;
pub mod render;
pub mod scene;
pub mod style;
pub mod traffic;

pub use error::SynthError;
pub use params::{SynthConfig, SynthParams};

use crate::questionnaire::{render_profile_text, Questionnaire};
use crate::raw::{Camera, FrameAnno, ProfileFile, RawLayout, RouteMeta, RAW_FORMAT};
use crate::rng::Rng;
use crate::scenarios::ROUTES;
use crate::staging::{Resume, Staging};
use rayon::prelude::*;
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;
use style::Style;

/// Name of the ground-truth file written beside `profiles/` and `routes/`.
pub use crate::raw::SYNTH_TRUTH_FILE as TRUTH_FILE;

/// What a synth run produced.
#[derive(Debug, Clone, Serialize)]
pub struct SynthReport {
    pub out: PathBuf,
    pub drivers: usize,
    pub routes: usize,
    pub episodes: usize,
    pub frames: u64,
    pub bytes: u64,
    pub elapsed_s: f64,
    pub frames_per_s: f64,
}

/// Ground truth of one synthetic driver (not part of a real recording).
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct DriverTruth {
    pub driver_id: String,
    pub style: Style,
    pub profile_text: String,
}

/// `synth_truth.json`.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct Truth {
    pub generator: String,
    /// The parameters that shape the content (not where it went or how many threads wrote it).
    pub settings: SynthConfig,
    pub drivers: Vec<DriverTruth>,
}

/// One driver's latent style and questionnaire answers.
pub fn driver(seed: u64, index: usize) -> (Style, std::collections::BTreeMap<String, serde_json::Value>) {
    let mut rng = Rng::stream(seed, &[Rng::label("driver"), index as u64]);
    let style = Style::sample(&mut rng);
    let answers = answers::answers(&style, &mut rng);
    (style, answers)
}

fn write_json(path: &Path, value: &impl Serialize) -> Result<u64, SynthError> {
    let mut bytes = serde_json::to_vec_pretty(value).map_err(|cause| SynthError::Json { path: path.into(), cause })?;
    bytes.push(b'\n');
    std::fs::write(path, &bytes).map_err(SynthError::io(path))?;
    Ok(bytes.len() as u64)
}

fn mkdir(path: &Path) -> Result<(), SynthError> {
    std::fs::create_dir_all(path).map_err(SynthError::io(path))
}

/// Generates the dataset described by `params`.
pub fn run(params: &SynthParams, progress: &indicatif::ProgressBar) -> Result<SynthReport, SynthError> {
    params.check()?;
    let c = &params.config;
    let start = Instant::now();
    let staging = Staging::start(&params.out, params.force, Resume::No)?;
    let tmp = staging.tmp.clone();
    let layout = RawLayout::new(&tmp);
    mkdir(&layout.profiles_dir())?;
    let bytes = AtomicU64::new(0);
    let frames = AtomicU64::new(0);

    let questionnaire = Questionnaire::builtin();
    let ids = c.driver_ids();
    let mut truth = Vec::new();
    let mut styles = Vec::new();
    for (i, id) in ids.iter().enumerate() {
        let (style, answers) = driver(c.seed, i);
        debug_assert!(questionnaire.validate(&answers).is_empty());
        let profile = ProfileFile { driver_id: id.clone(), questionnaire: questionnaire.id.clone(), answers, extra: Default::default() };
        bytes.fetch_add(write_json(&layout.profile(id), &profile)?, Ordering::Relaxed);
        truth.push(DriverTruth { driver_id: id.clone(), style: style.clone(), profile_text: render_profile_text(&profile.answers) });
        styles.push(style);
    }

    let worlds: Vec<scene::World> = ROUTES.iter().enumerate().map(|(ri, r)| scene::build(r, ri, c.seed, c.duration_scale)).collect();
    let jobs: Vec<(usize, usize)> = (0..ids.len()).flat_map(|d| (0..ROUTES.len()).map(move |r| (d, r))).collect();
    progress.set_length(jobs.len() as u64);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(params.jobs).build().map_err(|e| SynthError::Threads(e.to_string()))?;
    pool.install(|| {
        jobs.par_iter().try_for_each(|&(di, ri)| -> Result<(), SynthError> {
            let (n, b) = write_episode(c, &layout, &ids[di], di, &styles[di], ri, &worlds[ri])?;
            frames.fetch_add(n, Ordering::Relaxed);
            bytes.fetch_add(b, Ordering::Relaxed);
            progress.inc(1);
            Ok(())
        })
    })?;

    let truth = Truth { generator: format!("pdd synth {}", env!("CARGO_PKG_VERSION")), settings: c.clone(), drivers: truth };
    bytes.fetch_add(write_json(&tmp.join(TRUTH_FILE), &truth)?, Ordering::Relaxed);
    staging.finish()?;
    progress.finish_and_clear();
    let elapsed_s = start.elapsed().as_secs_f64();
    let frames = frames.into_inner();
    Ok(SynthReport {
        out: params.out.clone(),
        drivers: ids.len(),
        routes: ROUTES.len(),
        episodes: jobs.len(),
        frames,
        bytes: bytes.into_inner(),
        elapsed_s,
        frames_per_s: frames as f64 / elapsed_s.max(1e-9),
    })
}

/// Simulates and writes one (driver, route) episode; returns (frames, bytes).
fn write_episode(
    c: &SynthConfig,
    layout: &RawLayout,
    driver_id: &str,
    driver_index: usize,
    style: &Style,
    route_index: usize,
    world: &scene::World,
) -> Result<(u64, u64), SynthError> {
    let spec = &ROUTES[route_index];
    let dir = layout.route_dir(driver_id, spec.route_id);
    mkdir(&dir.join("rgb"))?;
    mkdir(&dir.join("anno"))?;
    let mut extra = serde_json::Map::new();
    extra.insert("generator".into(), format!("pdd synth {}", env!("CARGO_PKG_VERSION")).into());
    let meta = RouteMeta {
        format: RAW_FORMAT.into(),
        driver_id: driver_id.into(),
        route_id: spec.route_id.into(),
        scenario: spec.scenario.into(),
        scenario_type: spec.scenario_type.as_str().into(),
        town: "Town12".into(),
        weather: spec.weather.into(),
        fps: c.fps,
        camera: Camera { width: c.image_width, height: c.image_height, fov_deg: c.fov_deg },
        extra,
    };
    let mut bytes = write_json(&RawLayout::route_json(&dir), &meta)?;
    let rng = episode::driver_rng(c.seed, driver_index, route_index);
    let camera = episode::CameraSpec { width: c.image_width, height: c.image_height, fov_deg: c.fov_deg };
    let mut jpeg = Vec::new();
    let frames = episode::run(world, spec.weather, style, &c.expert, rng, c.fps, camera, |anno: &FrameAnno, rgb: &[u8]| {
        let idx = anno.frame as usize;
        let img_path = RawLayout::rgb(&dir, idx);
        jpeg.clear();
        let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, c.jpeg_quality);
        image::ImageEncoder::write_image(enc, rgb, c.image_width, c.image_height, image::ExtendedColorType::Rgb8)
            .map_err(|cause| SynthError::Image { path: img_path.clone(), cause })?;
        std::fs::write(&img_path, &jpeg).map_err(SynthError::io(&img_path))?;
        let anno_path = RawLayout::anno(&dir, idx, c.gzip);
        let json = serde_json::to_vec(anno).map_err(|cause| SynthError::Json { path: anno_path.clone(), cause })?;
        let written = if c.gzip {
            let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
            gz.write_all(&json).map_err(SynthError::io(&anno_path))?;
            let data = gz.finish().map_err(SynthError::io(&anno_path))?;
            std::fs::write(&anno_path, &data).map_err(SynthError::io(&anno_path))?;
            data.len()
        } else {
            std::fs::write(&anno_path, &json).map_err(SynthError::io(&anno_path))?;
            json.len()
        };
        bytes += (jpeg.len() + written) as u64;
        Ok::<(), SynthError>(())
    })?;
    Ok((frames as u64, bytes))
}
