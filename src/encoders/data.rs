//! The route processor's data, read from the converted dataset with a polars scan: per
//! frame the ego state q_t and the action a_t, optionally a thumbnail; routes cut into
//! windows of k frames; features standardised with the training frames' mean and std.

use super::errors::EncodersError;
use super::hyperparams::{Input, RouteConfig};
use crate::convert::ImageMode;
use crate::stats::error::PolarsContext;
use crate::stats::scan::Dataset;
use polars::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// State features (in this order): speed also relative to the speed limit and to the
/// expert's target speed; target points turned into the ego frame.
pub const STATE: [&str; 15] = [
    "speed_mps",
    "speed_over_limit",
    "speed_minus_expert_mps",
    "accel_lon_mps2",
    "accel_lat_mps2",
    "yaw_rate_dps",
    "speed_limit_kmh",
    "target_forward_m",
    "target_left_m",
    "expert_target_speed_mps",
    "front_vehicle_distance_m",
    "front_vehicle_present",
    "headway_s",
    "inverse_ttc_per_s",
    "is_junction",
];
pub const ACTION: [&str; 3] = ["throttle", "brake", "steer"];
/// Distances and headways beyond these caps (or without a front vehicle) read as the cap.
pub const FRONT_CAP_M: f64 = 100.0;
pub const HEADWAY_CAP_S: f64 = 10.0;
pub const INVERSE_TTC_CAP: f64 = 5.0;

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

/// What the state features of one frame are computed from (NaN where unknown); the
/// dataset loader and the simulator's policy driver both build them here.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateInputs {
    pub speed_mps: f64,
    pub speed_limit_kmh: f64,
    pub expert_target_mps: f64,
    pub accel_lon_mps2: f64,
    pub accel_lat_mps2: f64,
    pub yaw_rate_dps: f64,
    /// The next route target point in the ego frame (x forward, y to the right).
    pub target_point: [f64; 2],
    /// To the front vehicle (NaN: none).
    pub front_distance_m: f64,
    pub headway_s: f64,
    pub ttc_s: f64,
    /// 1 in a junction, 0 outside.
    pub is_junction: f64,
}

impl StateInputs {
    /// The [`STATE`] features, in order.
    pub fn row(&self) -> [f64; 15] {
        let present = self.front_distance_m.is_finite();
        let limit_mps = self.speed_limit_kmh / 3.6;
        [
            self.speed_mps,
            if limit_mps > 0.5 { self.speed_mps / limit_mps } else { f64::NAN },
            self.speed_mps - self.expert_target_mps,
            self.accel_lon_mps2,
            self.accel_lat_mps2,
            self.yaw_rate_dps,
            self.speed_limit_kmh,
            self.target_point[0],
            -self.target_point[1],
            self.expert_target_mps,
            if present { self.front_distance_m.min(FRONT_CAP_M) } else { FRONT_CAP_M },
            if present { 1.0 } else { 0.0 },
            if self.headway_s.is_finite() { self.headway_s.min(HEADWAY_CAP_S) } else { HEADWAY_CAP_S },
            if self.ttc_s.is_finite() && self.ttc_s > 0.0 { (1.0 / self.ttc_s).min(INVERSE_TTC_CAP) } else { 0.0 },
            self.is_junction,
        ]
    }
}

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
    let dl: Vec<&str> = drivers.iter().map(String::as_str).collect();
    let mut sel: Vec<Expr> = vec![col("driver_id"), col("route_id")];
    sel.extend(FRAME_COLUMNS.iter().map(|c| if *c == "frame" { col(*c) } else { col(*c).cast(DataType::Float64) }));
    sel.push(col("is_junction").cast(DataType::Float64));
    if cfg.inputs.contains(&Input::Image) {
        sel.push(col("image_path"));
    }
    let path = ds.root.join("frames");
    let df = ds
        .table("frames")?
        .filter(col("driver_id").is_in(lit(Series::new("d".into(), dl)).implode(false), false))
        .select(sel)
        .sort(["driver_id", "route_id", "frame"], SortMultipleOptions::default())
        .collect()
        .at(&path)?;
    let d_ids = crate::stats::cells::str_col(&df, "driver_id")?;
    let r_ids = crate::stats::cells::str_col(&df, "route_id")?;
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

/// The thumbnails of one route's frames (in frame order, `size` = [width, height], RGB
/// row-major), and how many frames had no readable image (black thumbnails).
pub fn route_thumbnails(ds: &Dataset, driver: &str, route: &str, size: [usize; 2]) -> Result<(Vec<i64>, Vec<u8>, usize), EncodersError> {
    let path = ds.root.join(crate::convert::partition("frames", driver, route));
    let df = ds
        .table("frames")?
        .filter(col("driver_id").eq(lit(driver)).and(col("route_id").eq(lit(route))))
        .select([col("frame").cast(DataType::Int64), col("image_path")])
        .sort(["frame"], SortMultipleOptions::default())
        .collect()
        .at(&path)?;
    let frames: Vec<i64> = df.column("frame").at(&path)?.i64().at(&path)?.iter().map(|v| v.unwrap_or(-1)).collect();
    let paths: Vec<Option<String>> = df.column("image_path").at(&path)?.str().at(&path)?.iter().map(|v| v.map(String::from)).collect();
    let mut routes =
        [Route { driver: driver.into(), route: route.into(), frames: frames.clone(), features: Vec::new(), thumbs: None, missing_images: 0 }];
    load_images(ds, &mut routes, &paths, size)?;
    let [r] = routes;
    Ok((frames, r.thumbs.unwrap_or_default(), r.missing_images))
}

/// Thumbnails of every frame: from the images table (`--images thumbnails` or `embed`) or
/// the source JPEGs. A frame without a readable image gets a black thumbnail (counted).
fn load_images(ds: &Dataset, routes: &mut [Route], paths: &[Option<String>], size: [usize; 2]) -> Result<(), EncodersError> {
    let (w, h) = (size[0] as u32, size[1] as u32);
    let px = size[0] * size[1] * 3;
    let source_root = PathBuf::from(&ds.manifest.source_root);
    let mut offset = 0;
    for r in routes.iter_mut() {
        let n = r.frames.len();
        let mut thumbs = vec![0u8; n * px];
        let table = match ds.manifest.image_mode {
            ImageMode::Thumbnails | ImageMode::Embed => Some(images_table(ds, &r.driver, &r.route)?),
            ImageMode::Ref => None,
        };
        for (k, f) in r.frames.iter().enumerate() {
            let thumb = match &table {
                Some(t) => t.get(f).and_then(|img| match img {
                    Image::Rgb(bytes, sw, sh) => Some(crate::convert::images::resize_box(bytes, *sw, *sh, w, h)),
                    Image::Jpeg(bytes) => crate::convert::images::thumbnail(bytes, w, h).ok(),
                }),
                None => paths[offset + k]
                    .as_ref()
                    .and_then(|p| std::fs::read(source_root.join(p)).ok())
                    .and_then(|b| crate::convert::images::thumbnail(&b, w, h).ok()),
            };
            match thumb {
                Some(t) if t.len() == px => thumbs[k * px..(k + 1) * px].copy_from_slice(&t),
                _ => r.missing_images += 1,
            }
        }
        offset += n;
        r.thumbs = Some(thumbs);
    }
    Ok(())
}

enum Image {
    Rgb(Vec<u8>, u32, u32),
    Jpeg(Vec<u8>),
}

fn images_table(ds: &Dataset, d: &str, r: &str) -> Result<BTreeMap<i64, Image>, EncodersError> {
    let path: PathBuf = ds.root.join(crate::convert::partition("images", d, r));
    if !path.is_file() {
        return Ok(BTreeMap::new());
    }
    let df = LazyFrame::scan_parquet(PlRefPath::from(path.to_string_lossy().as_ref()), ScanArgsParquet::default()).at(&path)?.collect().at(&path)?;
    let frames = df.column("frame").at(&path)?.cast(&DataType::Int64).at(&path)?;
    let frames = frames.i64().at(&path)?;
    let mut out = BTreeMap::new();
    let bad = |reason: &str| EncodersError::Data { path: path.clone(), reason: reason.to_string() };
    if let Ok(rgb) = df.column("thumbnail_rgb") {
        let (ws, hs) =
            (df.column("width").at(&path)?.cast(&DataType::Int64).at(&path)?, df.column("height").at(&path)?.cast(&DataType::Int64).at(&path)?);
        let (ws, hs) = (ws.i64().at(&path)?, hs.i64().at(&path)?);
        let rgb = rgb.binary().map_err(|_| bad("thumbnail_rgb is not binary"))?;
        for i in 0..df.height() {
            if let (Some(f), Some(b), Some(w), Some(h)) = (frames.get(i), rgb.get(i), ws.get(i), hs.get(i)) {
                out.insert(f, Image::Rgb(b.to_vec(), w as u32, h as u32));
            }
        }
    } else if let Ok(jpeg) = df.column("jpeg") {
        let jpeg = jpeg.binary().map_err(|_| bad("jpeg is not binary"))?;
        for i in 0..df.height() {
            if let (Some(f), Some(b)) = (frames.get(i), jpeg.get(i)) {
                out.insert(f, Image::Jpeg(b.to_vec()));
            }
        }
    } else {
        return Err(bad("no thumbnail_rgb or jpeg column"));
    }
    Ok(out)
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
