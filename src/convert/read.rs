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
        }
    }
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
    let diags = &mut data.diagnostics;
    let meta_rel = format!("{rel_dir}/route.json");
    let mut files_seen = SourceFiles::default();
    let meta: RouteMeta = match source_file::read_all(&dir.join("route.json")) {
        Err(e) => {
            diags.push(Diagnostic::new(&meta_rel, None, None, format!("cannot read route.json: {e}"), Action::RouteRejected));
            return data;
        }
        Ok((bytes, stamp)) => {
            files_seen.route_json = Some(stamp);
            let de = &mut serde_json::Deserializer::from_slice(&bytes);
            match serde_path_to_error::deserialize::<_, RouteMeta>(de) {
                Ok(m) => m,
                Err(e) => {
                    let field = e.path().to_string();
                    diags.push(Diagnostic::new(&meta_rel, None, Some(&field), e.into_inner().to_string(), Action::RouteRejected));
                    return data;
                }
            }
        }
    };
    if meta.format != RAW_FORMAT {
        diags.push(Diagnostic::new(&meta_rel, None, Some("format"), format!("unknown format `{}`", meta.format), Action::RouteRejected));
        return data;
    }
    if meta.driver_id != driver_id || meta.route_id != route_id {
        diags.push(Diagnostic::new(
            &meta_rel,
            None,
            Some(if meta.driver_id != driver_id { "driver_id" } else { "route_id" }),
            format!("route.json names {}/{} but lies in {driver_id}/{route_id}", meta.driver_id, meta.route_id),
            Action::RouteRejected,
        ));
        return data;
    }
    if crate::scenarios::ScenarioType::parse(&meta.scenario_type).is_none() {
        diags.push(Diagnostic::new(
            &meta_rel,
            None,
            Some("scenario_type"),
            format!("unknown scenario type `{}`", meta.scenario_type),
            Action::RouteRejected,
        ));
        return data;
    }
    let fps = meta.fps;
    // Recordings without a camera (policy roll-outs) say so; their frames have no image.
    let has_images = meta.extra.get(crate::raw::HAS_IMAGES_KEY).and_then(serde_json::Value::as_bool).unwrap_or(true);

    // Annotation files, by frame number; the listing tells symlinks apart without a stat per file.
    // Each keeps its index in the listing, where its stamp goes.
    let mut files: Vec<(i64, bool, usize, bool)> = Vec::new();
    let anno_dir = dir.join("anno");
    match list_with_links(&anno_dir) {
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
    let image_list = list_with_links(&dir.join("rgb")).unwrap_or_default();
    let image_links: std::collections::HashMap<&str, (usize, bool)> =
        image_list.iter().enumerate().map(|(i, (name, link))| (name.as_str(), (i, *link))).collect();
    files_seen.anno_stamps = vec![None; files_seen.anno.len()];
    files_seen.rgb_stamps = vec![None; image_list.len()];
    files.sort_by_key(|f| f.0);
    let canon_root = root.canonicalize().ok();
    let mut last: Option<(i64, f64)> = None;
    let mut first: Option<(i64, f64)> = None;
    // One buffer each for the annotations and the images, reused for every frame.
    let (mut buf, mut img_buf) = (Vec::new(), Vec::new());
    for (n, gz, index, link) in files {
        let file = files_seen.anno[index].as_str();
        let rel = || format!("{rel_dir}/anno/{file}");
        let path = anno_dir.join(file);
        // Only symlinks can lead outside the (already checked) route folder.
        if link && !inside(&path, canon_root.as_deref()) {
            diags.push(Diagnostic::new(rel(), Some(n), None, "file resolves outside the raw root", Action::FrameRejected));
            continue;
        }
        if last.is_some_and(|(f, _)| f == n) {
            diags.push(Diagnostic::new(rel(), Some(n), Some("frame"), "duplicate frame number", Action::FrameRejected));
            continue;
        }
        match read_bytes(&path, gz, &mut buf) {
            Ok(stamp) => files_seen.anno_stamps[index] = Some(stamp),
            Err(e) => {
                diags.push(Diagnostic::new(rel(), Some(n), None, format!("cannot read: {e}"), Action::FrameRejected));
                continue;
            }
        };
        let anno = match parse_frame(&buf) {
            Ok(a) => a,
            Err((field, reason)) => {
                diags.push(Diagnostic::new(rel(), Some(n), field.as_deref(), reason, Action::FrameRejected));
                continue;
            }
        };
        if anno.frame != n {
            diags.push(Diagnostic::new(
                rel(),
                Some(n),
                Some("frame"),
                format!("file name says frame {n}, content says {}", anno.frame),
                Action::FrameRejected,
            ));
            continue;
        }
        if let Some((prev, t_prev)) = last {
            if anno.timestamp <= t_prev {
                diags.push(Diagnostic::new(
                    rel(),
                    Some(n),
                    Some("timestamp"),
                    format!("timestamp {} is not after {t_prev} of frame {prev}", anno.timestamp),
                    Action::FrameRejected,
                ));
                continue;
            }
            if n > prev + 1 {
                diags.push(Diagnostic::new(rel(), Some(n), Some("frame"), format!("gap: frames {}..{} are missing", prev + 1, n - 1), Action::Kept));
            }
        }
        let expected = first.map_or(anno.timestamp, |(n0, t0)| t0 + (n - n0) as f64 / fps);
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
        let img_rel = format!("{rel_dir}/rgb/{}.jpg", file.split('.').next().unwrap_or_default());
        let img_name = &img_rel[rel_dir.len() + "/rgb/".len()..];
        let mut image = None;
        let listed = image_links.get(img_name).copied();
        let read = has_images.then(|| read_image(&root.join(&img_rel), listed.map(|l| l.1), canon_root.as_deref(), opts.mode, &mut img_buf));
        if let (Some(Ok((stamp, _))), Some((i, _))) = (&read, listed) {
            files_seen.rgb_stamps[i] = Some(*stamp);
        }
        match read {
            None => {}
            Some(Err(e)) => diags.push(Diagnostic::new(&img_rel, Some(n), Some("image_path"), format!("missing image: {e}"), Action::ValueSetToNull)),
            Some(Ok((_, Err(e)))) => {
                diags.push(Diagnostic::new(&img_rel, Some(n), Some("image_path"), format!("not a decodable JPEG: {e}"), Action::ValueSetToNull))
            }
            Some(Ok((stamp, Ok((w, h))))) => {
                match opts.mode {
                    ImageMode::Ref => {}
                    ImageMode::Embed => data.images.push(ImageRow { frame: n, width: w.into(), height: h.into(), data: img_buf.clone() }),
                    ImageMode::Thumbnails => match images::thumbnail(&img_buf, opts.thumb_width, opts.thumb_height) {
                        Ok(px) => data.images.push(ImageRow { frame: n, width: opts.thumb_width.into(), height: opts.thumb_height.into(), data: px }),
                        Err(e) => {
                            diags.push(Diagnostic::new(&img_rel, Some(n), Some("thumbnail"), format!("cannot decode: {e}"), Action::ValueSetToNull))
                        }
                    },
                }
                image = Some((w, h, stamp.len));
            }
        }
        last = Some((n, anno.timestamp));
        first.get_or_insert((n, anno.timestamp));
        data.actors.extend(actors_of(&anno));
        data.signals.extend(signals_of(&anno));
        let mut rec = FrameRecord::from_anno(&anno, image.is_some().then_some(img_rel));
        if let Some((w, h, len)) = image {
            (rec.image_width, rec.image_height, rec.image_bytes) = (Some(w.into()), Some(h.into()), Some(len as i64));
        }
        data.frames.push(rec);
    }
    files_seen.rgb = image_list.into_iter().map(|(name, _)| name).collect();
    if data.frames.is_empty() {
        data.diagnostics.push(Diagnostic::new(&rel_dir, None, None, "no valid frames", Action::RouteRejected));
    }
    data.meta = Some(meta);
    data.source_files = Some(files_seen);
    data
}
