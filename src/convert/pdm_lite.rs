//! The `pdm-lite` source: the expert training data of DMW's base policy, as carla_garage's
//! and PDM-Lite's data agents write it. Each route folder (found up to four levels below the
//! root, by its `measurements/`) holds `measurements/%04d.json.gz` (one per saved step:
//! `pos_global` [x, y], `theta` (rad), `speed` (m/s), `target_speed` (m/s), `target_point` and
//! `target_point_next` in the ego frame, the expert's `throttle`, `steer` and `brake` (PDM-Lite:
//! the applied brake; carla_garage: bools `brake` and `control_brake`, either meaning full brake), `junction`, `ego_matrix` (the world transform), PDM-Lite's `speed_limit` (km/h, as
//! CARLA gives it), hazards and more), `boxes/%04d.json.gz` (the box lists of
//! [`super::release`], one per measurement), `rgb/%04d.jpg` and `results.json.gz` (the
//! leaderboard's route record).
//!
//! The expert drove, so its controls are both the frame's actions and its expert columns. The
//! pose is `ego_matrix`'s where present (else `pos_global` and `theta`), the velocity the speed
//! along the heading; the logs hold no acceleration or yaw rate, so these are central
//! differences of the velocities and headings of the neighbouring measurements. The frame is
//! the file number and the frame rate the one the positions move at ([`super::rate`]: 4 Hz
//! for data saved every 5th 20 Hz tick). The driver is `--driver` or the root folder's name;
//! the route is the route folder's name, its scenario found as for runs without route.json.
//! Keys pdd has no column for stay in `extra_json`.

use super::diagnostics::{Action, Diagnostic};
use super::metric::{safe_id, RunHints};
use super::read::{frame_number, name, sorted_entries, LoggedScore, RouteData, RouteSource};
use crate::raw::{Control, ExpertControl};
use crate::record::{FrameParts, FrameRecord};
use serde_json::{Map, Value};
use std::collections::BTreeMap;
use std::path::Path;

/// The folder that marks a route folder.
pub const MEASUREMENTS: &str = "measurements";
/// Keys read into columns (the others are kept in `extra_json`).
const READ_KEYS: [&str; 11] = [
    "pos_global",
    "theta",
    "speed",
    "target_speed",
    "target_point",
    "target_point_next",
    "throttle",
    "brake",
    "control_brake",
    "steer",
    "speed_limit",
];

/// Finds route folders holding `measurements/`, sorted; `driver` names their driver (else the
/// root folder's name).
pub fn discover(root: &Path, driver: Option<&str>) -> std::io::Result<Vec<RouteSource>> {
    let folder = root.canonicalize().map(|p| name(&p)).unwrap_or_else(|_| name(root));
    let driver_id = safe_id(driver.unwrap_or(if folder.is_empty() { "pdm_lite" } else { &folder }));
    let runs = super::read::find_runs(root, 4, |d| d.join(MEASUREMENTS).is_dir())?;
    let mut out: Vec<RouteSource> =
        runs.into_iter().map(|(dir, rel_dir)| RouteSource { driver_id: driver_id.clone(), route_id: safe_id(&name(&dir)), rel_dir }).collect();
    out.sort();
    Ok(out)
}

fn num(v: &Value) -> Option<f64> {
    match v {
        Value::Bool(b) => Some(f64::from(u8::from(*b))),
        v => v.as_f64().filter(|x| x.is_finite()),
    }
}

fn pair(v: &Value) -> Option<[f64; 2]> {
    Some([num(v.get(0)?)?, num(v.get(1)?)?])
}

/// One measurement's pose: world (x, y, z) and yaw (rad).
fn pose(m: &Value) -> Option<([f64; 3], f64)> {
    let row = |i: usize| m["ego_matrix"].get(i).and_then(Value::as_array).map(|r| r.iter().filter_map(Value::as_f64).collect::<Vec<_>>());
    if let (Some(r0), Some(r1), Some(r2)) = (row(0), row(1), row(2)) {
        if r0.len() == 4 && r1.len() == 4 && r2.len() == 4 {
            return Some(([r0[3], r1[3], r2[3]], r1[0].atan2(r0[0])));
        }
    }
    let [x, y] = pair(&m["pos_global"])?;
    Some(([x, y, 0.0], num(&m["theta"])?))
}

/// Reads one route folder.
pub fn read(root: &Path, src: &RouteSource, hints: &RunHints) -> RouteData {
    let dir = root.join(&src.rel_dir);
    let mut data = RouteData::empty(&src.driver_id, &src.route_id, &src.rel_dir);
    let mut steps: BTreeMap<i64, (Value, [f64; 3], f64)> = BTreeMap::new();
    for p in sorted_entries(&dir.join(MEASUREMENTS)).unwrap_or_default() {
        let file = name(&p);
        let rel = format!("{}/{MEASUREMENTS}/{file}", src.rel_dir);
        let Some((n, _)) = frame_number(&file) else {
            data.diagnostics.push(Diagnostic::new(&rel, None, None, "not a step file name", Action::FileSkipped));
            continue;
        };
        match super::release::read_json(&p) {
            Ok(m) => match (pose(&m), num(&m["speed"])) {
                (Some((loc, yaw)), Some(_)) => {
                    steps.insert(n, (m, loc, yaw));
                }
                _ => {
                    let reason = "needs `ego_matrix` or `pos_global` and `theta`, and `speed`";
                    data.diagnostics.push(Diagnostic::new(&rel, Some(n), Some("pos_global"), reason, Action::FrameRejected));
                }
            },
            Err(e) => data.diagnostics.push(Diagnostic::new(&rel, Some(n), None, e, Action::FrameRejected)),
        }
    }
    let mut meta = super::metric::meta_without_route_json(src, hints, &mut data);
    let motion: BTreeMap<i64, Value> =
        steps.iter().map(|(n, (m, loc, _))| (*n, serde_json::json!({"location": loc, "speed": num(&m["speed"])}))).collect();
    meta.fps = super::metric::rate_from_log(&motion, src, &mut data);
    push_frames(&mut data, &steps, meta.fps);
    if data.frames.is_empty() {
        let rel = format!("{}/{MEASUREMENTS}", src.rel_dir);
        data.diagnostics.push(Diagnostic::new(rel, None, None, "no valid measurements", Action::RouteRejected));
        data.meta = Some(meta);
        return data;
    }
    let boxes_dir = dir.join("boxes");
    if boxes_dir.is_dir() {
        super::release::read_boxes(&boxes_dir, src, &mut data);
    }
    super::release::attach_images(root, &dir, "rgb", src, &mut data);
    data.logged_score = read_results(&dir, src, &mut data.diagnostics);
    data.meta = Some(meta);
    data
}

/// The frames of the measurements by number, logged at `fps`.
fn push_frames(data: &mut RouteData, steps: &BTreeMap<i64, (Value, [f64; 3], f64)>, fps: f64) {
    let numbers: Vec<i64> = steps.keys().copied().collect();
    let velocity = |n: i64| {
        let (m, _, yaw) = &steps[&n];
        let v = num(&m["speed"]).unwrap_or(0.0);
        [v * yaw.cos(), v * yaw.sin()]
    };
    for (i, &n) in numbers.iter().enumerate() {
        let (m, loc, yaw) = &steps[&n];
        let (prev, next) = (numbers[i.saturating_sub(1)], numbers[(i + 1).min(numbers.len() - 1)]);
        let dt = (next - prev) as f64 / fps;
        let (vp, vn) = (velocity(prev), velocity(next));
        let diff = |a: f64, b: f64| if dt > 0.0 { (b - a) / dt } else { 0.0 };
        let turn = crate::geometry::wrap_pi(steps[&next].2 - steps[&prev].2);
        let speed = num(&m["speed"]).unwrap_or(0.0);
        // carla_garage logs `brake` (a hazard) and `control_brake` (the speed controller's) as
        // bools and applies full brake for either; PDM-Lite logs the applied brake.
        let brake = match (&m["brake"], &m["control_brake"]) {
            (Value::Bool(a), Value::Bool(b)) => Some(f64::from(u8::from(*a || *b))),
            (v, _) => num(v),
        };
        let (throttle, steer) = (num(&m["throttle"]), num(&m["steer"]));
        let control = match (throttle, brake, steer) {
            (Some(throttle), Some(brake), Some(steer)) => Some(Control { throttle, brake, steer, gear: 1, hand_brake: false, reverse: false }),
            _ => None,
        };
        let expert = control.as_ref().zip(num(&m["target_speed"])).map(|(c, target_speed)| ExpertControl {
            throttle: c.throttle,
            brake: c.brake,
            steer: c.steer,
            target_speed,
        });
        let extra: Map<String, Value> = m
            .as_object()
            .map(|o| o.iter().filter(|(k, _)| !READ_KEYS.contains(&k.as_str())).map(|(k, v)| (k.clone(), v.clone())).collect())
            .unwrap_or_default();
        let parts = FrameParts {
            frame: n,
            timestamp_s: n as f64 / fps,
            location: *loc,
            rotation: [0.0, 0.0, yaw.to_degrees()],
            velocity: [speed * yaw.cos(), speed * yaw.sin(), 0.0],
            acceleration: [diff(vp[0], vn[0]), diff(vp[1], vn[1]), 0.0],
            angular_velocity: [0.0, 0.0, if dt > 0.0 { turn.to_degrees() / dt } else { 0.0 }],
            speed_mps: speed,
            speed_limit_kmh: num(&m["speed_limit"]),
            lane: None,
            lane_change_count: None,
            control: control.as_ref(),
            expert: expert.as_ref(),
            targets: pair(&m["target_point"]).zip(pair(&m["target_point_next"])),
            distance_to_front_vehicle: None,
            front_vehicle: None,
            extra: &extra,
        };
        data.frames.push(FrameRecord::from_parts(&parts, None));
    }
}

/// The route folder's leaderboard record (`results.json.gz`, or `results.json`): its name and path.
pub fn results_file(dir: &Path) -> Option<(&'static str, std::path::PathBuf)> {
    ["results.json.gz", "results.json"].into_iter().map(|f| (f, dir.join(f))).find(|(_, p)| p.is_file())
}

/// The leaderboard's record of the route ([`results_file`]), where present.
fn read_results(dir: &Path, src: &RouteSource, diags: &mut Vec<Diagnostic>) -> Option<LoggedScore> {
    let (file, path) = results_file(dir)?;
    match super::release::read_json(&path) {
        Ok(r) => Some(LoggedScore {
            status: r["status"].as_str().map(str::to_string),
            driving_score: num(&r["scores"]["score_composed"]),
            route_completion_pct: num(&r["scores"]["score_route"]),
            infraction_penalty: num(&r["scores"]["score_penalty"]),
        }),
        Err(e) => {
            diags.push(Diagnostic::new(format!("{}/{file}", src.rel_dir), None, None, e, Action::FileSkipped));
            None
        }
    }
}
