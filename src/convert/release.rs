//! The `pdd-release` source: the layout of the public PDD release as far as it is known
//! here. `driver_XX/data/<ScenarioName>/` holds `metric/metric_info.json` (read as in
//! [`super::metric`]), `boxes/` (one file per saved step, numbered by step or by
//! step / save_freq, which [`super::stride`] infers: a list of carla_garage-style boxes with
//! `class` ego_car, car, walker, the static classes [`STATIC_CLASSES`], traffic_light or
//! stop_sign, `id`, `position` in the ego frame, `yaw` in radians, `extent` as half sizes,
//! `speed`, `brake`, and for lights `state` and `affects_ego`) and `images/` (numbered like
//! the boxes). Profiles are found as [`super::drivers`] says. File names are matched by step:
//! 4- or 6-digit or plain numbers, `.json` or `.json.gz`, `.jpg` or `.png`.

use super::diagnostics::{Action, Diagnostic};
use super::metric::safe_id;
use super::read::{frame_number, name, sorted_entries, RouteData, RouteSource};
use crate::record::{ActorKind, ActorRecord, SignalRecord};
use serde_json::Value;
use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;

/// Finds `driver_*/data/<Scenario>/` folders with a metric log, sorted.
pub fn discover(root: &Path) -> std::io::Result<Vec<RouteSource>> {
    let mut out = Vec::new();
    for d in sorted_entries(root)?.into_iter().filter(|p| p.is_dir() && p.join("data").is_dir()) {
        for s in sorted_entries(&d.join("data"))?.into_iter().filter(|p| p.join(crate::raw::metric::METRIC_FILE).is_file()) {
            out.push(RouteSource { driver_id: safe_id(&name(&d)), route_id: safe_id(&name(&s)), rel_dir: format!("{}/data/{}", name(&d), name(&s)) });
        }
    }
    Ok(out)
}

/// Step number of a file name like `0001.json`, `000001.json.gz`, `17.png`.
pub(crate) fn step_of(file: &str) -> Option<i64> {
    if let Some((n, _)) = frame_number(file) {
        return Some(n);
    }
    let stem = file.strip_suffix(".jpg").or_else(|| file.strip_suffix(".png"))?;
    (!stem.is_empty() && stem.chars().all(|c| c.is_ascii_digit())).then(|| stem.parse().ok())?
}

fn f(v: &Value, i: usize) -> f64 {
    v.get(i).and_then(Value::as_f64).unwrap_or(f64::NAN)
}

fn light_state(v: &Value) -> Option<String> {
    match v {
        Value::String(s) => Some(s.clone()),
        // carla.TrafficLightState as an integer.
        Value::Number(n) => Some(["Red", "Yellow", "Green", "Off", "Unknown"].get(n.as_u64()? as usize)?.to_string()),
        _ => None,
    }
}

/// Size of a JPEG or PNG from its headers.
fn image_size(bytes: &[u8]) -> Option<(u32, u32)> {
    if bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() >= 24 {
        let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
        return Some((be(16), be(20)));
    }
    super::images::jpeg_size(bytes).ok()
}

/// Reads one release folder: frames from the metric log, actors and signals from boxes, images by step.
pub fn read(root: &Path, src: &RouteSource, hints: &super::metric::RunHints) -> RouteData {
    let mut data = super::metric::read_run(root, src, hints);
    if data.meta.is_none() {
        return data;
    }
    let dir = root.join(&src.rel_dir);
    let boxes_dir = dir.join("boxes");
    if boxes_dir.is_dir() {
        read_boxes(&boxes_dir, src, &mut data);
    } else {
        let reason = "no boxes/: actors come from the metric log only";
        data.diagnostics.push(Diagnostic::new(format!("{}/boxes", src.rel_dir), None, None, reason, Action::Kept));
    }
    attach_images(root, &dir, "images", src, &mut data);
    data
}

/// The box classes that become static actors (PDM-Lite's parked cars, props and warning signs).
pub const STATIC_CLASSES: [&str; 3] = ["static_car", "static", "static_trafficwarning"];
/// The frame's `extra_json` key holding the boxes of other classes (`landmark`, `weather`, ...).
pub const KEPT_BOXES_KEY: &str = "boxes";

/// The boxes files of a run: (file number, path relative to the root, its boxes); files that
/// are not step files or do not parse are noted and skipped.
fn read_box_files(boxes_dir: &Path, src: &RouteSource, diags: &mut Vec<Diagnostic>) -> Vec<(i64, String, Vec<Value>)> {
    let mut files = Vec::new();
    for p in sorted_entries(boxes_dir).unwrap_or_default() {
        let file = name(&p);
        let rel = format!("{}/boxes/{file}", src.rel_dir);
        let Some(n) = step_of(&file) else {
            diags.push(Diagnostic::new(&rel, None, None, "not a step file name", Action::FileSkipped));
            continue;
        };
        match read_json(&p) {
            Ok(v) => files.push((n, rel, box_list(v))),
            Err(e) => diags.push(Diagnostic::new(&rel, Some(n), None, e, Action::FileSkipped)),
        }
    }
    files
}

/// The boxes of a parsed box file: a list, or an object's `boxes` list (none otherwise).
pub(crate) fn box_list(v: Value) -> Vec<Value> {
    match v {
        Value::Array(l) => l,
        Value::Object(o) => o.get("boxes").and_then(Value::as_array).cloned().unwrap_or_default(),
        _ => Vec::new(),
    }
}

/// A JSON file, gunzipped where its name ends in `.gz`.
pub(crate) fn read_json(path: &Path) -> Result<Value, String> {
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|mut fh| {
            if path.extension().is_some_and(|e| e == "gz") {
                flate2::read::GzDecoder::new(fh).read_to_end(&mut bytes)
            } else {
                fh.read_to_end(&mut bytes)
            }
        })
        .map_err(|e| e.to_string())?;
    serde_json::from_slice(&bytes).map_err(|e| e.to_string())
}

/// The actors and signals of every boxes file, each file placed on the metric step its
/// number stands for ([`super::stride`]: step n or n x k) and in the world by the ego's
/// logged pose at that step (they replace the metric log's). Ego boxes give the ego's extent
/// and, where the log has no control, its brake; boxes of other classes are kept in the
/// frame's `extra_json`. A route whose box files fit no stride is rejected with the reason.
pub(crate) fn read_boxes(boxes_dir: &Path, src: &RouteSource, data: &mut RouteData) {
    let files = read_box_files(boxes_dir, src, &mut data.diagnostics);
    let speed: BTreeMap<i64, f64> = data.frames.iter().map(|r| (r.frame, r.speed_mps)).collect();
    let boxes_rel = format!("{}/boxes", src.rel_dir);
    let evidence: Vec<(i64, Option<f64>)> = files.iter().map(|(n, _, l)| (*n, super::stride::ego_speed(l))).collect();
    let stride = match super::stride::infer("box", &evidence, files.len(), &speed) {
        Ok(s) => s,
        Err(reason) => {
            data.diagnostics.push(Diagnostic::new(&boxes_rel, None, None, reason, Action::RouteRejected));
            (data.frames, data.actors, data.signals) = (Vec::new(), Vec::new(), Vec::new());
            return;
        }
    };
    if files.is_empty() {
        return;
    }
    data.diagnostics.push(Diagnostic::new(&boxes_rel, None, None, stride.reason, Action::Info));
    data.inferred.box_stride = Some(stride.k);
    let index: BTreeMap<i64, usize> = data.frames.iter().enumerate().map(|(i, r)| (r.frame, i)).collect();
    let (mut actors, mut signals) = (Vec::new(), Vec::new());
    let (mut extents, mut brakes, mut kept_classes) = (Vec::new(), 0usize, BTreeMap::<String, usize>::new());
    // The loggers write a box file at step 0, the metric log starts at step 1: box files
    // before the log's first step have no frame to go to, by design, not by damage.
    let first_step = index.keys().next().copied().unwrap_or(0);
    let mut before_log = Vec::new();
    for (n, rel, list) in &files {
        let step = n * stride.k;
        let Some(&i) = index.get(&step) else {
            if step < first_step {
                before_log.push(rel.rsplit('/').next().unwrap_or(rel).to_string());
            } else {
                data.diagnostics.push(Diagnostic::new(rel, Some(step), None, "boxes of a step without a valid metric entry", Action::FileSkipped));
            }
            continue;
        };
        let frame = &mut data.frames[i];
        let (loc, yaw) = ([frame.x_m, frame.y_m, frame.z_m], frame.yaw_deg.to_radians());
        let mut kept = Vec::new();
        for b in list {
            let class = b["class"].as_str().unwrap_or_default();
            if super::stride::EGO_CLASSES.contains(&class) {
                extents.extend(super::metric::extent_of(&b["extent"]));
                if let (None, Some(v)) = (frame.brake, b["brake"].as_f64().filter(|v| v.is_finite())) {
                    frame.brake = Some(v);
                    brakes += 1;
                }
            } else if !box_record(b, step, loc, yaw, &mut actors, &mut signals) {
                *kept_classes.entry(if class.is_empty() { "(no class)".into() } else { class.to_string() }).or_default() += 1;
                kept.push(b.clone());
            }
        }
        if !kept.is_empty() {
            keep_in_extra(&mut frame.extra_json, kept);
        }
    }
    if data.inferred.ego_extent_m.is_none() {
        let median = |d: usize| super::stride::median(extents.iter().map(|e: &[f64; 3]| e[d]).collect());
        data.inferred.ego_extent_m = median(0).zip(median(1)).zip(median(2)).map(|((x, y), z)| [x, y, z]);
    }
    if !before_log.is_empty() {
        let reason = format!("box file {} holds a step before the metric log's first step {first_step}: left out", before_log.join(", "));
        data.diagnostics.push(Diagnostic::new(&boxes_rel, None, None, reason, Action::Info));
    }
    if brakes > 0 {
        let reason = format!("brake from the ego box at {brakes} steps where the metric log has no control");
        data.diagnostics.push(Diagnostic::new(&boxes_rel, None, Some("brake"), reason, Action::Info));
    }
    if !kept_classes.is_empty() {
        let classes = kept_classes.iter().map(|(c, k)| format!("{c} ({k})")).collect::<Vec<_>>().join(", ");
        let reason = format!("boxes of class {classes} kept verbatim in the frames' extra_json under `{KEPT_BOXES_KEY}`");
        data.diagnostics.push(Diagnostic::new(&boxes_rel, None, Some("extra_json"), reason, Action::Info));
    }
    data.actors = actors;
    data.signals = signals;
}

/// Adds `boxes` under [`KEPT_BOXES_KEY`] to a frame's extra JSON object.
fn keep_in_extra(extra_json: &mut String, boxes: Vec<Value>) {
    let mut extra: serde_json::Map<String, Value> = serde_json::from_str(extra_json).unwrap_or_default();
    extra.insert(KEPT_BOXES_KEY.into(), Value::Array(boxes));
    *extra_json = serde_json::to_string(&extra).expect("a JSON object serializes");
}

/// One box of step `n` (positions relative to the ego at `loc`, heading `yaw`): a vehicle,
/// walker or static object, or a traffic light or stop sign; false for other classes.
fn box_record(b: &Value, n: i64, loc: [f64; 3], yaw: f64, actors: &mut Vec<ActorRecord>, signals: &mut Vec<SignalRecord>) -> bool {
    let (pos, ext) = (&b["position"], &b["extent"]);
    let (rx, ry) = (f(pos, 0), f(pos, 1));
    let (x, y) = (loc[0] + rx * yaw.cos() - ry * yaw.sin(), loc[1] + rx * yaw.sin() + ry * yaw.cos());
    let z = loc[2] + pos.get(2).and_then(Value::as_f64).unwrap_or(0.0);
    let id = b["id"].as_i64().unwrap_or(-1);
    let distance = (rx * rx + ry * ry).sqrt();
    let class = b["class"].as_str().unwrap_or_default();
    let kind = match class {
        "car" => ActorKind::Vehicle,
        "walker" => ActorKind::Walker,
        c if STATIC_CLASSES.contains(&c) => ActorKind::Static,
        "traffic_light" | "stop_sign" => {
            signals.push(SignalRecord {
                frame: n,
                signal_id: id,
                kind: if class == "traffic_light" { "traffic_light" } else { "stop_sign" },
                state: if class == "traffic_light" { light_state(&b["state"]) } else { None },
                x_m: x,
                y_m: y,
                z_m: z,
                distance_m: distance,
                affects_ego: b["affects_ego"].as_bool().unwrap_or(false),
            });
            return true;
        }
        _ => return false,
    };
    let heading = yaw + b["yaw"].as_f64().unwrap_or(0.0);
    let speed = if kind == ActorKind::Static { 0.0 } else { b["speed"].as_f64().unwrap_or(0.0) };
    actors.push(ActorRecord {
        frame: n,
        actor_id: id,
        kind,
        type_id: b.get("type_id").and_then(Value::as_str).unwrap_or(class).to_string(),
        x_m: x,
        y_m: y,
        z_m: z,
        yaw_deg: heading.to_degrees(),
        vx_mps: speed * heading.cos(),
        vy_mps: speed * heading.sin(),
        vz_mps: 0.0,
        speed_mps: speed.abs(),
        extent_x_m: f(ext, 0),
        extent_y_m: f(ext, 1),
        extent_z_m: f(ext, 2),
        rel_x_m: rx,
        rel_y_m: ry,
        distance_m: distance,
    });
    true
}

/// Each frame's image in `sub` (JPEG or PNG, its size from the headers), image file n placed on step
/// n x k ([`super::stride`]: placement and the file count decide, images carrying no speed);
/// images that fit no stride are left unattached, with the reason.
pub(crate) fn attach_images(root: &Path, dir: &Path, sub: &str, src: &RouteSource, data: &mut RouteData) {
    if !dir.join(sub).is_dir() {
        let reason = format!("no {sub}/: the image columns are null");
        data.diagnostics.push(Diagnostic::new(format!("{}/{sub}", src.rel_dir), None, Some("image_path"), reason, Action::ValueSetToNull));
        return;
    }
    let files: Vec<(i64, String)> = sorted_entries(&dir.join(sub))
        .unwrap_or_default()
        .into_iter()
        .filter_map(|p| step_of(&name(&p)).map(|n| (n, format!("{}/{sub}/{}", src.rel_dir, name(&p)))))
        .collect();
    let images_rel = format!("{}/{sub}", src.rel_dir);
    let speed: BTreeMap<i64, f64> = data.frames.iter().map(|r| (r.frame, r.speed_mps)).collect();
    let numbers: Vec<(i64, Option<f64>)> = files.iter().map(|(n, _)| (*n, None)).collect();
    let images: BTreeMap<i64, String> = match super::stride::infer("image", &numbers, files.len(), &speed) {
        Ok(_) if files.is_empty() => BTreeMap::new(),
        Ok(stride) => {
            data.diagnostics.push(Diagnostic::new(&images_rel, None, Some("image_path"), stride.reason, Action::Info));
            data.inferred.image_stride = Some(stride.k);
            files.into_iter().map(|(n, rel)| (n * stride.k, rel)).collect()
        }
        Err(reason) => {
            let reason = format!("{reason}; the route's images are left unattached");
            data.diagnostics.push(Diagnostic::new(&images_rel, None, Some("image_path"), reason, Action::ValueSetToNull));
            BTreeMap::new()
        }
    };
    let mut without = 0;
    for r in &mut data.frames {
        match images.get(&r.frame).and_then(|rel| std::fs::read(root.join(rel)).ok().map(|b| (rel, b))) {
            Some((rel, bytes)) => match image_size(&bytes) {
                Some((w, h)) => {
                    r.image_path = Some(rel.clone());
                    (r.image_width, r.image_height, r.image_bytes) = (Some(w.into()), Some(h.into()), Some(bytes.len() as i64));
                }
                None => {
                    let d = Diagnostic::new(rel, Some(r.frame), Some("image_path"), "not a decodable JPEG or PNG", Action::ValueSetToNull);
                    data.diagnostics.push(d)
                }
            },
            None => without += 1,
        }
    }
    if without > 0 {
        let reason = format!("{without} steps without an image");
        data.diagnostics.push(Diagnostic::new(images_rel, None, Some("image_path"), reason, Action::ValueSetToNull));
    }
}
