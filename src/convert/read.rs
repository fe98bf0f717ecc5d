//! Reading one raw route: `route.json`, every frame annotation and the image references,
//! with every check the converter makes. Problems become diagnostics; valid frames keep
//! flowing. This is the only place (with `synth`) that parses raw JSON.

use super::columns::ImageRow;
use super::diagnostics::{Action, Diagnostic};
use super::images;
use super::params::ImageMode;
use super::source_file::{self, list_with_links, SourceFiles, Stamp};
use crate::raw::{FrameAnno, RouteMeta, RAW_FORMAT};
use crate::record::{actors_of, signals_of, ActorRecord, FrameRecord, SignalRecord};
use std::io::Read;
use std::path::{Path, PathBuf};

/// Timestamps may deviate from `frame / fps` by this much before it is reported (s).
pub const TIMING_TOLERANCE_S: f64 = 0.05;

/// A route read from the raw root.
#[derive(Debug)]
pub struct RouteData {
    pub driver_id: String,
    pub route_id: String,
    /// Folder relative to the raw root.
    pub rel_dir: String,
    pub meta: Option<RouteMeta>,
    pub frames: Vec<FrameRecord>,
    pub actors: Vec<ActorRecord>,
    pub signals: Vec<SignalRecord>,
    /// Thumbnails or JPEG bytes, in the modes that store them.
    pub images: Vec<ImageRow>,
    pub diagnostics: Vec<Diagnostic>,
    /// What the reader learnt of the route folder's files, for the resume fingerprint
    /// (`None` for sources that fingerprint by stat-ing their folder).
    pub source_files: Option<SourceFiles>,
    /// What the reader inferred rather than read (columns of the routes row).
    pub inferred: Inferred,
    /// The leaderboard's score of the route where the recording carries it (`pdm-lite`).
    pub logged_score: Option<LoggedScore>,
}

/// A route's score as the leaderboard recorded it (`results.json.gz`: `status`, `scores`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoggedScore {
    pub status: Option<String>,
    /// `score_composed`: the driving score (0-100).
    pub driving_score: Option<f64>,
    /// `score_route`: route completion (%).
    pub route_completion_pct: Option<f64>,
    /// `score_penalty`: the infraction multiplier.
    pub infraction_penalty: Option<f64>,
}

/// Where a route's frame rate came from (the routes table's `fps_source`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum FpsSource {
    /// Written in the route's `route.json`.
    #[default]
    Stated,
    /// From the metric log's motion ([`super::rate`]).
    Inferred,
    /// Neither: [`super::metric::DEFAULT_FPS`].
    Assumed,
}

impl FpsSource {
    pub fn as_str(self) -> &'static str {
        match self {
            FpsSource::Stated => "stated",
            FpsSource::Inferred => "inferred",
            FpsSource::Assumed => "assumed",
        }
    }
}

/// What a reader inferred of a route from its files ([`super::rate`], [`super::stride`],
/// the ego boxes), recorded in its routes row.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Inferred {
    pub fps_source: FpsSource,
    /// Box file n holds step n x this (release runs with box files).
    pub box_stride: Option<i64>,
    /// Image file n holds step n x this (release runs with images).
    pub image_stride: Option<i64>,
    /// The ego's bounding-box half extents (m), from the metric log or the ego boxes.
    pub ego_extent_m: Option<[f64; 3]>,
    /// `--derive-actions` filled some frames' actions.
    pub actions_derived: bool,
    /// The logged rate where `--resample` changed it (Hz).
    pub source_fps: Option<f64>,
}

impl RouteData {
    /// A route with nothing read yet.
    pub fn empty(driver_id: &str, route_id: &str, rel_dir: &str) -> Self {
        RouteData {
            driver_id: driver_id.into(),
            route_id: route_id.into(),
            rel_dir: rel_dir.into(),
            meta: None,
            frames: Vec::new(),
            actors: Vec::new(),
            signals: Vec::new(),
            images: Vec::new(),
            diagnostics: Vec::new(),
            source_files: None,
            inferred: Inferred::default(),
            logged_score: None,
        }
    }
}

/// The folders below `root` (itself included, at most `max_depth` levels down) for which
/// `is_run` holds, not looking inside them, with their paths relative to `root` (`/`
/// separated; empty for the root itself), sorted.
pub fn find_runs(root: &Path, max_depth: usize, is_run: impl Fn(&Path) -> bool) -> std::io::Result<Vec<(PathBuf, String)>> {
    let mut out = Vec::new();
    let mut stack = vec![(root.to_path_buf(), 0usize)];
    while let Some((dir, depth)) = stack.pop() {
        if is_run(&dir) {
            let rel = dir.strip_prefix(root).map(|p| p.to_string_lossy().replace('\\', "/")).unwrap_or_default();
            out.push((dir, rel));
            continue;
        }
        if depth < max_depth {
            for e in sorted_entries(&dir)?.into_iter().filter(|p| p.is_dir()) {
                stack.push((e, depth + 1));
            }
        }
    }
    out.sort();
    Ok(out)
}

/// How images are read.
#[derive(Debug, Clone, Copy)]
pub struct ImageOptions {
    pub mode: ImageMode,
    pub thumb_width: u32,
    pub thumb_height: u32,
}

/// A route to convert: its identity and its folder relative to the source root.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct RouteSource {
    pub driver_id: String,
    pub route_id: String,
    pub rel_dir: String,
}

/// Lists the route folders under `routes/`, sorted; symlinked folders that leave the root
/// are reported and skipped.
pub fn discover(root: &Path, diags: &mut Vec<Diagnostic>) -> std::io::Result<Vec<RouteSource>> {
    let canon_root = root.canonicalize()?;
    let mut out = Vec::new();
    for d in sorted_entries(&root.join("routes"))? {
        if !d.is_dir() {
            continue;
        }
        let driver = name(&d);
        for r in sorted_entries(&d)? {
            if !r.is_dir() {
                continue;
            }
            let rel = format!("routes/{driver}/{}", name(&r));
            match r.canonicalize() {
                Ok(c) if c.starts_with(&canon_root) => out.push(RouteSource { driver_id: driver.clone(), route_id: name(&r), rel_dir: rel }),
                _ => diags.push(Diagnostic::new(&rel, None, None, "route folder resolves outside the raw root", Action::RouteRejected)),
            }
        }
    }
    Ok(out)
}

pub(crate) fn sorted_entries(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    v.sort();
    Ok(v)
}

pub(crate) fn name(p: &Path) -> String {
    p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

/// Frame number of an annotation file name (`0001.json`, `000001.json.gz`, `17.json`).
pub fn frame_number(file_name: &str) -> Option<(i64, bool)> {
    let (stem, gz) = if let Some(s) = file_name.strip_suffix(".json.gz") { (s, true) } else { (file_name.strip_suffix(".json")?, false) };
    (!stem.is_empty() && stem.chars().all(|c| c.is_ascii_digit())).then(|| stem.parse().ok().map(|n| (n, gz)))?
}

/// Parses JSON text; on failure parses again with path tracking to name the field. The
/// text is checked to be UTF-8 once, up front, so the parser need not check every string.
fn parse_frame(bytes: &[u8]) -> Result<FrameAnno, (Option<String>, String)> {
    if let Some(Ok(a)) = std::str::from_utf8(bytes).ok().map(serde_json::from_str) {
        return Ok(a);
    }
    let de = &mut serde_json::Deserializer::from_slice(bytes);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let field = (path != ".").then_some(path);
        (field, e.into_inner().to_string())
    })
}

/// Reads an annotation file into `buf`, decompressed when `gz`.
fn read_bytes(path: &Path, gz: bool, buf: &mut Vec<u8>) -> std::io::Result<Stamp> {
    let stamp = source_file::read_into(path, u64::MAX, buf)?;
    if gz {
        let mut out = Vec::new();
        flate2::read::GzDecoder::new(buf.as_slice()).read_to_end(&mut out)?;
        *buf = out;
    }
    Ok(stamp)
}

fn inside(path: &Path, canon_root: Option<&Path>) -> bool {
    match (path.canonicalize(), canon_root) {
        (Ok(c), Some(root)) => c.starts_with(root),
        _ => false,
    }
}

/// JPEG headers are read from this much of the file in `ref` mode (the rest only when they
/// run longer, e.g. behind a large ICC profile).
const HEADER_PREFIX_BYTES: u64 = 64 * 1024;

/// Reads an image into `buf` (in `ref` mode only its first [`HEADER_PREFIX_BYTES`]) and
/// returns its stamp and its size from the JPEG headers; symlinks must stay inside the root.
fn read_image(
    path: &Path,
    listed_as_link: Option<bool>,
    canon_root: Option<&Path>,
    mode: ImageMode,
    buf: &mut Vec<u8>,
) -> std::io::Result<(Stamp, Result<(u32, u32), String>)> {
    let Some(link) = listed_as_link else {
        return Err(std::io::Error::new(std::io::ErrorKind::NotFound, "not in rgb/"));
    };
    if link && !inside(path, canon_root) {
        return Err(std::io::Error::other("image resolves outside the raw root"));
    }
    let max = if mode == ImageMode::Ref { HEADER_PREFIX_BYTES } else { u64::MAX };
    let stamp = source_file::read_into(path, max, buf)?;
    match images::jpeg_size(buf) {
        Err(_) if (buf.len() as u64) < stamp.len => {
            let stamp = source_file::read_into(path, u64::MAX, buf)?;
            Ok((stamp, images::jpeg_size(buf)))
        }
        size => Ok((stamp, size)),
    }
}

/// Reads and checks one route folder.
pub fn read_route(root: &Path, driver_id: &str, route_id: &str, opts: ImageOptions) -> RouteData {
    let rel_dir = format!("routes/{driver_id}/{route_id}");
    let dir = root.join(&rel_dir);
    let mut data = RouteData::empty(driver_id, route_id, &rel_dir);
    let mut files_seen = SourceFiles::default();
    let Some(meta) = read_meta(&dir, &rel_dir, driver_id, route_id, &mut files_seen, &mut data.diagnostics) else { return data };
    let anno_dir = dir.join("anno");
    let files = list_annotations(&anno_dir, &rel_dir, &mut files_seen, &mut data.diagnostics);
    let image_list = list_with_links(&dir.join("rgb")).unwrap_or_default();
    files_seen.anno_stamps = vec![None; files_seen.anno.len()];
    files_seen.rgb_stamps = vec![None; image_list.len()];
    let mut r = FrameReader {
        root,
        rel_dir: &rel_dir,
        anno_dir,
        canon_root: root.canonicalize().ok(),
        opts,
        fps: meta.fps,
        // Recordings without a camera (policy roll-outs) say so; their frames have no image.
        has_images: meta.extra.get(crate::raw::HAS_IMAGES_KEY).and_then(serde_json::Value::as_bool).unwrap_or(true),
        image_links: image_list.iter().enumerate().map(|(i, (name, link))| (name.as_str(), (i, *link))).collect(),
        last: None,
        first: None,
        buf: Vec::new(),
        img_buf: Vec::new(),
    };
    for f in files {
        r.frame(f, &mut data, &mut files_seen);
    }
    drop(r);
    files_seen.rgb = image_list.into_iter().map(|(name, _)| name).collect();
    if data.frames.is_empty() {
        data.diagnostics.push(Diagnostic::new(&rel_dir, None, None, "no valid frames", Action::RouteRejected));
    }
    data.meta = Some(meta);
    data.source_files = Some(files_seen);
    data
}

/// Reads and checks `route.json`: it must parse, have the raw format, name the folder's
/// driver and route, and a known scenario type; else the route is rejected (None).
fn read_meta(
    dir: &Path,
    rel_dir: &str,
    driver_id: &str,
    route_id: &str,
    files_seen: &mut SourceFiles,
    diags: &mut Vec<Diagnostic>,
) -> Option<RouteMeta> {
    let meta_rel = format!("{rel_dir}/route.json");
    let mut reject = |field: Option<&str>, reason: String| {
        diags.push(Diagnostic::new(&meta_rel, None, field, reason, Action::RouteRejected));
        None
    };
    let (bytes, stamp) = match source_file::read_all(&dir.join("route.json")) {
        Ok(read) => read,
        Err(e) => return reject(None, format!("cannot read route.json: {e}")),
    };
    files_seen.route_json = Some(stamp);
    let de = &mut serde_json::Deserializer::from_slice(&bytes);
    let meta: RouteMeta = match serde_path_to_error::deserialize(de) {
        Ok(m) => m,
        Err(e) => {
            let field = e.path().to_string();
            return reject(Some(&field), e.into_inner().to_string());
        }
    };
    if meta.format != RAW_FORMAT {
        return reject(Some("format"), format!("unknown format `{}`", meta.format));
    }
    if meta.driver_id != driver_id || meta.route_id != route_id {
        let field = if meta.driver_id != driver_id { "driver_id" } else { "route_id" };
        return reject(Some(field), format!("route.json names {}/{} but lies in {driver_id}/{route_id}", meta.driver_id, meta.route_id));
    }
    if crate::scenarios::ScenarioType::parse(&meta.scenario_type).is_none() {
        return reject(Some("scenario_type"), format!("unknown scenario type `{}`", meta.scenario_type));
    }
    Some(meta)
}

/// One annotation file: frame number, gzipped, index in the listing, listed as a symlink.
type AnnoFile = (i64, bool, usize, bool);

/// The annotation files by frame number; the listing tells symlinks apart without a stat per
/// file, and each keeps its index in the listing, where its stamp goes.
fn list_annotations(anno_dir: &Path, rel_dir: &str, files_seen: &mut SourceFiles, diags: &mut Vec<Diagnostic>) -> Vec<AnnoFile> {
    let mut files: Vec<AnnoFile> = Vec::new();
    match list_with_links(anno_dir) {
        Err(e) => diags.push(Diagnostic::new(format!("{rel_dir}/anno"), None, None, format!("cannot list annotations: {e}"), Action::RouteRejected)),
        Ok(entries) => {
            for (i, (file, link)) in entries.into_iter().enumerate() {
                match frame_number(&file) {
                    Some((n, gz)) => files.push((n, gz, i, link)),
                    None => diags.push(Diagnostic::new(
                        format!("{rel_dir}/anno/{file}"),
                        None,
                        None,
                        "not a frame annotation file name",
                        Action::FileSkipped,
                    )),
                }
                files_seen.anno.push(file);
            }
        }
    }
    files.sort_by_key(|f| f.0);
    files
}

/// The frames of one route, read in frame order.
struct FrameReader<'a> {
    root: &'a Path,
    rel_dir: &'a str,
    anno_dir: PathBuf,
    canon_root: Option<PathBuf>,
    opts: ImageOptions,
    fps: f64,
    has_images: bool,
    /// Image file name -> (index in the listing, listed as a symlink).
    image_links: std::collections::HashMap<&'a str, (usize, bool)>,
    /// The last and the first kept frame: (number, timestamp).
    last: Option<(i64, f64)>,
    first: Option<(i64, f64)>,
    /// One buffer each for the annotations and the images, reused for every frame.
    buf: Vec<u8>,
    img_buf: Vec<u8>,
}

impl FrameReader<'_> {
    /// Reads frame `f` into `data` unless it is rejected.
    fn frame(&mut self, f: AnnoFile, data: &mut RouteData, files_seen: &mut SourceFiles) {
        let (n, _, index, _) = f;
        let file = files_seen.anno[index].clone();
        let Some(anno) = self.annotation(f, &file, files_seen, &mut data.diagnostics) else { return };
        let img_rel = format!("{}/rgb/{}.jpg", self.rel_dir, file.split('.').next().unwrap_or_default());
        let image = self.image(n, &img_rel, data, files_seen);
        self.last = Some((n, anno.timestamp));
        self.first.get_or_insert((n, anno.timestamp));
        data.actors.extend(actors_of(&anno));
        data.signals.extend(signals_of(&anno));
        let mut rec = FrameRecord::from_anno(&anno, image.is_some().then_some(img_rel));
        if let Some((w, h, len)) = image {
            (rec.image_width, rec.image_height, rec.image_bytes) = (Some(w.into()), Some(h.into()), Some(len as i64));
        }
        data.frames.push(rec);
    }

    /// Reads and checks an annotation: inside the root, not a duplicate, readable, parsed,
    /// its frame number and timestamp in order (else rejected: None); off the frame-rate
    /// grid, after a gap, and controls out of range are noted.
    fn annotation(
        &mut self,
        (n, gz, index, link): AnnoFile,
        file: &str,
        files_seen: &mut SourceFiles,
        diags: &mut Vec<Diagnostic>,
    ) -> Option<FrameAnno> {
        let rel = || format!("{}/anno/{file}", self.rel_dir);
        let path = self.anno_dir.join(file);
        let mut reject = |field: Option<&str>, reason: String| {
            diags.push(Diagnostic::new(rel(), Some(n), field, reason, Action::FrameRejected));
            None
        };
        // Only symlinks can lead outside the (already checked) route folder.
        if link && !inside(&path, self.canon_root.as_deref()) {
            return reject(None, "file resolves outside the raw root".into());
        }
        if self.last.is_some_and(|(f, _)| f == n) {
            return reject(Some("frame"), "duplicate frame number".into());
        }
        match read_bytes(&path, gz, &mut self.buf) {
            Ok(stamp) => files_seen.anno_stamps[index] = Some(stamp),
            Err(e) => return reject(None, format!("cannot read: {e}")),
        };
        let anno = match parse_frame(&self.buf) {
            Ok(a) => a,
            Err((field, reason)) => return reject(field.as_deref(), reason),
        };
        if anno.frame != n {
            return reject(Some("frame"), format!("file name says frame {n}, content says {}", anno.frame));
        }
        if let Some((prev, t_prev)) = self.last {
            if anno.timestamp <= t_prev {
                return reject(Some("timestamp"), format!("timestamp {} is not after {t_prev} of frame {prev}", anno.timestamp));
            }
            if n > prev + 1 {
                diags.push(Diagnostic::new(rel(), Some(n), Some("frame"), format!("gap: frames {}..{} are missing", prev + 1, n - 1), Action::Kept));
            }
        }
        let fps = self.fps;
        let expected = self.first.map_or(anno.timestamp, |(n0, t0)| t0 + (n - n0) as f64 / fps);
        if fps > 0.0 && (anno.timestamp - expected).abs() > TIMING_TOLERANCE_S {
            diags.push(Diagnostic::new(
                rel(),
                Some(n),
                Some("timestamp"),
                format!("timestamp {} is off the {fps} Hz grid", anno.timestamp),
                Action::Kept,
            ));
        }
        for (field, value, lo, hi) in [
            ("control.throttle", anno.control.throttle, 0.0, 1.0),
            ("control.brake", anno.control.brake, 0.0, 1.0),
            ("control.steer", anno.control.steer, -1.0, 1.0),
            ("expert.throttle", anno.expert.throttle, 0.0, 1.0),
            ("expert.brake", anno.expert.brake, 0.0, 1.0),
            ("expert.steer", anno.expert.steer, -1.0, 1.0),
            ("expert.target_speed", anno.expert.target_speed, 0.0, f64::INFINITY),
        ] {
            if !(lo..=hi).contains(&value) {
                diags.push(Diagnostic::new(rel(), Some(n), Some(field), format!("{value} is outside [{lo}, {hi}]"), Action::ValueSetToNull));
            }
        }
        Some(anno)
    }

    /// Reads frame `n`'s image `img_rel` (headers in `ref` mode; the thumbnail or the bytes in
    /// the modes that store them, into `data.images`): its (width, height, bytes), or None
    /// where it is missing or undecodable (noted) or the recording has no camera.
    fn image(&mut self, n: i64, img_rel: &str, data: &mut RouteData, files_seen: &mut SourceFiles) -> Option<(u32, u32, u64)> {
        if !self.has_images {
            return None;
        }
        let opts = self.opts;
        let img_name = &img_rel[self.rel_dir.len() + "/rgb/".len()..];
        let listed = self.image_links.get(img_name).copied();
        let read = read_image(&self.root.join(img_rel), listed.map(|l| l.1), self.canon_root.as_deref(), opts.mode, &mut self.img_buf);
        let note = |reason: String, field: &str| Diagnostic::new(img_rel, Some(n), Some(field), reason, Action::ValueSetToNull);
        match read {
            Err(e) => {
                data.diagnostics.push(note(format!("missing image: {e}"), "image_path"));
                None
            }
            Ok((stamp, size)) => {
                if let Some((i, _)) = listed {
                    files_seen.rgb_stamps[i] = Some(stamp);
                }
                let (w, h) = match size {
                    Ok(size) => size,
                    Err(e) => {
                        data.diagnostics.push(note(format!("not a decodable JPEG: {e}"), "image_path"));
                        return None;
                    }
                };
                match opts.mode {
                    ImageMode::Ref => {}
                    ImageMode::Embed => data.images.push(ImageRow { frame: n, width: w.into(), height: h.into(), data: self.img_buf.clone() }),
                    ImageMode::Thumbnails => match images::thumbnail(&self.img_buf, opts.thumb_width, opts.thumb_height) {
                        Ok(px) => data.images.push(ImageRow { frame: n, width: opts.thumb_width.into(), height: opts.thumb_height.into(), data: px }),
                        Err(e) => data.diagnostics.push(note(format!("cannot decode: {e}"), "thumbnail")),
                    },
                }
                Some((w, h, stamp.len))
            }
        }
    }
}
