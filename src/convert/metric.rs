//! The `dmw-metric` source: roll-outs of any agent run in CARLA with the paper's logger.
//! Each run folder (found up to three levels below the root) holds
//! `metric/metric_info.json`; an optional `route.json` beside it gives the driver, route,
//! scenario and frame rate. Without it the driver is the parent folder's name (or `agent`),
//! the route is the run folder's name, the scenario is the longest scenario name the run
//! name contains, and the frame rate is assumed to be 5 Hz. Columns the log lacks are null,
//! reported once per run.

use super::diagnostics::{Action, Diagnostic};
use super::read::{name, sorted_entries, RouteData, RouteSource};
use crate::raw::metric::{MetricStep, METRIC_FILE};
use crate::raw::{Camera, RouteMeta, RAW_FORMAT};
use crate::record::{actor_rows, signal_rows, FrameParts, FrameRecord};
use crate::scenarios::ROUTES;
use serde_json::{Map, Value};
use std::collections::BTreeMap;
use std::path::Path;

/// Frame rate assumed when a run has no route.json.
pub const DEFAULT_FPS: f64 = 5.0;

/// A folder or log name made safe for a Hive partition value.
pub(crate) fn safe_id(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || "_.-".contains(c) { c } else { '_' }).collect()
}

/// Finds run folders, sorted by path.
pub fn discover(root: &Path) -> std::io::Result<Vec<RouteSource>> {
    let mut out = Vec::new();
    let mut stack = vec![(root.to_path_buf(), 0usize)];
    while let Some((dir, depth)) = stack.pop() {
        if dir.join(METRIC_FILE).is_file() {
            let rel = dir.strip_prefix(root).map(|p| p.to_string_lossy().replace('\\', "/")).unwrap_or_default();
            let parent = dir.parent().filter(|p| *p != root).map(name);
            out.push(RouteSource { driver_id: safe_id(&parent.unwrap_or_else(|| "agent".into())), route_id: safe_id(&name(&dir)), rel_dir: rel });
            continue;
        }
        if depth < 3 {
            for e in sorted_entries(&dir)?.into_iter().filter(|p| p.is_dir()) {
                stack.push((e, depth + 1));
            }
        }
    }
    out.sort();
    Ok(out)
}

/// Reads one run folder.
pub fn read_run(root: &Path, src: &RouteSource) -> RouteData {
    let dir = root.join(&src.rel_dir);
    let rel_file = format!("{}/{METRIC_FILE}", src.rel_dir);
    let mut data = RouteData::empty(&src.driver_id, &src.route_id, &src.rel_dir);
    let Some(meta) = run_meta(&dir, src, &mut data) else { return data };
    let Some(steps) = read_steps(&dir, &rel_file, &mut data.diagnostics) else { return data };
    let mut missing: BTreeMap<&'static str, usize> = BTreeMap::new();
    for (n, v) in steps {
        let step: MetricStep = match serde_path_to_error::deserialize(v) {
            Ok(s) => s,
            Err(e) => {
                let field = e.path().to_string();
                data.diagnostics.push(Diagnostic::new(&rel_file, Some(n), Some(&field), e.into_inner().to_string(), Action::FrameRejected));
                continue;
            }
        };
        for (key, absent) in [
            ("control", step.control.is_none()),
            ("expert", step.expert.is_none()),
            ("speed_limit", step.speed_limit.is_none()),
            ("lane_info", step.lane_info.is_none()),
            ("target_point", step.target_point.is_none()),
        ] {
            if absent {
                *missing.entry(key).or_insert(0) += 1;
            }
        }
        push_step(&mut data, n, &step, meta.fps);
    }
    for (key, count) in missing {
        let reason = format!("absent in {count} steps; the columns are null there");
        data.diagnostics.push(Diagnostic::new(&rel_file, None, Some(key), reason, Action::ValueSetToNull));
    }
    if data.frames.is_empty() {
        data.diagnostics.push(Diagnostic::new(&rel_file, None, None, "no valid steps", Action::RouteRejected));
    }
    data.meta = Some(meta);
    data
}

/// The run's `route.json`, or without one what the run's name tells (its scenario; the
/// frame rate assumed); None (noted) when neither exists.
fn run_meta(dir: &Path, src: &RouteSource, data: &mut RouteData) -> Option<RouteMeta> {
    match std::fs::read(dir.join("route.json")).ok().map(|b| serde_json::from_slice::<RouteMeta>(&b)) {
        Some(Ok(m)) => {
            data.driver_id = safe_id(&m.driver_id);
            data.route_id = safe_id(&m.route_id);
            Some(m)
        }
        Some(Err(e)) => {
            data.diagnostics.push(Diagnostic::new(format!("{}/route.json", src.rel_dir), None, None, e.to_string(), Action::RouteRejected));
            None
        }
        None => {
            let Some(spec) = ROUTES.iter().filter(|r| src.route_id.contains(r.scenario)).max_by_key(|r| r.scenario.len()) else {
                let reason = "no route.json, and the run name names no known scenario";
                data.diagnostics.push(Diagnostic::new(&src.rel_dir, None, None, reason, Action::RouteRejected));
                return None;
            };
            let reason = format!("no route.json: frame rate assumed {DEFAULT_FPS} Hz, scenario {} from the run name", spec.scenario);
            data.diagnostics.push(Diagnostic::new(&src.rel_dir, None, Some("fps"), reason, Action::Kept));
            Some(RouteMeta {
                format: RAW_FORMAT.into(),
                driver_id: data.driver_id.clone(),
                route_id: data.route_id.clone(),
                scenario: spec.scenario.into(),
                scenario_type: spec.scenario_type.as_str().into(),
                town: String::new(),
                weather: String::new(),
                fps: DEFAULT_FPS,
                camera: Camera { width: 0, height: 0, fov_deg: 0.0 },
                extra: Map::new(),
            })
        }
    }
}

/// The metric log's steps by number (keys that are not numbers are noted and skipped);
/// None (noted) when it cannot be read.
fn read_steps(dir: &Path, rel_file: &str, diags: &mut Vec<Diagnostic>) -> Option<BTreeMap<i64, Value>> {
    let map = match std::fs::read(dir.join(METRIC_FILE))
        .map_err(|e| e.to_string())
        .and_then(|b| serde_json::from_slice::<Map<String, Value>>(&b).map_err(|e| e.to_string()))
    {
        Err(e) => {
            diags.push(Diagnostic::new(rel_file, None, None, e, Action::RouteRejected));
            return None;
        }
        Ok(map) => map,
    };
    let mut steps = BTreeMap::new();
    for (k, v) in map {
        match k.trim().parse::<i64>() {
            Ok(n) => {
                steps.insert(n, v);
            }
            Err(_) => diags.push(Diagnostic::new(rel_file, None, Some(&k), "not a step number", Action::FileSkipped)),
        }
    }
    Some(steps)
}

/// Step `n` as a frame record with its actors and signals.
fn push_step(data: &mut RouteData, n: i64, step: &MetricStep, fps: f64) {
    let parts = FrameParts {
        frame: n,
        timestamp_s: step.timestamp.unwrap_or(n as f64 / fps),
        location: step.location,
        rotation: step.rotation,
        velocity: step.velocity,
        acceleration: step.acceleration,
        angular_velocity: step.angular_velocity,
        speed_mps: step.speed,
        speed_limit_kmh: step.speed_limit,
        lane: step.lane_info.as_ref(),
        lane_change_count: step.lane_change_count,
        control: step.control.as_ref(),
        expert: step.expert.as_ref(),
        targets: step.target_point.zip(step.target_point_next),
        distance_to_front_vehicle: step.distance_to_front_vehicle,
        front_vehicle: step.front_vehicle_info.as_ref(),
        extra: &step.extra,
    };
    data.actors.extend(actor_rows((n, step.location, step.rotation[2]), &step.other_vehicles, &step.walkers, &step.extra));
    data.signals.extend(signal_rows(n, &step.traffic_lights, &step.stop_signs));
    data.frames.push(FrameRecord::from_parts(&parts, None));
}
