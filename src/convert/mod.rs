//! `pdd convert`: raw PDD into a validated, Hive-partitioned Parquet dataset.
//!
//! Routes are read and checked in parallel ([`read`]), normalized into the shared records
//! ([`crate::record`]), and written as one Parquet file per table and route ([`write`]).
//! Bad input becomes a diagnostic and never takes valid frames with it. Everything is
//! written to `<out>.partial`; the manifest goes last and the folder is renamed when
//! complete, so an interrupted run never looks finished, and a rerun resumes it
//! ([`progress`]).
//!
//! Sources: `pdd-raw` ([`read`]), `dmw-metric` roll-outs ([`metric`]), the public
//! release's layout ([`release`]) and PDM-Lite training data ([`pdm_lite`]); what they leave
//! to infer is inferred in [`rate`] and [`stride`], and [`resample`] and [`derive_actions`]
//! apply `--resample` and `--derive-actions`.

pub mod columns;
pub mod derive_actions;
pub mod diagnostics;
pub mod drivers;
pub mod error;
pub mod images;
pub mod inspect;
pub mod merge;
pub mod metric;
pub mod params;
pub mod pdm_lite;
pub mod progress;
pub mod rate;
pub mod read;
pub mod release;
pub mod resample;
pub mod source_file;
pub mod source_root;
pub mod stride;
pub mod validate;
pub mod write;

pub use diagnostics::{Action, Diagnostic};
pub use error::ConvertError;
pub use params::{ConvertConfig, ConvertParams, ImageMode, SourceKind};

use crate::questionnaire::Questionnaire;
use crate::staging::{Resume, Staging};
use columns::RouteRow;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use write::FileEntry;

/// Format tag of a converted dataset.
pub const DATASET_FORMAT: &str = "pdd-dataset/1";
/// Version of the table schemas.
pub const SCHEMA_VERSION: u32 = 1;

/// Row counts of a dataset.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    pub drivers: u64,
    pub routes: u64,
    pub frames: u64,
    pub actors: u64,
    pub signals: u64,
    pub rejected_routes: u64,
    pub rejected_frames: u64,
    pub diagnostics: u64,
    /// How many of the diagnostics are [`Action::Info`] records (what was inferred), not
    /// problems with the input.
    #[serde(default)]
    pub info: u64,
}

impl Counts {
    /// Counts the final (sorted, deduplicated) diagnostics: all of them, the rejected frames
    /// and the info records.
    pub fn tally(&mut self, diags: &[Diagnostic]) {
        self.rejected_frames = diags.iter().filter(|d| d.action == Action::FrameRejected).count() as u64;
        self.diagnostics = diags.len() as u64;
        self.info = diags.iter().filter(|d| !d.action.is_problem()).count() as u64;
    }

    /// The diagnostics that report a problem with the input (exit code 1 when any).
    pub fn problems(&self) -> u64 {
        self.diagnostics - self.info
    }
}

/// `manifest.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub schema_version: u32,
    pub pdd_version: String,
    /// The folder convert read, absolute (see [`source_root`]).
    pub source_root: String,
    /// The same folder relative to the dataset's own, where both sit under one named parent
    /// and that is shorter; a dataset moved with its raw folder finds it through this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source_root_relative: Option<String>,
    pub source_kind: String,
    pub image_mode: ImageMode,
    pub counts: Counts,
    pub files: Vec<FileEntry>,
    pub diagnostics_summary: BTreeMap<Action, usize>,
    /// Set on the output of `--shard K/N`; `pdd merge` combines the shards.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<ShardInfo>,
}

/// Which part of a sharded conversion a dataset holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardInfo {
    /// 1-based shard number.
    pub index: usize,
    pub count: usize,
}

/// What a convert run did.
#[derive(Debug, Clone, Serialize)]
pub struct ConvertReport {
    pub out: std::path::PathBuf,
    pub counts: Counts,
    pub diagnostics_summary: BTreeMap<Action, usize>,
    /// The first diagnostics, for the summary (all are in diagnostics.jsonl).
    pub first_diagnostics: Vec<Diagnostic>,
    pub elapsed_s: f64,
    pub frames_per_s: f64,
}

/// Hive partition folder of a route in table `table`.
pub fn partition(table: &str, driver_id: &str, route_id: &str) -> String {
    format!("{table}/driver_id={driver_id}/route_id={route_id}/part-0.parquet")
}

/// What a raw PDD root is, for errors about a folder that is not one.
pub const RAW_ROOT: &str = "a raw PDD root (profiles/ and routes/, as `pdd synth` writes them)";

/// The error for input folder `dir` that is not `expected` (it lacks `lacking`).
pub(crate) fn wrong_kind(dir: &std::path::Path, lacking: &str, expected: &str) -> ConvertError {
    ConvertError::Common(crate::error::CommonError::WrongKind {
        path: dir.to_path_buf(),
        what: crate::files::what_it_is(dir, lacking),
        expected: expected.into(),
    })
}

/// Converts `params.raw` into `params.out`.
pub fn run(params: &ConvertParams, progress: &indicatif::ProgressBar) -> Result<ConvertReport, ConvertError> {
    params.check()?;
    let c = &params.config;
    if c.source == SourceKind::Auto {
        let (source, _) = inspect::detect(&params.raw)?;
        return run(&ConvertParams { config: ConvertConfig { source, ..c.clone() }, ..params.clone() }, progress);
    }
    let start = std::time::Instant::now();
    let root = &params.raw;
    if !root.is_dir() || (c.source == SourceKind::PddRaw && !root.join("routes").is_dir()) {
        let expected = if c.source == SourceKind::PddRaw { RAW_ROOT } else { "a folder of recordings for `--source`" };
        return Err(wrong_kind(root, "routes/ folder", expected));
    }
    let mut diags = Vec::new();
    let all_routes = match c.source {
        SourceKind::PddRaw => read::discover(root, &mut diags).map_err(ConvertError::io(root.join("routes")))?,
        SourceKind::DmwMetric => metric::discover(root).map_err(ConvertError::io(root))?,
        SourceKind::PddRelease => release::discover(root).map_err(ConvertError::io(root))?,
        SourceKind::PdmLite => pdm_lite::discover(root, c.driver.as_deref()).map_err(ConvertError::io(root))?,
        SourceKind::Auto => unreachable!("run resolves --source auto first"),
    };
    if all_routes.is_empty() && diags.is_empty() {
        let what = match crate::files::folder_kind(root) {
            Some(kind) if kind != crate::files::RAW_ROOT_KIND => format!("is {kind}"),
            Some(kind) if c.source != SourceKind::PddRaw => format!("is {kind}, which `--source pdd-raw` (the default) reads"),
            _ => "holds no recordings".into(),
        };
        return Err(ConvertError::NoRecordings { path: root.clone(), what, kind: c.source.as_str(), layout: c.source.layout() });
    }
    // Without --force, a rerun continues an interrupted one.
    let resume = if params.force { Resume::No } else { Resume::IfInterrupted };
    let staging = Staging::start(&params.out, params.force, resume)?;
    let tmp = staging.tmp.clone();
    // Drivers with logs are judged on every route folder, so shards agree on them.
    let mut driver_ids: Vec<String> = all_routes.iter().map(|r| r.driver_id.clone()).collect();
    driver_ids.sort();
    driver_ids.dedup();
    let routes: Vec<read::RouteSource> = match params.shard {
        Some((k, n)) => all_routes.into_iter().enumerate().filter(|(i, _)| i % n == k - 1).map(|(_, r)| r).collect(),
        None => all_routes,
    };
    progress.set_length(routes.len() as u64);
    let mut route_rows = Vec::new();
    let mut files = Vec::new();
    let mut counts = Counts::default();
    for res in convert_routes(params, &tmp, &routes, progress, start)? {
        let progress::RouteDone { row, files: f, diagnostics: d, rows: [frames, actors, signals], .. } = res?;
        match row {
            Some(row) => route_rows.push(row),
            None => counts.rejected_routes += 1,
        }
        files.extend(f);
        diags.extend(d);
        counts.frames += frames;
        counts.actors += actors;
        counts.signals += signals;
    }
    let driver_ids = write_drivers(params, &tmp, driver_ids, &mut diags, &mut files)?;
    // A synthetic PDD's ground truth travels with the dataset: the synthetic world and its
    // re-rendered camera then never need the source folder.
    let truth = root.join(crate::raw::SYNTH_TRUTH_FILE);
    if truth.is_file() {
        let bytes = std::fs::read(&truth).map_err(ConvertError::io(&truth))?;
        files.push(write::write_atomic(&tmp, crate::raw::SYNTH_TRUTH_FILE, &bytes, 0)?);
    }
    let batch = columns::routes_batch(&route_rows).map_err(|cause| ConvertError::Arrow { table: "routes", cause })?;
    files.push(write::write_parquet(&tmp, "routes.parquet", &batch)?);

    diags.sort();
    diags.dedup();
    counts.drivers = driver_ids.len() as u64;
    counts.routes = route_rows.len() as u64;
    counts.tally(&diags);
    if params.strict && counts.problems() > 0 {
        staging.abandon()?;
        let first: Vec<String> = diags
            .iter()
            .filter(|d| d.action.is_problem())
            .take(5)
            .map(|d| format!("{} frame {:?} field {:?}: {}", d.path, d.frame, d.field, d.reason))
            .collect();
        return Err(ConvertError::Strict(counts.problems() as usize, first.join("; ")));
    }
    remove_leftovers(&tmp, &files)?;
    let summary = diagnostics::summary(&diags);
    let (source_root, source_root_relative) = source_root::record(root, &params.out, params.relocation.as_ref());
    let head = Manifest {
        format: DATASET_FORMAT.into(),
        schema_version: SCHEMA_VERSION,
        pdd_version: env!("CARGO_PKG_VERSION").into(),
        source_root,
        source_root_relative,
        source_kind: c.source.as_str().into(),
        image_mode: c.images,
        counts: counts.clone(),
        files: Vec::new(),
        diagnostics_summary: BTreeMap::new(),
        shard: params.shard.map(|(index, count)| ShardInfo { index, count }),
    };
    finish_dataset(&tmp, &diags, files, head)?;
    staging.finish()?;
    progress.finish_and_clear();
    let elapsed_s = start.elapsed().as_secs_f64();
    Ok(ConvertReport {
        out: params.out.clone(),
        frames_per_s: counts.frames as f64 / elapsed_s.max(1e-9),
        counts,
        diagnostics_summary: summary,
        first_diagnostics: diags.into_iter().take(10).collect(),
        elapsed_s,
    })
}

/// Reads, checks and writes every route in parallel (on `params.jobs` threads), or takes a
/// route an interrupted run finished from its marker.
fn convert_routes(
    params: &ConvertParams,
    tmp: &std::path::Path,
    routes: &[read::RouteSource],
    progress: &indicatif::ProgressBar,
    start: std::time::Instant,
) -> Result<Vec<Result<progress::RouteDone, ConvertError>>, ConvertError> {
    use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
    let hints = metric::RunHints::of(&params.config)?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(params.jobs).build().map_err(|e| ConvertError::Threads(e.to_string()))?;
    let done_routes = AtomicUsize::new(0);
    let frames_done = AtomicU64::new(0);
    Ok(pool.install(|| {
        routes
            .par_iter()
            .map(|src| {
                let done = convert_route(params, tmp, src, &hints, &done_routes)?;
                done_routes.fetch_add(1, Ordering::SeqCst);
                let total = frames_done.fetch_add(done.rows[0], Ordering::Relaxed) + done.rows[0];
                progress.set_message(format!("convert: {total} frames, {:.0} frames/s", total as f64 / start.elapsed().as_secs_f64().max(1e-9)));
                progress.inc(1);
                Ok(done)
            })
            .collect()
    }))
}

/// One route: the marker of an interrupted run that finished it (when its source files are
/// unchanged), else read, checked, written and marked done.
fn convert_route(
    params: &ConvertParams,
    tmp: &std::path::Path,
    src: &read::RouteSource,
    hints: &metric::RunHints,
    done_routes: &std::sync::atomic::AtomicUsize,
) -> Result<progress::RouteDone, ConvertError> {
    let (c, root) = (&params.config, &params.raw);
    let (d, r) = (&src.driver_id, &src.route_id);
    let settings = format!(
        "images={} thumb={}x{} scenario={:?} routes={:?} derive_actions={} resample={:?} driver={:?}",
        c.images.as_str(),
        c.thumb_width,
        c.thumb_height,
        c.scenario,
        c.routes_file,
        c.derive_actions,
        c.resample,
        c.driver
    );
    let route_dir = root.join(&src.rel_dir);
    if let Some(done) = progress::load(tmp, d, r, || progress::fingerprint(&route_dir, &settings)) {
        return Ok(done);
    }
    if params.interrupt_after_routes.is_some_and(|n| done_routes.load(std::sync::atomic::Ordering::SeqCst) >= n) {
        return Err(ConvertError::Interrupted(done_routes.load(std::sync::atomic::Ordering::SeqCst)));
    }
    let opts = read::ImageOptions { mode: c.images, thumb_width: c.thumb_width, thumb_height: c.thumb_height };
    let mut data = match c.source {
        SourceKind::PddRaw => read::read_route(root, d, r, opts),
        SourceKind::DmwMetric => metric::read_run(root, src, hints),
        SourceKind::PddRelease => release::read(root, src, hints),
        SourceKind::PdmLite => pdm_lite::read(root, src, hints),
        SourceKind::Auto => unreachable!("run resolves --source auto first"),
    };
    if let Some(hz) = c.resample {
        data.inferred.source_fps = resample::apply(&mut data, hz);
    }
    if let (true, Some(fps)) = (c.derive_actions, data.meta.as_ref().map(|m| m.fps)) {
        let filled = derive_actions::fill(&mut data.frames, fps, &crate::kinematics::VehicleParams::default());
        if filled > 0 {
            data.inferred.actions_derived = true;
            let reason = format!("--derive-actions: throttle, brake and steer of {filled} frames derived from the logged speed and yaw");
            data.diagnostics.push(Diagnostic::new(&src.rel_dir, None, Some("throttle"), reason, Action::Info));
        }
    }
    // A fresh route's fingerprint comes from the stamps its reader took.
    let fingerprint = match &data.source_files {
        Some(seen) => progress::fingerprint_of(&route_dir, &settings, seen),
        None => progress::fingerprint(&route_dir, &settings),
    };
    let (row, files, diagnostics, rows) = write_route(tmp, data, c.images)?;
    let done = progress::RouteDone { fingerprint, row, files, diagnostics, rows };
    progress::save(tmp, d, r, &done).map_err(ConvertError::io(progress::marker_path(tmp, d, r)))?;
    Ok(done)
}

/// Reads the questionnaires, notes drivers with logs but none and questionnaires without
/// logs, and writes `drivers.parquet`; returns every driver id, sorted.
fn write_drivers(
    params: &ConvertParams,
    tmp: &std::path::Path,
    mut driver_ids: Vec<String>,
    diags: &mut Vec<Diagnostic>,
    files: &mut Vec<FileEntry>,
) -> Result<Vec<String>, ConvertError> {
    let c = &params.config;
    let q = Questionnaire::builtin();
    let drivers::Profiles { by_driver: profiles, shown: folder } = drivers::read_profiles(&params.raw, c.profiles.as_deref(), &q, diags);
    // Roll-out runs have no questionnaires of their own: only pdd's raw layout expects one
    // per driver.
    for d in driver_ids.iter().filter(|_| c.source == SourceKind::PddRaw) {
        if !profiles.contains_key(d) {
            diags.push(Diagnostic::new(format!("{folder}/{d}.json"), None, None, "driver has logs but no questionnaire", Action::DriverIncomplete));
        }
    }
    for d in profiles.keys() {
        if !driver_ids.contains(d) {
            diags.push(Diagnostic::new(format!("{folder}/{d}.json"), None, None, "questionnaire without logs", Action::DriverIncomplete));
            driver_ids.push(d.clone());
        }
    }
    driver_ids.sort();
    let batch = drivers::drivers_batch(&q, &driver_ids, &profiles).map_err(|cause| ConvertError::Arrow { table: "drivers", cause })?;
    files.push(write::write_parquet(tmp, "drivers.parquet", &batch)?);
    Ok(driver_ids)
}

/// What a resumed run may find that is not part of the dataset: partition files of routes
/// that are gone from the source, temporary files a killed run left, and the resume markers.
fn remove_leftovers(tmp: &std::path::Path, files: &[FileEntry]) -> Result<(), ConvertError> {
    let listed: std::collections::BTreeSet<&str> = files.iter().map(|f| f.path.as_str()).collect();
    for table in ["frames", "actors", "signals", "images"] {
        for path in walk_files(&tmp.join(table)) {
            let rel = path.strip_prefix(tmp).map(|p| p.to_string_lossy().replace('\\', "/")).unwrap_or_default();
            if !listed.contains(rel.as_str()) {
                std::fs::remove_file(&path).map_err(ConvertError::io(&path))?;
            }
        }
    }
    for entry in std::fs::read_dir(tmp).map_err(ConvertError::io(tmp))?.flatten() {
        if entry.path().extension().is_some_and(|x| x == "tmp") {
            std::fs::remove_file(entry.path()).map_err(ConvertError::io(entry.path()))?;
        }
    }
    let markers = tmp.join(progress::PROGRESS_DIR);
    if markers.exists() {
        std::fs::remove_dir_all(&markers).map_err(ConvertError::io(&markers))?;
    }
    Ok(())
}

fn walk_files(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p)
            } else {
                out.push(p)
            }
        }
    }
    out
}

/// Writes a dataset's `diagnostics.jsonl` and `manifest.json` into the staging folder
/// (the manifest last) and returns the manifest.
pub(crate) fn finish_dataset(
    tmp: &std::path::Path,
    diags: &[Diagnostic],
    mut files: Vec<FileEntry>,
    head: Manifest,
) -> Result<Manifest, ConvertError> {
    let mut jsonl = Vec::new();
    for d in diags {
        serde_json::to_writer(&mut jsonl, d).expect("diagnostics serialize");
        jsonl.push(b'\n');
    }
    files.push(write::write_atomic(tmp, "diagnostics.jsonl", &jsonl, diags.len() as u64)?);
    files.sort_by(|a, b| a.path.cmp(&b.path));
    let manifest = Manifest { files, diagnostics_summary: diagnostics::summary(diags), ..head };
    let mut bytes = serde_json::to_vec_pretty(&manifest).expect("manifest serializes");
    bytes.push(b'\n');
    write::write_atomic(tmp, "manifest.json", &bytes, 0)?;
    Ok(manifest)
}

/// Where a route's actions come from: `logged` (every frame has throttle, brake and steer),
/// `derived` (`--derive-actions` filled some), `none` (no frame has them) or `partial`.
fn action_source(frames: &[crate::record::FrameRecord], derived: bool) -> &'static str {
    let complete = frames.iter().filter(|r| r.throttle.is_some() && r.brake.is_some() && r.steer.is_some()).count();
    match (derived, complete) {
        (true, _) => "derived",
        (false, n) if n == frames.len() => "logged",
        (false, 0) => "none",
        _ => "partial",
    }
}

/// Writes the three partition files of one route; returns its routes row (None when rejected).
fn write_route(
    tmp: &std::path::Path,
    data: read::RouteData,
    mode: ImageMode,
) -> Result<(Option<RouteRow>, Vec<FileEntry>, Vec<Diagnostic>, [u64; 3]), ConvertError> {
    let (Some(meta), false) = (data.meta.as_ref(), data.frames.is_empty()) else {
        return Ok((None, Vec::new(), data.diagnostics, [0; 3]));
    };
    let (d, r) = (&data.driver_id, &data.route_id);
    let mut files = Vec::new();
    let fb = columns::frames_batch(&data.frames).map_err(|cause| ConvertError::Arrow { table: "frames", cause })?;
    files.push(write::write_parquet(tmp, &partition("frames", d, r), &fb)?);
    let ab = columns::actors_batch(&data.actors).map_err(|cause| ConvertError::Arrow { table: "actors", cause })?;
    files.push(write::write_parquet(tmp, &partition("actors", d, r), &ab)?);
    let sb = columns::signals_batch(&data.signals).map_err(|cause| ConvertError::Arrow { table: "signals", cause })?;
    files.push(write::write_parquet(tmp, &partition("signals", d, r), &sb)?);
    if mode != ImageMode::Ref {
        let column = if mode == ImageMode::Thumbnails { "thumbnail_rgb" } else { "jpeg" };
        let ib = columns::images_batch(&data.images, column).map_err(|cause| ConvertError::Arrow { table: "images", cause })?;
        files.push(write::write_parquet(tmp, &partition("images", d, r), &ib)?);
    }
    let (first, last) = (data.frames.first().expect("non-empty"), data.frames.last().expect("non-empty"));
    let row = RouteRow {
        driver_id: d.clone(),
        route_id: r.clone(),
        scenario: Some(meta.scenario.clone()).filter(|s| !s.is_empty()),
        scenario_type: Some(meta.scenario_type.clone()).filter(|t| !t.is_empty()),
        town: Some(meta.town.clone()).filter(|t| !t.is_empty()),
        weather: Some(meta.weather.clone()).filter(|w| !w.is_empty()),
        fps: meta.fps,
        n_frames: data.frames.len() as i64,
        duration_s: last.timestamp_s - first.timestamp_s + 1.0 / meta.fps.max(1e-9),
        camera_width: Some(i64::from(meta.camera.width)).filter(|w| *w > 0),
        camera_height: Some(i64::from(meta.camera.height)).filter(|h| *h > 0),
        camera_fov_deg: Some(meta.camera.fov_deg).filter(|f| *f > 0.0),
        source_path: data.rel_dir.clone(),
        action_source: action_source(&data.frames, data.inferred.actions_derived).into(),
        fps_source: data.inferred.fps_source.as_str().into(),
        source_fps: data.inferred.source_fps,
        box_stride: data.inferred.box_stride,
        image_stride: data.inferred.image_stride,
        ego_extent_m: data.inferred.ego_extent_m,
        logged_status: data.logged_score.as_ref().and_then(|s| s.status.clone()),
        logged_driving_score: data.logged_score.as_ref().and_then(|s| s.driving_score),
        logged_route_completion_pct: data.logged_score.as_ref().and_then(|s| s.route_completion_pct),
        logged_infraction_penalty: data.logged_score.as_ref().and_then(|s| s.infraction_penalty),
    };
    let n = [data.frames.len() as u64, data.actors.len() as u64, data.signals.len() as u64];
    Ok((Some(row), files, data.diagnostics, n))
}
