//! The `dmw-metric` source: roll-outs of any agent run in CARLA with the paper's logger.
//! Each run folder (found up to three levels below the root) holds
//! `metric/metric_info.json`; an optional `route.json` beside it gives the driver, route,
//! scenario and frame rate. Without it the driver is the parent folder's name (or `agent`),
//! the route is the run folder's name, the frame rate is assumed to be 5 Hz, and the
//! scenario is, in order, the one `--scenario` names, the one a `--routes FILE.xml` route
//! file gives the route whose id the run's folder name holds, or the longest scenario name
//! the run name contains; a run whose scenario stays unknown is kept with a null scenario and
//! a warning. Columns the log lacks are null, reported once per run. Diagnostics name paths
//! relative to the root (`.` for the root itself).

use super::diagnostics::{Action, Diagnostic};
use super::read::{name, FpsSource, RouteData, RouteSource};
use crate::raw::metric::{MetricStep, METRIC_FILE};
use crate::raw::route_file::{self, RouteEntry};
use crate::raw::{Camera, RouteMeta, RAW_FORMAT};
use crate::record::{actor_rows, signal_rows, FrameParts, FrameRecord};
use crate::scenarios::ROUTES;
use serde_json::{Map, Value};
use std::collections::BTreeMap;
use std::path::Path;

/// Frame rate assumed when a run has no route.json and its log does not tell
/// ([`super::rate`]).
pub const DEFAULT_FPS: f64 = 5.0;

/// What the user says of runs without a route.json (`--scenario`, `--routes`).
#[derive(Debug, Clone, Default)]
pub struct RunHints {
    pub scenario: Option<String>,
    /// A route file's routes by id, and its path (for the diagnostics).
    pub routes: Option<(String, BTreeMap<String, RouteEntry>)>,
}

impl RunHints {
    /// The hints of `c`; the route file is read here (an error names it).
    pub fn of(c: &super::ConvertConfig) -> Result<Self, super::ConvertError> {
        let routes = match &c.routes_file {
            Some(p) => Some((p.display().to_string(), route_file::read(p).map_err(super::ConvertError::RouteFile)?)),
            None => None,
        };
        Ok(RunHints { scenario: c.scenario.clone(), routes })
    }

    /// The scenario of run `src` (its name and folder path), and how it was found.
    pub(crate) fn scenario_of(&self, src: &RouteSource) -> Option<(String, String, String)> {
        if let Some(s) = &self.scenario {
            return Some((s.clone(), String::new(), "--scenario".into()));
        }
        if let Some((file, routes)) = &self.routes {
            let tokens = src.rel_dir.split(|c: char| !c.is_ascii_digit()).filter(|t| !t.is_empty());
            if let Some((id, e)) = tokens.filter_map(|t| routes.get_key_value(t.trim_start_matches('0')).or(routes.get_key_value(t))).next() {
                return Some((e.scenario.clone(), e.town.clone(), format!("route {id} of {file}")));
            }
        }
        let spec = ROUTES.iter().filter(|r| src.route_id.contains(r.scenario)).max_by_key(|r| r.scenario.len())?;
        Some((spec.scenario.into(), String::new(), "the run name".into()))
    }
}

/// `name` inside run folder `rel_dir` (relative to the root; empty for the root itself).
fn in_run(rel_dir: &str, name: &str) -> String {
    if rel_dir.is_empty() {
        name.to_string()
    } else {
        format!("{rel_dir}/{name}")
    }
}

/// The run folder as diagnostics name it.
fn run_path(rel_dir: &str) -> String {
    if rel_dir.is_empty() {
        ".".into()
    } else {
        rel_dir.to_string()
    }
}

/// A folder or log name made safe for a Hive partition value.
pub(crate) fn safe_id(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || "_.-".contains(c) { c } else { '_' }).collect()
}

/// Finds run folders, sorted by path.
pub fn discover(root: &Path) -> std::io::Result<Vec<RouteSource>> {
    let runs = super::read::find_runs(root, 3, |d| d.join(METRIC_FILE).is_file())?;
    let mut out: Vec<RouteSource> = runs
        .into_iter()
        .map(|(dir, rel_dir)| {
            let parent = dir.parent().filter(|p| *p != root).map(name);
            RouteSource { driver_id: safe_id(&parent.unwrap_or_else(|| "agent".into())), route_id: safe_id(&name(&dir)), rel_dir }
        })
        .collect();
    out.sort();
    Ok(out)
}

/// Reads one run folder.
pub fn read_run(root: &Path, src: &RouteSource, hints: &RunHints) -> RouteData {
    let dir = root.join(&src.rel_dir);
    let rel_file = in_run(&src.rel_dir, METRIC_FILE);
    let mut data = RouteData::empty(&src.driver_id, &src.route_id, &src.rel_dir);
    let Some(mut meta) = run_meta(&dir, src, hints, &mut data) else { return data };
    let Some(steps) = read_steps(&dir, &rel_file, &mut data.diagnostics) else { return data };
    if !dir.join("route.json").is_file() {
        meta.fps = rate_from_log(&steps, src, &mut data);
    }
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
        if data.inferred.ego_extent_m.is_none() {
            data.inferred.ego_extent_m = step.extra.get("bounding_box_extent").and_then(extent_of);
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

/// The frame rate of a log that states none, from its motion ([`super::rate`]), or
/// [`DEFAULT_FPS`] where the motion does not tell; noted in a diagnostic on `fps` (`info`
/// when inferred, `kept` when assumed).
/// `steps` hold `location` and `speed` by step.
pub(crate) fn rate_from_log(steps: &BTreeMap<i64, Value>, src: &RouteSource, data: &mut RouteData) -> f64 {
    let (fps, reason, action) = match super::rate::infer(steps) {
        Ok(r) => {
            data.inferred.fps_source = FpsSource::Inferred;
            let why =
                format!("frame rate {} Hz, from the log (median |Δlocation| / speed {:.4} s over {} step pairs)", r.fps, r.median_dt_s, r.pairs);
            (r.fps, why, Action::Info)
        }
        Err(why) => {
            data.inferred.fps_source = FpsSource::Assumed;
            (DEFAULT_FPS, format!("frame rate assumed {DEFAULT_FPS} Hz ({why})"), Action::Kept)
        }
    };
    data.diagnostics.push(Diagnostic::new(run_path(&src.rel_dir), None, Some("fps"), format!("no route.json: {reason}"), action));
    fps
}

/// The run's `route.json`, or without one what the hints and the run's name tell (its
/// scenario, null with a warning when none does; the frame rate assumed); None (noted) when
/// route.json is there but unreadable.
fn run_meta(dir: &Path, src: &RouteSource, hints: &RunHints, data: &mut RouteData) -> Option<RouteMeta> {
    match std::fs::read(dir.join("route.json")).ok().map(|b| serde_json::from_slice::<RouteMeta>(&b)) {
        Some(Ok(m)) => {
            data.driver_id = safe_id(&m.driver_id);
            data.route_id = safe_id(&m.route_id);
            Some(m)
        }
        Some(Err(e)) => {
            data.diagnostics.push(Diagnostic::new(in_run(&src.rel_dir, "route.json"), None, None, e.to_string(), Action::RouteRejected));
            None
        }
        None => Some(meta_without_route_json(src, hints, data)),
    }
}

/// What the hints and the run's name tell of a run without route.json: its scenario (null
/// with a warning when none does) and the frame rate assumed ([`DEFAULT_FPS`]).
pub(crate) fn meta_without_route_json(src: &RouteSource, hints: &RunHints, data: &mut RouteData) -> RouteMeta {
    let run = run_path(&src.rel_dir);
    let (scenario, town) = match hints.scenario_of(src) {
        Some((scenario, town, how)) => {
            let reason = format!("no route.json: scenario {scenario} from {how}");
            data.diagnostics.push(Diagnostic::new(&run, None, Some("scenario"), reason, Action::Info));
            (scenario, town)
        }
        None => {
            let reason = "no route.json and no scenario found (the run name names none): kept with a null scenario; \
                 pass --scenario NAME or --routes FILE.xml so that align-score can score it";
            data.diagnostics.push(Diagnostic::new(&run, None, Some("scenario"), reason, Action::ValueSetToNull));
            (String::new(), String::new())
        }
    };
    let scenario_type = ROUTES.iter().find(|r| r.scenario == scenario).map_or(String::new(), |r| r.scenario_type.as_str().into());
    RouteMeta {
        format: RAW_FORMAT.into(),
        driver_id: data.driver_id.clone(),
        route_id: data.route_id.clone(),
        scenario,
        scenario_type,
        town,
        weather: String::new(),
        fps: DEFAULT_FPS,
        camera: Camera { width: 0, height: 0, fov_deg: 0.0 },
        extra: Map::new(),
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

/// Half extents `[x, y, z]` (m) written as a list or as CARLA's `{x, y, z}`; None unless all three are finite.
pub(crate) fn extent_of(v: &Value) -> Option<[f64; 3]> {
    let get = |i: usize, k: &str| v.get(i).or_else(|| v.get(k)).and_then(Value::as_f64).filter(|x| x.is_finite());
    Some([get(0, "x")?, get(1, "y")?, get(2, "z")?])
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
