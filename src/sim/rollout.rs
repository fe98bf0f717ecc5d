//! Roll-outs as recordings: an episode written in the pdd-raw layout
//! (`routes/<driver>/<route>/{route.json, anno/NNNN.json}`), so `pdd convert`, `pdd stats`
//! and `pdd align-score` read it like any log. In the synthetic world every frame is written
//! as the world logged it (the expert's controls and target speed planned at the simulated
//! ego's state, the actors around the simulated ego). In the log replay the ego's keys come
//! from the simulation; what the simulator does not model comes from the log — at the logged frame nearest along the
//! path: height, roll and pitch, the speed limit, lane information and lane change count,
//! the expert's controls and target speed; at the same time of the log: the other actors
//! (or the reactive vehicles where the simulation moved them) and the signals. Roll-outs
//! carry no camera images: `route.json` says so with `"has_images": false`.
//! `route.json` also tags the roll-out (`rollout`: policy, variant, conditioning driver,
//! logged driver, style and instruction, and the episode's outcome).

use super::engine::{Episode, Row};
use super::error::SimError;
use super::world::{ActorState, LoggedRoute};
use crate::dataset::columns::{bool_col, f64_col, i64_col, str_col};
use crate::dataset::{Dataset, PolarsContext};
use crate::geometry::{forward, right};
use crate::raw::frame::{
    Actor, ActorTransform, Control, ExpertControl, FrameAnno, FrontVehicleInfo, LaneInfo, Rotation, StopSign, TrafficLight, Xyz,
};
use crate::raw::layout::RawLayout;
use crate::raw::route::{Camera, RouteMeta, HAS_IMAGES_KEY, RAW_FORMAT};
use crate::record::ActorKind;
use polars::prelude::*;
use serde::Serialize;
use serde_json::{Map, Value};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What a roll-out takes from its log beyond [`LoggedRoute`].
#[derive(Debug, Clone)]
pub struct LogDetail {
    pub meta: RouteMeta,
    /// Per logged frame.
    frames: Vec<FrameDetail>,
    /// Raw actors per logged frame, with their kind.
    actors: Vec<Vec<(ActorKind, Actor)>>,
    lights: Vec<Vec<TrafficLight>>,
    stops: Vec<Vec<StopSign>>,
}

#[derive(Debug, Clone, Default)]
struct FrameDetail {
    z_m: f64,
    roll_deg: f64,
    pitch_deg: f64,
    lane: Option<LaneInfo>,
    lane_change_count: i64,
    expert: [f64; 4],
}

fn bad(path: &Path, reason: String) -> SimError {
    SimError::Data { path: path.to_path_buf(), reason }
}

/// Reads the log detail of `driver` on `route` (frames in the order of `r.frames`).
pub fn load_detail(ds: &Dataset, r: &LoggedRoute) -> Result<LogDetail, SimError> {
    let meta = route_meta(ds, r)?;
    let index: BTreeMap<i64, usize> = r.frames.iter().enumerate().map(|(i, f)| (f.frame, i)).collect();
    let frames = frame_details(ds, r, &index)?;
    let actors = logged_actors(ds, r, &index)?;
    let (lights, stops) = logged_signals(ds, r, &index)?;
    Ok(LogDetail { meta, frames, actors, lights, stops })
}

/// The route's `route.json` as its routes.parquet row describes it.
fn route_meta(ds: &Dataset, r: &LoggedRoute) -> Result<RouteMeta, SimError> {
    let (driver, route) = (r.driver.as_str(), r.route.as_str());
    let info_path = ds.root.join("routes.parquet");
    let info = ds.routes()?.filter(col("driver_id").eq(lit(driver)).and(col("route_id").eq(lit(route)))).collect().at(&info_path)?;
    if info.height() != 1 {
        return Err(bad(&info_path, format!("{} rows for {driver}/{route}", info.height())));
    }
    let s1 = |c: &str| str_col(&info, c).map(|v| v.into_iter().next().unwrap_or_default());
    let f1 = |c: &str| f64_col(&info, c).map(|v| v.into_iter().next().flatten());
    Ok(RouteMeta {
        format: RAW_FORMAT.into(),
        driver_id: driver.into(),
        route_id: route.into(),
        scenario: s1("scenario")?,
        scenario_type: s1("scenario_type")?,
        town: s1("town")?,
        weather: s1("weather")?,
        fps: f1("fps")?.unwrap_or(1.0 / r.dt_s),
        camera: Camera {
            width: f1("camera_width")?.unwrap_or(0.0) as u32,
            height: f1("camera_height")?.unwrap_or(0.0) as u32,
            fov_deg: f1("camera_fov_deg")?.unwrap_or(0.0),
        },
        extra: Map::new(),
    })
}

/// What the simulator does not model of each logged frame (index-aligned with `r.frames`).
fn frame_details(ds: &Dataset, r: &LoggedRoute, index: &BTreeMap<i64, usize>) -> Result<Vec<FrameDetail>, SimError> {
    let (driver, route) = (r.driver.as_str(), r.route.as_str());
    let n = r.frames.len();
    let mut frames = vec![FrameDetail::default(); n];
    let fpath = ds.partition_path("frames", driver, route);
    let f = ds.route_table("frames", driver, route)?.ok_or_else(|| bad(&fpath, "no frames".into()))?;
    let fr = i64_col(&f, "frame")?;
    let (z, roll, pitch, width) = (f64_col(&f, "z_m")?, f64_col(&f, "roll_deg")?, f64_col(&f, "pitch_deg")?, f64_col(&f, "lane_width_m")?);
    let (lane_id, changes) = (i64_col(&f, "lane_id")?, i64_col(&f, "lane_change_count")?);
    let lane_type = str_col(&f, "lane_type")?;
    let junction = bool_col(&f, "is_junction")?;
    let (et, eb, es, ev) =
        (f64_col(&f, "expert_throttle")?, f64_col(&f, "expert_brake")?, f64_col(&f, "expert_steer")?, f64_col(&f, "expert_target_speed_mps")?);
    for i in 0..f.height() {
        let Some(&k) = fr[i].and_then(|x| index.get(&x)) else { continue };
        frames[k] = FrameDetail {
            z_m: z[i].unwrap_or(0.0),
            roll_deg: roll[i].unwrap_or(0.0),
            pitch_deg: pitch[i].unwrap_or(0.0),
            lane: lane_id[i].map(|id| LaneInfo {
                lane_id: id,
                lane_type: lane_type[i].clone(),
                lane_width: width[i].unwrap_or(0.0),
                is_junction: junction[i].unwrap_or(false),
            }),
            lane_change_count: changes[i].unwrap_or(0),
            expert: [et[i].unwrap_or(0.0), eb[i].unwrap_or(0.0), es[i].unwrap_or(0.0), ev[i].unwrap_or(0.0)],
        };
    }

    Ok(frames)
}

/// The raw actors of each logged frame, with their kind.
fn logged_actors(ds: &Dataset, r: &LoggedRoute, index: &BTreeMap<i64, usize>) -> Result<Vec<Vec<(ActorKind, Actor)>>, SimError> {
    let (driver, route) = (r.driver.as_str(), r.route.as_str());
    let n = r.frames.len();
    let mut actors = vec![Vec::new(); n];
    if let Some(a) = ds.route_table("actors", driver, route)? {
        let (fr, id) = (i64_col(&a, "frame")?, i64_col(&a, "actor_id")?);
        let (kind, ty) = (str_col(&a, "kind")?, str_col(&a, "type")?);
        let c = |name: &str| f64_col(&a, name);
        let (x, y, z, yaw) = (c("x_m")?, c("y_m")?, c("z_m")?, c("yaw_deg")?);
        let (vx, vy, vz) = (c("vx_mps")?, c("vy_mps")?, c("vz_mps")?);
        let (ex, ey, ez) = (c("extent_x_m")?, c("extent_y_m")?, c("extent_z_m")?);
        let g = |v: &[Option<f64>], i: usize| v[i].unwrap_or(0.0);
        for i in 0..a.height() {
            let (Some(&k), Some(id)) = (fr[i].and_then(|x| index.get(&x)), id[i]) else { continue };
            let code = ActorKind::of_row(&kind[i], &ty[i]);
            let velocity = Xyz { x: g(&vx, i), y: g(&vy, i), z: g(&vz, i) };
            actors[k].push((
                code,
                Actor {
                    id,
                    type_id: ty[i].clone(),
                    speed_kmh: 3.6 * (velocity.x.powi(2) + velocity.y.powi(2) + velocity.z.powi(2)).sqrt(),
                    transform: ActorTransform {
                        location: Xyz { x: g(&x, i), y: g(&y, i), z: g(&z, i) },
                        rotation: Rotation { roll: 0.0, pitch: 0.0, yaw: g(&yaw, i) },
                    },
                    velocity,
                    bounding_box_extent: Xyz { x: g(&ex, i), y: g(&ey, i), z: g(&ez, i) },
                    extra: Map::new(),
                },
            ));
        }
    }

    Ok(actors)
}

/// The traffic lights and stop signs of each logged frame.
#[allow(clippy::type_complexity)]
fn logged_signals(ds: &Dataset, r: &LoggedRoute, index: &BTreeMap<i64, usize>) -> Result<(Vec<Vec<TrafficLight>>, Vec<Vec<StopSign>>), SimError> {
    let (driver, route) = (r.driver.as_str(), r.route.as_str());
    let n = r.frames.len();
    let (mut lights, mut stops) = (vec![Vec::new(); n], vec![Vec::new(); n]);
    if let Some(s) = ds.route_table("signals", driver, route)? {
        let (fr, id) = (i64_col(&s, "frame")?, i64_col(&s, "signal_id")?);
        let (kind, state) = (str_col(&s, "kind")?, str_col(&s, "state")?);
        let (x, y, z) = (f64_col(&s, "x_m")?, f64_col(&s, "y_m")?, f64_col(&s, "z_m")?);
        for i in 0..s.height() {
            let (Some(&k), Some(id)) = (fr[i].and_then(|x| index.get(&x)), id[i]) else { continue };
            let location = Xyz { x: x[i].unwrap_or(0.0), y: y[i].unwrap_or(0.0), z: z[i].unwrap_or(0.0) };
            if kind[i] == "traffic_light" {
                lights[k].push(TrafficLight { id, state: state[i].clone(), location, distance: 0.0, affects_ego: false });
            } else {
                stops[k].push(StopSign { id, location, distance: 0.0, affects_ego: false });
            }
        }
    }
    Ok((lights, stops))
}

/// The tag a roll-out's route.json carries under `rollout`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RolloutTag {
    pub policy: String,
    pub variant: String,
    /// Whose profile conditioned the policy (also the recording's driver_id).
    pub conditioning_driver: String,
    /// Whose log was replayed around it.
    pub logged_driver: String,
    /// `none`, `conservative`, `neutral` or `aggressive`.
    pub style: String,
    pub instruction: Option<String>,
    /// The world the roll-out ran in.
    pub world: super::WorldKind,
    pub reactive: bool,
    pub end: super::End,
    pub route_completion: f64,
    pub driving_score: f64,
    pub success: bool,
    pub infractions: Vec<super::score::Infraction>,
}

fn r4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

/// Writes `e` (simulated on `route`, with `detail` from its log) under `root` as
/// `routes/<tag.conditioning_driver>/<route>/` (callers stage the whole root). An episode of
/// the synthetic world is written as the world logged it ([`Episode::frames`]); a log-replay
/// episode from its trace and the log.
pub fn write(
    root: &Path,
    route: &LoggedRoute,
    detail: &LogDetail,
    e: &Episode,
    tag: &RolloutTag,
    vehicle_half_length_m: f64,
) -> Result<PathBuf, SimError> {
    let dir = write_route_json(root, &route.route, detail, tag)?;
    let write_anno = |i: usize, anno: &FrameAnno| {
        let path = RawLayout::anno(&dir, i, false);
        std::fs::write(&path, serde_json::to_vec(anno).map_err(|err| bad(&path, err.to_string()))?).map_err(io(&path))
    };
    match &e.frames {
        Some(frames) => {
            for (i, anno) in frames.iter().enumerate() {
                write_anno(i, anno)?;
            }
        }
        None => {
            for (i, row) in e.trace.iter().enumerate() {
                let anno = frame_anno(route, detail, e, i, row, vehicle_half_length_m).map_err(|err| bad(&dir, err.to_string()))?;
                write_anno(i, &anno)?;
            }
        }
    }
    Ok(dir)
}

/// Creates the roll-out's folder and writes its `route.json`: the log's, as the conditioning
/// driver's, without images, tagged.
fn write_route_json(root: &Path, route_id: &str, detail: &LogDetail, tag: &RolloutTag) -> Result<PathBuf, SimError> {
    let dir = RawLayout::new(root).route_dir(&tag.conditioning_driver, route_id);
    std::fs::create_dir_all(dir.join("anno")).map_err(io(&dir))?;
    let mut meta = detail.meta.clone();
    meta.driver_id = tag.conditioning_driver.clone();
    meta.extra.insert(HAS_IMAGES_KEY.into(), Value::Bool(false));
    meta.extra.insert("rollout".into(), serde_json::to_value(tag).map_err(|err| bad(&dir, err.to_string()))?);
    std::fs::write(RawLayout::route_json(&dir), serde_json::to_vec_pretty(&meta).map_err(|err| bad(&dir, err.to_string()))?).map_err(io(&dir))?;
    Ok(dir)
}

fn io(p: &Path) -> impl FnOnce(std::io::Error) -> SimError {
    let p = p.to_path_buf();
    move |err: std::io::Error| SimError::Data { path: p, reason: err.to_string() }
}

/// Row `i` of the episode as a frame annotation: the ego's keys from the simulation, the
/// rest from the log (see the module's description).
fn frame_anno(
    route: &LoggedRoute,
    detail: &LogDetail,
    e: &Episode,
    i: usize,
    row: &Row,
    vehicle_half_length_m: f64,
) -> Result<FrameAnno, serde_json::Error> {
    let k = i.min(route.frames.len() - 1);
    let fd = &detail.frames[row.log_frame];
    let lf = &route.frames[row.log_frame];
    let (pos, yaw) = ([row.x_m, row.y_m], row.yaw_rad);
    let (fw, rt) = (forward(yaw), right(yaw));
    let a_lat = row.speed_mps * row.yaw_rate_rps;
    let acc = [row.accel_lon_mps2 * fw[0] + a_lat * rt[0], row.accel_lon_mps2 * fw[1] + a_lat * rt[1]];
    let (vehicles, walkers, statics) = frame_actors(detail, e, i, k);
    let (distance_to_front_vehicle, front_vehicle_info) = match row.front.and_then(|(id, d, _)| vehicles.iter().find(|a| a.id == id).map(|a| (a, d)))
    {
        Some((a, d)) => (
            r4(d),
            Some(FrontVehicleInfo {
                id: a.id,
                type_id: a.type_id.clone(),
                location: [a.transform.location.x, a.transform.location.y, a.transform.location.z],
                velocity: [a.velocity.x, a.velocity.y, a.velocity.z],
                speed_kmh: a.speed_kmh,
                color: String::new(),
            }),
        ),
        None => (-1.0, None),
    };
    let (traffic_lights, stop_signs) = frame_signals(route, detail, k, pos, row.s_m + vehicle_half_length_m);
    let (tp, tn) = route.targets_at(row.s_m, pos, yaw);
    let mut extra = Map::new();
    if !statics.is_empty() {
        extra.insert("static_objects".into(), serde_json::to_value(&statics)?);
    }
    Ok(FrameAnno {
        frame: i as i64,
        timestamp: r4(route.frames[0].t_s + row.t_s),
        location: [r4(pos[0]), r4(pos[1]), r4(fd.z_m)],
        rotation: [fd.roll_deg, fd.pitch_deg, r4(crate::geometry::wrap_pi(yaw).to_degrees())],
        velocity: [r4(row.speed_mps * fw[0]), r4(row.speed_mps * fw[1]), 0.0],
        acceleration: [r4(acc[0]), r4(acc[1]), 0.0],
        angular_velocity: [0.0, 0.0, r4(row.yaw_rate_rps.to_degrees())],
        forward_vector: [fw[0], fw[1], 0.0],
        right_vector: [rt[0], rt[1], 0.0],
        speed: r4(row.speed_mps),
        speed_limit: if lf.speed_limit_kmh.is_finite() { lf.speed_limit_kmh } else { 0.0 },
        lane_info: fd.lane.clone().unwrap_or(LaneInfo { lane_id: 0, lane_type: "Unknown".into(), lane_width: 0.0, is_junction: false }),
        lane_change_count: fd.lane_change_count,
        control: Control {
            throttle: r4(row.pedals[0]),
            brake: r4(row.pedals[1]),
            steer: r4(row.pedals[2]),
            gear: 1,
            hand_brake: false,
            reverse: false,
        },
        expert: ExpertControl { throttle: fd.expert[0], brake: fd.expert[1], steer: fd.expert[2], target_speed: fd.expert[3] },
        target_point: [r4(tp[0]), r4(tp[1])],
        target_point_next: [r4(tn[0]), r4(tn[1])],
        distance_to_front_vehicle,
        front_vehicle_info,
        other_vehicles: vehicles,
        walkers,
        traffic_lights,
        stop_signs,
        extra,
    })
}

/// The other actors at row `i` (logged frame `k`): the log's, with the reactive vehicles
/// where the simulation moved them; (vehicles, walkers, static objects).
fn frame_actors(detail: &LogDetail, e: &Episode, i: usize, k: usize) -> (Vec<Actor>, Vec<Actor>, Vec<Actor>) {
    let moved: Option<BTreeMap<i64, &ActorState>> = e.reactive_actors.as_ref().map(|ra| ra[i].iter().map(|a| (a.id, a)).collect());
    let (mut vehicles, mut walkers, mut statics) = (Vec::new(), Vec::new(), Vec::new());
    for (code, a) in &detail.actors[k] {
        let mut a = a.clone();
        if let (ActorKind::Vehicle, Some(m)) = (code, &moved) {
            let Some(s) = m.get(&a.id) else { continue };
            let (v, h) = (s.speed_mps, s.obb.yaw_rad);
            a.transform.location.x = r4(s.obb.center[0]);
            a.transform.location.y = r4(s.obb.center[1]);
            a.transform.rotation.yaw = r4(h.to_degrees());
            a.velocity = Xyz { x: r4(v * h.cos()), y: r4(v * h.sin()), z: 0.0 };
            a.speed_kmh = r4(3.6 * v);
        }
        match code {
            ActorKind::Vehicle => vehicles.push(a),
            ActorKind::Walker => walkers.push(a),
            ActorKind::Static => statics.push(a),
        }
    }
    (vehicles, walkers, statics)
}

/// The logged frame `k`'s lights and stop signs as seen from the ego at `pos` (its front at
/// `front_s` on the path): their distances, and whether each still governs it.
fn frame_signals(route: &LoggedRoute, detail: &LogDetail, k: usize, pos: [f64; 2], front_s: f64) -> (Vec<TrafficLight>, Vec<StopSign>) {
    let dist = |l: &Xyz| r4(((l.x - pos[0]).powi(2) + (l.y - pos[1]).powi(2)).sqrt());
    let governs = |id: i64, lights: bool| {
        let line = if lights {
            route.lights.iter().find(|l| l.id == id).map(|l| l.s_stop_m)
        } else {
            route.stop_signs.iter().find(|s| s.id == id).map(|s| s.s_stop_m)
        };
        line.is_some_and(|s| front_s < s + 0.5)
    };
    let traffic_lights =
        detail.lights[k].iter().map(|l| TrafficLight { distance: dist(&l.location), affects_ego: governs(l.id, true), ..l.clone() }).collect();
    let stop_signs =
        detail.stops[k].iter().map(|s| StopSign { distance: dist(&s.location), affects_ego: governs(s.id, false), ..s.clone() }).collect();
    (traffic_lights, stop_signs)
}
