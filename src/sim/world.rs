//! One logged route as the simulator replays it, read from the converted dataset (its
//! `frames`, `actors` and `signals` partitions): the ego's logged path (resampled every
//! 0.5 m) and states, every other actor's box per frame, the traffic lights that govern
//! the ego with their state per frame, and the stop signs, each placed on the path.

use super::error::SimError;
use super::obb::Obb;
use crate::dataset::columns::{bool_col, f64_col, i64_col, str_col};
use crate::dataset::{Dataset, PolarsContext};
use crate::geometry::{to_local, Path, P2};
use crate::kinematics::Pedals;
use crate::record::ActorKind;
use crate::synth::scene::LightState;
use polars::prelude::*;
use std::collections::BTreeMap;

/// Path resolution (m).
pub const PATH_STEP_M: f64 = 0.5;
/// Lights and stop signs farther than this from the path are not the ego's.
const SIGNAL_MAX_OFFSET_M: f64 = 15.0;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoggedFrame {
    pub frame: i64,
    pub t_s: f64,
    pub pos: P2,
    pub yaw_rad: f64,
    pub speed_mps: f64,
    /// The driver's logged controls (unknown values read as 0).
    pub pedals: Pedals,
    /// Arc length of the logged position along the path.
    pub s_m: f64,
    /// What a policy reads from the log at this place (NaN where unknown).
    pub speed_limit_kmh: f64,
    pub expert_target_mps: f64,
    /// The logged route target points (next and the one after), in the logged pose's ego frame.
    pub target_point: [f64; 2],
    pub target_point_next: [f64; 2],
    /// 1 in a junction, 0 outside, NaN unknown.
    pub is_junction: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActorState {
    pub id: i64,
    pub kind: ActorKind,
    pub obb: Obb,
    pub speed_mps: f64,
    /// Never moves over the episode (parked cars, props): not part of the traffic.
    pub parked: bool,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Light {
    pub id: i64,
    pub s_stop_m: f64,
    /// Its state at each logged frame (index-aligned with `frames`).
    pub state: Vec<LightState>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopSign {
    pub id: i64,
    pub s_stop_m: f64,
}

#[derive(Debug, Clone)]
pub struct LoggedRoute {
    pub driver: String,
    pub route: String,
    pub scenario: String,
    pub dt_s: f64,
    pub path: Path,
    pub frames: Vec<LoggedFrame>,
    /// Other actors per logged frame (index-aligned with `frames`).
    pub actors: Vec<Vec<ActorState>>,
    pub lights: Vec<Light>,
    pub stop_signs: Vec<StopSign>,
}

/// Spacing of route target points (m), as in PDD's logs.
pub const TARGET_SPACING_M: f64 = 10.0;

/// The route target points of an ego at `pos`, heading `yaw_rad`, at arc length `s_m` along
/// `path`: the first path point of the 10 m grid at least 5 m ahead and the one after, in
/// the ego's frame (the log replay's rule, and a CARLA agent's along its global plan).
pub fn route_targets(path: &Path, s_m: f64, pos: P2, yaw_rad: f64) -> ([f64; 2], [f64; 2]) {
    route_targets_at(path, s_m, 0.0, pos, yaw_rad)
}

/// [`route_targets`]' two points moved to `d_m` across the path (m, to the right): at the
/// ego's own offset, the points of its lane held ([`crate::sim::Situation::hold_point`]).
pub fn route_targets_at(path: &Path, s_m: f64, d_m: f64, pos: P2, yaw_rad: f64) -> ([f64; 2], [f64; 2]) {
    let first = ((s_m + 5.0) / TARGET_SPACING_M).ceil() * TARGET_SPACING_M;
    let at = |s: f64| to_local(path.world(s, d_m), pos, yaw_rad);
    (at(first), at(first + TARGET_SPACING_M))
}

impl LoggedRoute {
    /// The route target points of an ego at `pos`, heading `yaw_rad`, at arc length `s_m`:
    /// on the logged path, the first waypoint of the 10 m grid at least 5 m ahead and the one
    /// after (the spacing PDD's logs use), in the ego's frame. The ego is thus guided along
    /// the path the driver drove, lane changes and overtakes included.
    pub fn targets_at(&self, s_m: f64, pos: P2, yaw_rad: f64) -> ([f64; 2], [f64; 2]) {
        route_targets(&self.path, s_m, pos, yaw_rad)
    }

    /// The logged frame for the simulated ego at arc length `s` and time `t_s` (from the
    /// start): among the frames within `tolerance_m` of `s` along the path, the one logged
    /// nearest in time (a driver waiting at a light logs many frames at one place), else the
    /// nearest along the path. `hint` is the previous answer.
    pub fn frame_near(&self, s: f64, t_s: f64, hint: usize, tolerance_m: f64) -> usize {
        let f = &self.frames;
        let mut i = hint.min(f.len().saturating_sub(1));
        while i + 1 < f.len() && (f[i + 1].s_m - s).abs() <= (f[i].s_m - s).abs() {
            i += 1;
        }
        while i > 0 && (f[i - 1].s_m - s).abs() < (f[i].s_m - s).abs() {
            i -= 1;
        }
        if (f[i].s_m - s).abs() > tolerance_m {
            return i;
        }
        let (mut lo, mut hi) = (i, i);
        while lo > 0 && (f[lo - 1].s_m - s).abs() <= tolerance_m {
            lo -= 1;
        }
        while hi + 1 < f.len() && (f[hi + 1].s_m - s).abs() <= tolerance_m {
            hi += 1;
        }
        let t0 = f[0].t_s;
        (lo..=hi).min_by(|&a, &b| (f[a].t_s - t0 - t_s).abs().total_cmp(&(f[b].t_s - t0 - t_s).abs())).unwrap_or(i)
    }
}

/// Reads the logged route of `driver` on `route`.
pub fn load(ds: &Dataset, driver: &str, route: &str) -> Result<LoggedRoute, SimError> {
    let where_ = ds.partition_path("frames", driver, route);
    let bad = |reason: String| SimError::Data { path: where_.clone(), reason };
    let f = ds.route_table("frames", driver, route)?.ok_or_else(|| bad("no frames for this driver and route".into()))?;
    if f.height() < 2 {
        return Err(bad(format!("{} frames: a route needs at least 2", f.height())));
    }
    let (fr, t) = (i64_col(&f, "frame")?, f64_col(&f, "timestamp_s")?);
    let (x, y, yaw, v) = (f64_col(&f, "x_m")?, f64_col(&f, "y_m")?, f64_col(&f, "yaw_deg")?, f64_col(&f, "speed_mps")?);
    let (th, br, st) = (f64_col(&f, "throttle")?, f64_col(&f, "brake")?, f64_col(&f, "steer")?);
    let (lim, exp, tx, ty) = (
        f64_col(&f, "speed_limit_kmh")?,
        f64_col(&f, "expert_target_speed_mps")?,
        f64_col(&f, "target_point_x_m")?,
        f64_col(&f, "target_point_y_m")?,
    );
    let (nx, ny) = (f64_col(&f, "target_point_next_x_m")?, f64_col(&f, "target_point_next_y_m")?);
    let junction = bool_col(&f, "is_junction")?;
    let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
    let mut frames = Vec::with_capacity(f.height());
    for i in 0..f.height() {
        let (Some(frame), Some(px), Some(py), Some(yw)) = (fr[i], x[i], y[i], yaw[i]) else {
            return Err(bad(format!("frame row {i}: frame, x_m, y_m and yaw_deg are required")));
        };
        let pedals = Pedals { throttle: th[i].unwrap_or(0.0), brake: br[i].unwrap_or(0.0), steer: st[i].unwrap_or(0.0) };
        frames.push(LoggedFrame {
            frame,
            t_s: t[i].unwrap_or(f64::NAN),
            pos: [px, py],
            yaw_rad: yw.to_radians(),
            speed_mps: v[i].unwrap_or(0.0),
            pedals,
            s_m: 0.0,
            speed_limit_kmh: nan(lim[i]),
            expert_target_mps: nan(exp[i]),
            target_point: [nan(tx[i]), nan(ty[i])],
            target_point_next: [nan(nx[i]), nan(ny[i])],
            is_junction: junction[i].map_or(f64::NAN, f64::from),
        });
    }
    let dt_s = {
        let span = frames.last().map_or(0.0, |l| l.t_s) - frames[0].t_s;
        if span.is_finite() && span > 0.0 {
            span / (frames.len() - 1) as f64
        } else {
            0.2
        }
    };
    let pts: Vec<P2> = frames.iter().map(|f| f.pos).collect();
    let path = Path::from_points(&pts, frames[0].yaw_rad.to_degrees(), PATH_STEP_M);
    let mut s_hint = 0.0;
    for lf in frames.iter_mut() {
        let (s, _) = path.project(lf.pos, s_hint, 20.0);
        lf.s_m = s;
        s_hint = s;
    }
    let index: BTreeMap<i64, usize> = frames.iter().enumerate().map(|(i, f)| (f.frame, i)).collect();
    let mut actors = load_actors(ds, driver, route, &index, frames.len())?;
    hold_between_observations(&mut actors, &frames);
    let (lights, stop_signs) = load_signals(ds, driver, route, &index, &frames, &path)?;
    let info = ds
        .routes()?
        .filter(col("driver_id").eq(lit(driver)).and(col("route_id").eq(lit(route))))
        .select([col("scenario")])
        .collect()
        .at(&ds.root.join("routes.parquet"))?;
    let scenario = str_col(&info, "scenario")?.into_iter().next().unwrap_or_default();
    Ok(LoggedRoute { driver: driver.into(), route: route.into(), scenario, dt_s, path, frames, actors, lights, stop_signs })
}

fn load_actors(ds: &Dataset, driver: &str, route: &str, index: &BTreeMap<i64, usize>, n: usize) -> Result<Vec<Vec<ActorState>>, SimError> {
    let mut out = vec![Vec::new(); n];
    let Some(a) = ds.route_table("actors", driver, route)? else { return Ok(out) };
    let (fr, id) = (i64_col(&a, "frame")?, i64_col(&a, "actor_id")?);
    let (kind, ty) = (str_col(&a, "kind")?, str_col(&a, "type")?);
    let (x, y, yaw, v) = (f64_col(&a, "x_m")?, f64_col(&a, "y_m")?, f64_col(&a, "yaw_deg")?, f64_col(&a, "speed_mps")?);
    let (ex, ey) = (f64_col(&a, "extent_x_m")?, f64_col(&a, "extent_y_m")?);
    for i in 0..a.height() {
        let (Some(f), Some(id), Some(x), Some(y)) = (fr[i], id[i], x[i], y[i]) else { continue };
        let Some(&k) = index.get(&f) else { continue };
        let kind = ActorKind::of_row(&kind[i], &ty[i]);
        let obb = Obb { center: [x, y], yaw_rad: yaw[i].unwrap_or(0.0).to_radians(), half: [ex[i].unwrap_or(0.5).abs(), ey[i].unwrap_or(0.5).abs()] };
        out[k].push(ActorState { id, kind, obb, speed_mps: v[i].unwrap_or(0.0), parked: false });
    }
    // An actor is parked when its log never shows it moving.
    let mut moves: BTreeMap<i64, bool> = BTreeMap::new();
    for a in out.iter().flatten() {
        *moves.entry(a.id).or_insert(false) |= a.speed_mps > 0.1;
    }
    for a in out.iter_mut().flatten() {
        a.parked = !moves[&a.id];
    }
    Ok(out)
}

/// Surroundings logged every few frames only (a release's or PDM-Lite's box files, saved every
/// 5th 20 Hz tick): the (frame, observation) pairs where a frame between two observations
/// takes the last one, for at most the median spacing of the frames that observed anything;
/// none where that spacing is one (surroundings logged every frame).
fn held_frames(observed: &[bool]) -> Vec<(usize, usize)> {
    let at: Vec<usize> = (0..observed.len()).filter(|&k| observed[k]).collect();
    let mut gaps: Vec<usize> = at.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.sort_unstable();
    let gap = gaps.get(gaps.len() / 2).copied().unwrap_or(1);
    let mut out = Vec::new();
    for &j in at.iter().filter(|_| gap > 1) {
        out.extend((j + 1..(j + gap).min(observed.len())).take_while(|&k| !observed[k]).map(|k| (k, j)));
    }
    out
}

/// Between two observations a frame sees the last observed actors moved along their heading at
/// their speed for the time since (parked ones stay), so that the ego cannot pass through a car
/// between two box files.
fn hold_between_observations(actors: &mut [Vec<ActorState>], frames: &[LoggedFrame]) {
    for (k, j) in held_frames(&actors.iter().map(|a| !a.is_empty()).collect::<Vec<_>>()) {
        let dt = frames[k].t_s - frames[j].t_s;
        actors[k] = actors[j]
            .iter()
            .map(|a| {
                let step = if a.parked || !dt.is_finite() { 0.0 } else { a.speed_mps * dt };
                let c = [a.obb.center[0] + step * a.obb.yaw_rad.cos(), a.obb.center[1] + step * a.obb.yaw_rad.sin()];
                ActorState { obb: Obb { center: c, ..a.obb }, ..*a }
            })
            .collect();
    }
}

fn load_signals(
    ds: &Dataset,
    driver: &str,
    route: &str,
    index: &BTreeMap<i64, usize>,
    frames: &[LoggedFrame],
    path: &Path,
) -> Result<(Vec<Light>, Vec<StopSign>), SimError> {
    let Some(s) = ds.route_table("signals", driver, route)? else { return Ok((Vec::new(), Vec::new())) };
    let (fr, id) = (i64_col(&s, "frame")?, i64_col(&s, "signal_id")?);
    let (kind, state) = (str_col(&s, "kind")?, str_col(&s, "state")?);
    let (x, y) = (f64_col(&s, "x_m")?, f64_col(&s, "y_m")?);
    let affects = bool_col(&s, "affects_ego")?;
    // id -> (kind, position, governs the ego at some frame, state per frame)
    let mut seen: BTreeMap<i64, (bool, P2, bool, Vec<LightState>)> = BTreeMap::new();
    let mut observed = vec![false; frames.len()];
    for i in 0..s.height() {
        let (Some(f), Some(id), Some(x), Some(y)) = (fr[i], id[i], x[i], y[i]) else { continue };
        let Some(&k) = index.get(&f) else { continue };
        observed[k] = true;
        let e = seen.entry(id).or_insert_with(|| (kind[i] == "traffic_light", [x, y], false, vec![LightState::Green; frames.len()]));
        e.2 |= affects[i].unwrap_or(false);
        e.3[k] = LightState::parse_logged(&state[i]);
    }
    // Light states logged every few frames only are held as the actors are.
    for (k, j) in held_frames(&observed) {
        seen.values_mut().for_each(|e| e.3[k] = e.3[j]);
    }
    let (mut lights, mut stops) = (Vec::new(), Vec::new());
    for (id, (is_light, p, governs, state)) in seen {
        let s_hint = frames.iter().min_by(|a, b| dist2(a.pos, p).total_cmp(&dist2(b.pos, p))).map_or(0.0, |f| f.s_m);
        let (s, d) = path.project(p, s_hint, 40.0);
        if !governs || d.abs() > SIGNAL_MAX_OFFSET_M || s <= 0.0 || s >= path.length() {
            continue;
        }
        if is_light {
            lights.push(Light { id, s_stop_m: s, state });
        } else {
            stops.push(StopSign { id, s_stop_m: s });
        }
    }
    Ok((lights, stops))
}

fn dist2(a: P2, b: P2) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_place_logged_many_times_is_matched_by_time() {
        // At 0, 5, then waiting at 10 m from t = 2 s to 6 s, then 15 m.
        let at = |t: f64, s: f64| LoggedFrame {
            frame: (t * 5.0) as i64,
            t_s: 100.0 + t,
            pos: [s, 0.0],
            yaw_rad: 0.0,
            speed_mps: 0.0,
            pedals: Pedals::default(),
            s_m: s,
            speed_limit_kmh: 30.0,
            expert_target_mps: 0.0,
            target_point: [0.0; 2],
            target_point_next: [0.0; 2],
            is_junction: 0.0,
        };
        let frames = vec![at(0.0, 0.0), at(1.0, 5.0), at(2.0, 10.0), at(4.0, 10.0), at(6.0, 10.0), at(7.0, 15.0)];
        let r = LoggedRoute {
            driver: "D".into(),
            route: "R".into(),
            scenario: "S".into(),
            dt_s: 0.2,
            path: Path::from_points(&[[0.0, 0.0], [15.0, 0.0]], 0.0, 0.5),
            actors: vec![Vec::new(); 6],
            frames,
            lights: Vec::new(),
            stop_signs: Vec::new(),
        };
        assert_eq!(r.frame_near(4.0, 1.0, 0, 1.0), 1);
        assert_eq!(r.frame_near(10.0, 2.5, 1, 1.0), 2);
        assert_eq!(r.frame_near(10.0, 4.2, 2, 1.0), 3);
        assert_eq!(r.frame_near(10.2, 9.0, 0, 1.0), 4);
        assert_eq!(r.frame_near(14.0, 3.0, 4, 1.0), 5);
    }
}
