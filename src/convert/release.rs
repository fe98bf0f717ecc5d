//! The `pdd-release` source: the layout of the public PDD release as far as it is known
//! here. `driver_XX/data/<ScenarioName>/` holds `metric/metric_info.json` (read as in
//! [`super::metric`]), `boxes/` (one file per saved step, numbered by step or by
//! step / save_freq, which [`super::box_stride`] infers: a list of carla_garage-style boxes with
//! `class` ego_car/car/walker/traffic_light/stop_sign, `id`, `position` in the ego frame,
//! `yaw` in radians, `extent` as half sizes, `speed`, and for lights `state` and
//! `affects_ego`) and `images/`. Profiles are in `personal_info/<driver_id>.json` where
//! present. File names are matched by step: 4- or 6-digit or plain numbers, `.json` or
//! `.json.gz`, `.jpg` or `.png`.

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
fn step_of(file: &str) -> Option<i64> {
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
    attach_images(root, &dir, src, &mut data);
    data
}

/// The actors and signals of every boxes file, each file placed on the metric step its
/// number stands for ([`super::box_stride`]: step n or n x k) and in the world by the ego's
/// logged pose at that step (they replace the metric log's). A route whose box files fit no
/// stride is rejected with the reason.
fn read_boxes(boxes_dir: &Path, src: &RouteSource, data: &mut RouteData) {
    let ego: BTreeMap<i64, ([f64; 3], f64)> = data.frames.iter().map(|r| (r.frame, ([r.x_m, r.y_m, r.z_m], r.yaw_deg))).collect();
    let mut files: Vec<(i64, String, Vec<Value>)> = Vec::new();
    for p in sorted_entries(boxes_dir).unwrap_or_default() {
        let file = name(&p);
        let rel = format!("{}/boxes/{file}", src.rel_dir);
        let Some(n) = step_of(&file) else {
            data.diagnostics.push(Diagnostic::new(&rel, None, None, "not a step file name", Action::FileSkipped));
            continue;
        };
        let mut bytes = Vec::new();
        let read = std::fs::File::open(&p).and_then(|mut fh| {
            if file.ends_with(".gz") {
                flate2::read::GzDecoder::new(fh).read_to_end(&mut bytes)
            } else {
                fh.read_to_end(&mut bytes)
            }
        });
        match read.map_err(|e| e.to_string()).and_then(|_| serde_json::from_slice::<Value>(&bytes).map_err(|e| e.to_string())) {
            Ok(Value::Array(l)) => files.push((n, rel, l)),
            Ok(Value::Object(o)) => files.push((n, rel, o.get("boxes").and_then(Value::as_array).cloned().unwrap_or_default())),
            Ok(_) => files.push((n, rel, Vec::new())),
            Err(e) => data.diagnostics.push(Diagnostic::new(&rel, Some(n), None, e, Action::FileSkipped)),
        }
    }
    let speed: BTreeMap<i64, f64> = data.frames.iter().map(|r| (r.frame, r.speed_mps)).collect();
    let boxes_rel = format!("{}/boxes", src.rel_dir);
    let stride = match super::box_stride::infer(&files.iter().map(|(n, _, l)| (*n, l.as_slice())).collect::<Vec<_>>(), &speed) {
        Ok(s) => s,
        Err(reason) => {
            data.diagnostics.push(Diagnostic::new(&boxes_rel, None, None, reason, Action::RouteRejected));
            (data.frames, data.actors, data.signals) = (Vec::new(), Vec::new(), Vec::new());
            return;
        }
    };
    if !files.is_empty() {
        data.diagnostics.push(Diagnostic::new(&boxes_rel, None, None, stride.reason, Action::Kept));
    }
    let (mut actors, mut signals) = (Vec::new(), Vec::new());
    for (n, rel, list) in &files {
        let step = n * stride.k;
        let Some(&(loc, yaw_deg)) = ego.get(&step) else {
            data.diagnostics.push(Diagnostic::new(rel, Some(step), None, "boxes of a step without a valid metric entry", Action::FileSkipped));
            continue;
        };
        for b in list {
            box_record(b, step, loc, yaw_deg.to_radians(), &mut actors, &mut signals);
        }
    }
    data.actors = actors;
    data.signals = signals;
}

/// One box of step `n` (positions relative to the ego at `loc`, heading `yaw`): a vehicle or
/// walker, or a traffic light or stop sign; other classes are ignored.
fn box_record(b: &Value, n: i64, loc: [f64; 3], yaw: f64, actors: &mut Vec<ActorRecord>, signals: &mut Vec<SignalRecord>) {
    let (pos, ext) = (&b["position"], &b["extent"]);
    let (rx, ry) = (f(pos, 0), f(pos, 1));
    let (x, y) = (loc[0] + rx * yaw.cos() - ry * yaw.sin(), loc[1] + rx * yaw.sin() + ry * yaw.cos());
    let z = loc[2] + pos.get(2).and_then(Value::as_f64).unwrap_or(0.0);
    let id = b["id"].as_i64().unwrap_or(-1);
    let distance = (rx * rx + ry * ry).sqrt();
    match b["class"].as_str().unwrap_or_default() {
        class @ ("car" | "walker") => {
            let heading = yaw + b["yaw"].as_f64().unwrap_or(0.0);
            let speed = b["speed"].as_f64().unwrap_or(0.0);
            actors.push(ActorRecord {
                frame: n,
                actor_id: id,
                kind: if class == "car" { ActorKind::Vehicle } else { ActorKind::Walker },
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
        }
        kind @ ("traffic_light" | "stop_sign") => signals.push(SignalRecord {
            frame: n,
            signal_id: id,
            kind: if kind == "traffic_light" { "traffic_light" } else { "stop_sign" },
            state: if kind == "traffic_light" { light_state(&b["state"]) } else { None },
            x_m: x,
            y_m: y,
            z_m: z,
            distance_m: distance,
            affects_ego: b["affects_ego"].as_bool().unwrap_or(false),
        }),
        _ => {}
    }
}

/// Each frame's image by step number (JPEG or PNG, its size from the headers).
fn attach_images(root: &Path, dir: &Path, src: &RouteSource, data: &mut RouteData) {
    let images: BTreeMap<i64, String> = sorted_entries(&dir.join("images"))
        .unwrap_or_default()
        .into_iter()
        .filter_map(|p| step_of(&name(&p)).map(|n| (n, format!("{}/images/{}", src.rel_dir, name(&p)))))
        .collect();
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
        data.diagnostics.push(Diagnostic::new(format!("{}/images", src.rel_dir), None, Some("image_path"), reason, Action::ValueSetToNull));
    }
}
