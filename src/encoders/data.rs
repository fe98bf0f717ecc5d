//! The route processor's data, read from the converted dataset with a polars scan: per
//! frame the ego state q_t and the action a_t, optionally a thumbnail; routes cut into
//! windows of k frames; features standardised with the training frames' mean and std.

use super::error::EncodersError;
use super::params::{Input, RouteConfig};
use crate::dataset::columns::str_col;
use crate::dataset::{Dataset, PolarsContext};
use crate::ego_state::{StateInputs, ACTION, STATE};
use polars::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

const FRAME_COLUMNS: [&str; 15] = [
    "frame",
    "speed_mps",
    "accel_lon_mps2",
    "accel_lat_mps2",
    "yaw_rate_dps",
    "speed_limit_kmh",
    "target_point_x_m",
    "target_point_y_m",
    "expert_target_speed_mps",
    "front_vehicle_distance_m",
    "headway_s",
    "ttc_s",
    "throttle",
    "brake",
    "steer",
];

/// The per-frame feature names of a configuration.
pub fn feature_names(inputs: &[Input]) -> Vec<&'static str> {
    let mut v = Vec::new();
    if inputs.contains(&Input::State) {
        v.extend(STATE);
    }
    if inputs.contains(&Input::Action) {
        v.extend(ACTION);
    }
    v
}

/// One route of one driver in memory.
pub struct Route {
    pub driver: String,
    pub route: String,
    pub frames: Vec<i64>,
    /// (frame, feature) row-major, unnormalised; NaN where unknown.
    pub features: Vec<f32>,
    /// Packed RGB thumbnails (frame, h, w, 3) with the image input.
    pub thumbs: Option<Vec<u8>>,
    pub missing_images: usize,
}

/// Mean and standard deviation per feature.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalization {
    pub names: Vec<String>,
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
}

impl Normalization {
    /// From every frame of `routes`, ignoring unknown values.
    pub fn fit(routes: &[&Route], names: &[&str]) -> Self {
        Self::fit_rows(routes.iter().flat_map(|r| r.features.chunks(names.len())), names)
    }

    /// From feature rows (one per frame, `names` wide), ignoring unknown values.
    pub fn fit_rows<'a>(rows: impl Iterator<Item = &'a [f32]>, names: &[&str]) -> Self {
        let n = names.len();
        let (mut sum, mut sq, mut cnt) = (vec![0f64; n], vec![0f64; n], vec![0usize; n]);
        for row in rows {
            for (j, &v) in row.iter().enumerate() {
                if v.is_finite() {
                    sum[j] += v as f64;
                    sq[j] += (v as f64) * (v as f64);
                    cnt[j] += 1;
                }
            }
        }
        let mean: Vec<f64> = (0..n).map(|j| if cnt[j] > 0 { sum[j] / cnt[j] as f64 } else { 0.0 }).collect();
        let std = (0..n).map(|j| if cnt[j] > 1 { ((sq[j] / cnt[j] as f64 - mean[j] * mean[j]).max(0.0)).sqrt().max(1e-6) } else { 1.0 }).collect();
        Normalization { names: names.iter().map(|s| s.to_string()).collect(), mean, std }
    }

    /// Standardised value; unknown values become 0 (the mean).
    pub fn apply(&self, j: usize, v: f32) -> f32 {
        if v.is_finite() {
            ((v as f64 - self.mean[j]) / self.std[j]) as f32
        } else {
            0.0
        }
    }
}

fn opt(c: &Column, i: usize) -> f64 {
    c.f64().ok().and_then(|a| a.get(i)).unwrap_or(f64::NAN)
}

/// Reads the routes of `drivers` (all their routes) with the configured inputs.
pub fn load(ds: &Dataset, drivers: &[String], cfg: &RouteConfig) -> Result<Vec<Route>, EncodersError> {
    let names = feature_names(&cfg.inputs);
    let (state, action) = (cfg.inputs.contains(&Input::State), cfg.inputs.contains(&Input::Action));
    let mut sel: Vec<Expr> = vec![col("driver_id"), col("route_id")];
    sel.extend(FRAME_COLUMNS.iter().map(|c| if *c == "frame" { col(*c) } else { col(*c).cast(DataType::Float64) }));
    sel.push(col("is_junction").cast(DataType::Float64));
    if cfg.inputs.contains(&Input::Image) {
        sel.push(col("image_path"));
    }
    let path = ds.root.join("frames");
    let df = ds
        .table_of_drivers("frames", drivers)?
        .select(sel)
        .sort(["driver_id", "route_id", "frame"], SortMultipleOptions::default())
        .collect()
        .at(&path)?;
    let d_ids = str_col(&df, "driver_id")?;
    let r_ids = str_col(&df, "route_id")?;
    let frame = df.column("frame").at(&path)?.cast(&DataType::Int64).at(&path)?;
    let frame = frame.i64().at(&path)?;
    let c = |n: &str| df.column(n).at(&path);
    let cols: BTreeMap<&str, &Column> = FRAME_COLUMNS
        .iter()
        .chain(["is_junction"].iter())
        .filter(|n| **n != "frame")
        .map(|n| Ok((*n, c(n)?)))
        .collect::<Result<_, EncodersError>>()?;
    let g = |n: &str, i: usize| opt(cols[n], i);
    let mut routes: Vec<Route> = Vec::new();
    for i in 0..df.height() {
        if routes.last().is_none_or(|r| r.driver != d_ids[i] || r.route != r_ids[i]) {
            routes.push(Route {
                driver: d_ids[i].clone(),
                route: r_ids[i].clone(),
                frames: Vec::new(),
                features: Vec::new(),
                thumbs: None,
                missing_images: 0,
            });
        }
        let r = routes.last_mut().expect("pushed");
        r.frames.push(frame.get(i).unwrap_or(i as i64));
        if state {
            // The logged target point is already in the ego frame: x forward, y to the right.
            let q = StateInputs {
                speed_mps: g("speed_mps", i),
                speed_limit_kmh: g("speed_limit_kmh", i),
                expert_target_mps: g("expert_target_speed_mps", i),
                accel_lon_mps2: g("accel_lon_mps2", i),
                accel_lat_mps2: g("accel_lat_mps2", i),
                yaw_rate_dps: g("yaw_rate_dps", i),
                target_point: [g("target_point_x_m", i), g("target_point_y_m", i)],
                front_distance_m: g("front_vehicle_distance_m", i),
                headway_s: g("headway_s", i),
                ttc_s: g("ttc_s", i),
                is_junction: g("is_junction", i),
            };
            r.features.extend(q.row().iter().map(|&v| v as f32));
        }
        if action {
            r.features.extend(ACTION.iter().map(|n| g(n, i) as f32));
        }
    }
    debug_assert!(routes.iter().all(|r| r.features.len() == r.frames.len() * names.len()));
    if cfg.inputs.contains(&Input::Image) {
        let paths: Vec<Option<String>> = df.column("image_path").at(&path)?.str().at(&path)?.iter().map(|v| v.map(String::from)).collect();
        load_images(ds, &mut routes, &paths, cfg.image_size)?;
    }
    Ok(routes)
}

/// Thumbnails of every frame of `routes` (`paths`: the frames' `image_path`s, routes
/// concatenated), from the images table or the source JPEGs ([`crate::dataset::images`]).
fn load_images(ds: &Dataset, routes: &mut [Route], paths: &[Option<String>], size: [usize; 2]) -> Result<(), EncodersError> {
    let mut offset = 0;
    for r in routes.iter_mut() {
        let n = r.frames.len();
        let (thumbs, missing) = crate::dataset::images::thumbnails(ds, &r.driver, &r.route, &r.frames, &paths[offset..offset + n], size)?;
        r.thumbs = Some(thumbs);
        r.missing_images += missing;
        offset += n;
    }
    Ok(())
}

/// A window: route index and the index of its last frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    pub route: usize,
    pub end: usize,
}

/// Windows of `k` frames whose ends are `stride` apart (the first ends at frame k-1).
pub fn windows(routes: &[Route], selected: &[usize], k: usize, stride: usize) -> Vec<Window> {
    let mut out = Vec::new();
    for &ri in selected {
        let n = routes[ri].frames.len();
        let mut end = k.saturating_sub(1);
        while end < n {
            out.push(Window { route: ri, end });
            end += stride;
        }
    }
    out
}
