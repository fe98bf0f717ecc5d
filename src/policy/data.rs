//! The policy's frames, read from the converted dataset: per frame the standardised ego
//! state (the route processor's 15 state features), the raw quantities the controller and
//! the reward need (speed, reference speed, front vehicle), the expert's target speed and
//! steer (behaviour-cloning labels), the driver's action, and optionally a thumbnail; plus
//! each route's scenario. Also the counter-driver actions of `pdd augment` and the MORL-PD
//! preference vectors derived from the drivers' statistics.

use super::error::PolicyError;
use super::residual::Action;
use super::reward::Scene;
use crate::dataset::columns::{f64_col, str_col};
use crate::dataset::{Dataset, PolarsContext};
use crate::ego_state::{ACTION, STATE};
use crate::encoders::data::{self as edata, Normalization};
use crate::encoders::params::{Input, RouteConfig};
use crate::scenarios::ScenarioType;
use polars::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

pub const N_STATE: usize = STATE.len();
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

/// Feature `j` of value `v` as the network reads it: standardised, or 0 (its mean) when it
/// is an expert feature and `expert_input` is off.
pub fn network_input(norm: &Normalization, j: usize, v: f32, expert_input: bool) -> f32 {
    if !expert_input && EXPERT_FEATURES.contains(&j) {
        0.0
    } else {
        norm.apply(j, v)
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
    /// The pure-pursuit steer towards the logged target points (the base steer's geometric part).
    pub pursuit: Vec<f64>,
    pub human: Vec<Action>,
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
        self.expert[i].iter().all(|v| v.is_finite())
    }

    /// The standardised state of frame `i`.
    pub fn state<'a>(&'a self, norm: &'a Normalization, i: usize, expert_input: bool) -> impl Iterator<Item = f32> + 'a {
        let row = &self.raw_state[i * N_STATE..(i + 1) * N_STATE];
        row.iter().enumerate().map(move |(j, &v)| network_input(norm, j, v, expert_input))
    }

    /// Standardisation fitted on the frames `idx` (the route processor's fit).
    pub fn fit_normalization(&self, idx: &[usize]) -> Normalization {
        Normalization::fit_rows(idx.iter().map(|&i| &self.raw_state[i * N_STATE..(i + 1) * N_STATE]), &STATE)
    }
}

fn finite_or(v: f64, f: f64) -> f64 {
    if v.is_finite() {
        v
    } else {
        f
    }
}

/// Reads the frames of `drivers`.
pub fn load(ds: &Dataset, drivers: &[String], image: Option<[usize; 2]>) -> Result<Frames, PolicyError> {
    let mut inputs = vec![Input::State, Input::Action];
    if image.is_some() {
        inputs.push(Input::Image);
    }
    let cfg = RouteConfig { inputs, image_size: image.unwrap_or([32, 16]), ..RouteConfig::default() };
    let routes = edata::load(ds, drivers, &cfg)?;
    let width = STATE.len() + ACTION.len();
    let Extra { expert_steer, front_speed, targets: [tx, ty, nx, ny], rows } = extra_columns(ds, drivers)?;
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
        human: Vec::new(),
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
            f.raw_state.extend_from_slice(&x[..N_STATE]);
            f.scene.push(Scene { speed_mps: speed, reference_speed_mps: reference.max(0.0), front });
            f.expert.push([g(EXPERT_SPEED), expert_steer[row].unwrap_or(f64::NAN)]);
            let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
            f.pursuit.push(super::residual::pursuit_steer(&vehicle, [nan(tx[row]), nan(ty[row])], [nan(nx[row]), nan(ny[row])]));
            f.human.push(Action {
                throttle: finite_or(g(N_STATE), 0.0),
                brake: finite_or(g(N_STATE + 1), 0.0),
                steer: finite_or(g(N_STATE + 2), 0.0),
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
    front_speed: Vec<Option<f64>>,
    /// The logged target points: next x and y, the one after x and y.
    targets: [Vec<Option<f64>>; 4],
    rows: usize,
}

fn extra_columns(ds: &Dataset, drivers: &[String]) -> Result<Extra, PolicyError> {
    let dl: Vec<&str> = drivers.iter().map(String::as_str).collect();
    let path = ds.root.join("frames");
    let extra = ds
        .table("frames")?
        .filter(col("driver_id").is_in(lit(Series::new("d".into(), dl)).implode(false), false))
        .select([
            col("driver_id"),
            col("route_id"),
            col("frame"),
            col("expert_steer").cast(DataType::Float64),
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
        front_speed: f64_col(&extra, "front_vehicle_speed_mps")?,
        targets: [tx?, ty?, nx?, ny?],
        rows: extra.height(),
    })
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
        let raw: BTreeMap<String, [f64; 2]> =
            acc.into_iter().map(|(d, a)| (d, [if a[1] > 0.0 { a[0] / a[1] } else { 1.0 }, -a[2] / a[3].max(1.0)])).collect();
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
