//! The policy's frames, read from the converted dataset: per frame the standardised ego
//! state (the route processor's 15 state features), the raw quantities the controller and
//! the reward need (speed, reference speed, front vehicle), the expert's target speed and
//! steer (behaviour-cloning labels), the driver's action, and optionally a thumbnail; plus
//! each route's scenario. Also the counter-driver actions of `pdd augment` and the MORL-PD
//! preference vectors derived from the drivers' statistics.

use super::error::PolicyError;
use super::residual::Action;
use super::reward::Scene;
use super::surroundings::{self, ActorView, StopMemory};
use crate::dataset::columns::{f64_col, i64_col, str_col};
use crate::dataset::{Dataset, PolarsContext};
use crate::ego_state::{ACTION, STATE};
use crate::encoders::data::{self as edata, Normalization};
use crate::encoders::params::{Input, RouteConfig};
use crate::record::ActorKind;
use crate::scenarios::ScenarioType;
use crate::synth::scene::LightState;
use polars::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The policy's state features: the route processor's [`STATE`], then the
/// [`super::surroundings`] features.
pub const N_STATE: usize = STATE.len() + surroundings::N;
/// Feature indices inside the route processor's state features.
const SPEED: usize = 0;
const LIMIT_KMH: usize = 6;
const EXPERT_SPEED: usize = 9;
const FRONT_DIST: usize = 10;
const FRONT_PRESENT: usize = 11;

#[derive(Debug, Clone)]
pub struct RouteInfo {
    pub driver: String,
    pub route: String,
    pub scenario: String,
    pub scenario_type: ScenarioType,
}

/// The state features that read the logged expert target speed (`speed_minus_expert_mps`,
/// `expert_target_speed_mps`): privileged, left out of the network's input when the config's
/// `expert_target_input` is off.
pub const EXPERT_FEATURES: [usize; 2] = [2, 9];

/// Standard deviations below this are taken as 1 (the feature's own unit).
const MIN_STD: f64 = 1e-3;
/// Standardised inputs are clipped to this many standard deviations.
pub const INPUT_CLIP: f32 = 10.0;

/// Feature `j` of value `v` as the network reads it: standardised and clipped to
/// ±[`INPUT_CLIP`], or 0 (its mean) when it is an expert feature and `expert_input` is off.
pub fn network_input(norm: &Normalization, j: usize, v: f32, expert_input: bool) -> f32 {
    if !expert_input && EXPERT_FEATURES.contains(&j) {
        0.0
    } else {
        norm.apply(j, v).clamp(-INPUT_CLIP, INPUT_CLIP)
    }
}

/// Frames of a set of drivers, routes in (driver, route) order.
pub struct Frames {
    pub routes: Vec<RouteInfo>,
    pub route_of: Vec<usize>,
    pub frame: Vec<i64>,
    /// (frame, N_STATE) unnormalised; NaN where unknown.
    pub raw_state: Vec<f32>,
    pub scene: Vec<Scene>,
    /// Expert target speed (m/s) and steer; NaN where the log has none.
    pub expert: Vec<[f64; 2]>,
    /// The speed the base is cloned on (m/s; [`BaseLabel`]); NaN where the log lacks what
    /// it needs.
    pub base_speed: Vec<f64>,
    /// The pure-pursuit steer towards the logged target points (the base steer's geometric part).
    pub pursuit: Vec<f64>,
    pub human: Vec<Action>,
    /// The frame is one of the expert's demonstrations ([`super::demonstrations`]): its
    /// `human` holds the expert's pedals, and no driver's profile conditions it.
    pub demo: Vec<bool>,
    pub thumbs: Option<Vec<u8>>,
    pub missing_images: usize,
}

impl Frames {
    pub fn len(&self) -> usize {
        self.frame.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frame.is_empty()
    }

    pub fn driver(&self, i: usize) -> &str {
        &self.routes[self.route_of[i]].driver
    }

    pub fn has_expert(&self, i: usize) -> bool {
        self.expert[i].iter().all(|v| v.is_finite()) && self.base_speed[i].is_finite()
    }

    /// The standardised state of frame `i`.
    pub fn state<'a>(&'a self, norm: &'a Normalization, i: usize, expert_input: bool) -> impl Iterator<Item = f32> + 'a {
        let row = &self.raw_state[i * N_STATE..(i + 1) * N_STATE];
        row.iter().enumerate().map(move |(j, &v)| network_input(norm, j, v, expert_input))
    }

    /// Standardisation fitted on the frames `idx` (the route processor's fit).
    pub fn fit_normalization(&self, idx: &[usize]) -> Normalization {
        let names = state_names();
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        let mut norm = Normalization::fit_rows(idx.iter().map(|&i| &self.raw_state[i * N_STATE..(i + 1) * N_STATE]), &names);
        // A feature (nearly) constant over the training frames, such as a sector nobody ever
        // occupies there, keeps its scale: otherwise its first other value reads as
        // thousands of standard deviations.
        for s in norm.std.iter_mut() {
            if *s < MIN_STD {
                *s = 1.0;
            }
        }
        norm
    }
}

/// The names of the policy's state features, in order.
pub fn state_names() -> Vec<String> {
    STATE.iter().map(|s| s.to_string()).chain(surroundings::names()).collect()
}

/// What the base's motion head is cloned on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum BaseLabel {
    /// The expert's target, and where the expert brakes no faster than its pedals take the
    /// ego one controller time constant ahead: min(target, v + τ·a), with a < 0 the
    /// deceleration the expert's logged pedals give at the frame's speed through the vehicle
    /// model. Through the speed controller (a = (v_target − v)/τ) the base then brakes as
    /// hard as the expert where it brakes (PDM-Lite's target under a hazard is one 0.05 s
    /// IDM step, a weak brake through a 1 s controller), and cruises at its target elsewhere.
    #[default]
    Plan,
    /// The expert's logged target speed (PDM-Lite's one short IDM step under a hazard: close
    /// to the current speed, so through the controller a weak brake).
    Target,
}

/// The base label of one frame (NaN where the log lacks what it needs).
pub fn base_label(label: BaseLabel, vehicle: &crate::kinematics::VehicleParams, time_constant_s: f64, speed: f64, expert: [f64; 3]) -> f64 {
    let [target, throttle, brake] = expert;
    match label {
        BaseLabel::Target => target,
        BaseLabel::Plan if throttle.is_finite() && brake.is_finite() => {
            let a = vehicle.accel_from_pedals(throttle, brake, speed);
            let reach = (speed + time_constant_s * a).max(0.0);
            match target.is_finite() {
                true if a < 0.0 => reach.min(target),
                true => target,
                false => reach,
            }
        }
        BaseLabel::Plan => f64::NAN,
    }
}

fn finite_or(v: f64, f: f64) -> f64 {
    if v.is_finite() {
        v
    } else {
        f
    }
}

/// Reads the frames of `drivers`; the base's labels by `label` with the speed controller's
/// time constant `time_constant_s`.
pub fn load(ds: &Dataset, drivers: &[String], image: Option<[usize; 2]>, label: BaseLabel, time_constant_s: f64) -> Result<Frames, PolicyError> {
    let mut inputs = vec![Input::State, Input::Action];
    if image.is_some() {
        inputs.push(Input::Image);
    }
    let cfg = RouteConfig { inputs, image_size: image.unwrap_or([32, 16]), ..RouteConfig::default() };
    let routes = edata::load(ds, drivers, &cfg)?;
    let width = STATE.len() + ACTION.len();
    let Extra { expert_steer, expert_pedals: [et, eb], yaw_deg, front_speed, targets: [tx, ty, nx, ny], rows } = extra_columns(ds, drivers)?;
    let seen = Seen::read(ds, drivers)?;
    let vehicle = crate::kinematics::VehicleParams::default();
    let n: usize = routes.iter().map(|r| r.frames.len()).sum();
    if rows != n {
        return Err(PolicyError::Data {
            path: ds.root.join("frames"),
            reason: format!("{n} frames read for the state, {rows} for the expert's steer"),
        });
    }
    let info = route_info(ds, drivers)?;
    let mut f = Frames {
        routes: Vec::new(),
        route_of: Vec::new(),
        frame: Vec::new(),
        raw_state: Vec::new(),
        scene: Vec::new(),
        expert: Vec::new(),
        base_speed: Vec::new(),
        human: Vec::new(),
        demo: Vec::new(),
        pursuit: Vec::new(),
        thumbs: image.map(|_| Vec::new()),
        missing_images: 0,
    };
    let mut row = 0;
    for r in routes {
        let Some(ri) = info.get(&(r.driver.clone(), r.route.clone())) else {
            return Err(PolicyError::Data {
                path: ds.root.join("routes.parquet"),
                reason: format!("{}/{}: no route row with a known scenario type", r.driver, r.route),
            });
        };
        let k = f.routes.len();
        f.routes.push(ri.clone());
        let mut stops = StopMemory::default();
        for (t, frame) in r.frames.iter().enumerate() {
            let x = &r.features[t * width..(t + 1) * width];
            let g = |j: usize| x[j] as f64;
            let speed = finite_or(g(SPEED), 0.0);
            let limit = g(LIMIT_KMH) / 3.6;
            let reference = if g(EXPERT_SPEED).is_finite() { g(EXPERT_SPEED) } else { finite_or(limit, speed) };
            let vf = front_speed[row];
            let front = (g(FRONT_PRESENT) > 0.5).then_some((g(FRONT_DIST), finite_or(vf.unwrap_or(f64::NAN), 0.0)));
            f.route_of.push(k);
            f.frame.push(*frame);
            f.raw_state.extend_from_slice(&x[..STATE.len()]);
            let key = (r.driver.clone(), r.route.clone(), *frame);
            let (actors, light, stop) = seen.at(&key);
            let pending = stops.pending(stop, speed);
            let yaw = yaw_deg[row].unwrap_or(0.0).to_radians();
            f.raw_state.extend(surroundings::row(speed, yaw, actors, light, pending).iter().map(|&v| v as f32));
            f.scene.push(Scene { speed_mps: speed, reference_speed_mps: reference.max(0.0), front });
            f.expert.push([g(EXPERT_SPEED), expert_steer[row].unwrap_or(f64::NAN)]);
            let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
            f.base_speed.push(base_label(label, &vehicle, time_constant_s, speed, [g(EXPERT_SPEED), nan(et[row]), nan(eb[row])]));
            f.pursuit.push(super::residual::pursuit_steer(&vehicle, [nan(tx[row]), nan(ty[row])], [nan(nx[row]), nan(ny[row])]));
            f.demo.push(false);
            f.human.push(Action {
                throttle: finite_or(g(STATE.len()), 0.0),
                brake: finite_or(g(STATE.len() + 1), 0.0),
                steer: finite_or(g(STATE.len() + 2), 0.0),
            });
            row += 1;
        }
        if let (Some(all), Some(t)) = (f.thumbs.as_mut(), r.thumbs.as_ref()) {
            all.extend_from_slice(t);
        }
        f.missing_images += r.missing_images;
    }
    Ok(f)
}

/// The frame columns the route processor does not read, in the same (driver, route,
/// frame) order.
struct Extra {
    expert_steer: Vec<Option<f64>>,
    /// The expert's throttle and brake.
    expert_pedals: [Vec<Option<f64>>; 2],
    yaw_deg: Vec<Option<f64>>,
    front_speed: Vec<Option<f64>>,
    /// The logged target points: next x and y, the one after x and y.
    targets: [Vec<Option<f64>>; 4],
    rows: usize,
}

fn extra_columns(ds: &Dataset, drivers: &[String]) -> Result<Extra, PolicyError> {
    let path = ds.root.join("frames");
    let extra = ds
        .table_of_drivers("frames", drivers)?
        .select([
            col("driver_id"),
            col("route_id"),
            col("frame"),
            col("expert_steer").cast(DataType::Float64),
            col("expert_throttle").cast(DataType::Float64),
            col("expert_brake").cast(DataType::Float64),
            col("yaw_deg").cast(DataType::Float64),
            col("front_vehicle_speed_mps").cast(DataType::Float64),
            col("target_point_x_m").cast(DataType::Float64),
            col("target_point_y_m").cast(DataType::Float64),
            col("target_point_next_x_m").cast(DataType::Float64),
            col("target_point_next_y_m").cast(DataType::Float64),
        ])
        .sort(["driver_id", "route_id", "frame"], SortMultipleOptions::default())
        .collect()
        .at(&path)?;
    let [tx, ty, nx, ny] = ["target_point_x_m", "target_point_y_m", "target_point_next_x_m", "target_point_next_y_m"].map(|c| f64_col(&extra, c));
    Ok(Extra {
        expert_steer: f64_col(&extra, "expert_steer")?,
        expert_pedals: [f64_col(&extra, "expert_throttle")?, f64_col(&extra, "expert_brake")?],
        yaw_deg: f64_col(&extra, "yaw_deg")?,
        front_speed: f64_col(&extra, "front_vehicle_speed_mps")?,
        targets: [tx?, ty?, nx?, ny?],
        rows: extra.height(),
    })
}

type FrameKey = (String, String, i64);

/// The other actors and the signals of every frame of some drivers, from the dataset's
/// `actors` and `signals` tables (a dataset without a table has none of its rows).
#[derive(Default)]
struct Seen {
    actors: std::collections::HashMap<FrameKey, Vec<ActorView>>,
    /// The governing light: distance to its stop line (m), state.
    lights: std::collections::HashMap<FrameKey, (f64, LightState)>,
    /// The stop sign ahead of the ego: id, distance to its line (m).
    stops: std::collections::HashMap<FrameKey, (i64, f64)>,
}

impl Seen {
    fn read(ds: &Dataset, drivers: &[String]) -> Result<Seen, PolicyError> {
        let mut seen = Seen::default();
        if ds.root.join("actors").is_dir() {
            let path = ds.root.join("actors");
            let f64s = ["rel_x_m", "rel_y_m", "vx_mps", "vy_mps", "extent_x_m", "extent_y_m"].map(|c| col(c).cast(DataType::Float64));
            let df = ds
                .table_of_drivers("actors", drivers)?
                .select(
                    [col("driver_id"), col("route_id"), col("frame").cast(DataType::Int64), col("kind")].into_iter().chain(f64s).collect::<Vec<_>>(),
                )
                .collect()
                .at(&path)?;
            let (d, r, fr, kind) = (str_col(&df, "driver_id")?, str_col(&df, "route_id")?, i64_col(&df, "frame")?, str_col(&df, "kind")?);
            let [x, y, vx, vy, ex, ey] = ["rel_x_m", "rel_y_m", "vx_mps", "vy_mps", "extent_x_m", "extent_y_m"].map(|c| f64_col(&df, c));
            let (x, y, vx, vy, ex, ey) = (x?, y?, vx?, vy?, ex?, ey?);
            for i in 0..df.height() {
                let (Some(f), Some(x), Some(y)) = (fr[i], x[i], y[i]) else { continue };
                let kind = match kind[i].as_str() {
                    "walker" => ActorKind::Walker,
                    "static" => ActorKind::Static,
                    _ => ActorKind::Vehicle,
                };
                let vel = [vx[i].unwrap_or(0.0), vy[i].unwrap_or(0.0)];
                let view = ActorView::of_length(kind, [x, y], vel, 2.0 * ex[i].unwrap_or(0.0)).with_width(ey[i].map(|e| 2.0 * e));
                seen.actors.entry((d[i].clone(), r[i].clone(), f)).or_default().push(view);
            }
        }
        if ds.root.join("signals").is_dir() {
            let path = ds.root.join("signals");
            let df = ds
                .table_of_drivers("signals", drivers)?
                .filter(col("affects_ego").eq(lit(true)))
                .select([
                    col("driver_id"),
                    col("route_id"),
                    col("frame").cast(DataType::Int64),
                    col("signal_id").cast(DataType::Int64),
                    col("kind"),
                    col("state").fill_null(lit("")),
                    col("distance_m").cast(DataType::Float64),
                ])
                .collect()
                .at(&path)?;
            let (d, r, kind, state) = (str_col(&df, "driver_id")?, str_col(&df, "route_id")?, str_col(&df, "kind")?, str_col(&df, "state")?);
            let (fr, id, dist) = (i64_col(&df, "frame")?, i64_col(&df, "signal_id")?, f64_col(&df, "distance_m")?);
            for i in 0..df.height() {
                let (Some(f), Some(id), Some(dm)) = (fr[i], id[i], dist[i]) else { continue };
                let key = (d[i].clone(), r[i].clone(), f);
                if kind[i] == "traffic_light" {
                    let e = seen.lights.entry(key).or_insert((f64::INFINITY, LightState::Green));
                    if dm < e.0 {
                        *e = (dm, LightState::parse_logged(&state[i]));
                    }
                } else {
                    let e = seen.stops.entry(key).or_insert((id, f64::INFINITY));
                    if dm < e.1 {
                        *e = (id, dm);
                    }
                }
            }
        }
        Ok(seen)
    }

    fn at(&self, key: &FrameKey) -> (&[ActorView], Option<(f64, LightState)>, Option<(i64, f64)>) {
        (self.actors.get(key).map_or(&[][..], Vec::as_slice), self.lights.get(key).copied(), self.stops.get(key).copied())
    }
}

fn route_info(ds: &Dataset, drivers: &[String]) -> Result<BTreeMap<(String, String), RouteInfo>, PolicyError> {
    let path = ds.root.join("routes.parquet");
    let df = ds.routes()?.select([col("driver_id"), col("route_id"), col("scenario"), col("scenario_type")]).collect().at(&path)?;
    let (d, r, s, t) = (str_col(&df, "driver_id")?, str_col(&df, "route_id")?, str_col(&df, "scenario")?, str_col(&df, "scenario_type")?);
    Ok((0..df.height())
        .filter(|&i| drivers.contains(&d[i]))
        .filter_map(|i| {
            let ty = ScenarioType::parse(&t[i]).or_else(|| crate::scenarios::scenario_type_of(&s[i]))?;
            Some(((d[i].clone(), r[i].clone()), RouteInfo { driver: d[i].clone(), route: r[i].clone(), scenario: s[i].clone(), scenario_type: ty }))
        })
        .collect())
}

/// `pdd augment`'s output: (driver, route, frame) -> (counter-driver, augmented action).
pub type Augmented = BTreeMap<(String, String, i64), (String, Action)>;

pub fn read_augmented(dir: &Path) -> Result<Augmented, PolicyError> {
    let mut out = BTreeMap::new();
    for row in crate::dataset::augmented::read(dir)? {
        if let [Some(throttle), Some(brake), Some(steer)] = row.augmented {
            out.insert((row.driver_id, row.route_id, row.frame), (row.counter_driver_id, Action { throttle, brake, steer }));
        }
    }
    Ok(out)
}

/// MORL-PD-like preference vectors: per driver (speed preference = mean speed over mean
/// expert target speed, comfort preference = minus the mean |longitudinal acceleration|),
/// from the given frames, standardised across these drivers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Preferences {
    pub names: [String; 2],
    /// Before standardisation.
    pub raw: BTreeMap<String, [f64; 2]>,
    pub mean: [f64; 2],
    pub std: [f64; 2],
}

impl Preferences {
    pub fn fit(frames: &Frames, idx: &[usize]) -> Self {
        let mut acc: BTreeMap<String, [f64; 4]> = BTreeMap::new();
        for &i in idx {
            let a = acc.entry(frames.driver(i).to_string()).or_default();
            let s = frames.scene[i];
            let accel = frames.raw_state[i * N_STATE + 3] as f64;
            if frames.expert[i][0].is_finite() {
                a[0] += s.speed_mps;
                a[1] += frames.expert[i][0];
            }
            if accel.is_finite() {
                a[2] += accel.abs();
                a[3] += 1.0;
            }
        }
        let raw = acc.into_iter().map(|(d, a)| (d, [if a[1] > 0.0 { a[0] / a[1] } else { 1.0 }, -a[2] / a[3].max(1.0)])).collect();
        Self::standardised(raw)
    }

    /// The preference vectors of drivers' raw features (speed over the expert's target,
    /// minus the mean |acceleration|), standardised over those drivers.
    pub fn standardised(raw: BTreeMap<String, [f64; 2]>) -> Self {
        let mut mean = [0.0; 2];
        let mut std = [1.0; 2];
        for c in 0..2 {
            let (m, sd) = super::mean_std(raw.values().map(|v| v[c]));
            (mean[c], std[c]) = (m, sd.max(1e-9));
        }
        Preferences { names: ["speed_over_expert".into(), "minus_abs_accel_lon_mps2".into()], raw, mean, std }
    }

    pub fn vector(&self, driver: &str) -> Option<[f64; 2]> {
        self.raw.get(driver).map(|v| [(v[0] - self.mean[0]) / self.std[0], (v[1] - self.mean[1]) / self.std[1]])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_expert_features_read_as_their_mean_when_left_out() {
        let norm = Normalization {
            names: crate::ego_state::STATE.iter().map(|s| s.to_string()).collect(),
            mean: vec![1.0; N_STATE],
            std: vec![2.0; N_STATE],
        };
        assert_eq!(crate::ego_state::STATE[EXPERT_FEATURES[0]], "speed_minus_expert_mps");
        assert_eq!(crate::ego_state::STATE[EXPERT_FEATURES[1]], "expert_target_speed_mps");
        for j in 0..N_STATE {
            assert_eq!(network_input(&norm, j, 5.0, true), 2.0);
            assert_eq!(network_input(&norm, j, 5.0, false), if EXPERT_FEATURES.contains(&j) { 0.0 } else { 2.0 });
        }
    }
}
