//! One clip: a logged or simulated drive ([`LoggedRoute`], read from its dataset) drawn as a
//! top-down animation a person can judge, with a speed and acceleration strip underneath,
//! written as an animated GIF (every browser plays it without plugins; the fixed palette
//! makes the bytes deterministic) and a PNG poster (the middle frame); and the drive's
//! features, what the simulated panel judges by.
//!
//! Where the input has a front camera (a synthetic PDD's, re-rendered from the drive; a
//! recording's frames) it is drawn beside the view, in a 6×6×6 colour cube.
//!
//! The view follows the ego, heading up: the route's path as a grey band, the path driven so
//! far, the other actors' boxes (vehicles grey, walkers orange, static props dark), the stop
//! lines of the ego's traffic lights in their state (red, amber, green) and of its stop signs
//! (red, with a disc beside the line), and the ego in blue. The strip shows the whole
//! drive's speed (0 to the larger of 15 m/s and its top speed) and longitudinal
//! acceleration (−6 to +4 m/s², the zero line in grey), pale, the part driven so far strong,
//! and a cursor at the present.

use super::error::StudyError;
use super::params::ClipConfig;
use super::raster::{gif_palette, Canvas, Ink};
use crate::error::io_at;
use crate::geometry::{forward, right, to_local, P2};
use crate::kinematics::VehicleParams;
use crate::record::ActorKind;
use crate::sim::camera::Camera;
use crate::sim::obb::Obb;
use crate::sim::world::LoggedRoute;
use crate::synth::scene::LightState;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Lane width drawn for the path (m).
const LANE_M: f64 = 3.5;
/// Braking harder than this counts as hard (m/s²).
pub const HARD_BRAKE_MPS2: f64 = -3.0;
/// An actor this far to either side of the ego's centre line (m) is in its lane, for the gap.
const LANE_HALF_M: f64 = 1.8;
/// The strip's acceleration axis (m/s²).
const ACCEL_RANGE: (f64, f64) = (-6.0, 4.0);

/// What a drive measured, for the simulated panel (never shown to evaluators).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClipFeatures {
    pub duration_s: f64,
    pub distance_m: f64,
    pub mean_speed_mps: f64,
    pub max_speed_mps: f64,
    /// Root mean square of the longitudinal acceleration (speed differences).
    pub accel_rms_mps2: f64,
    /// Root mean square of its rate of change.
    pub jerk_rms_mps3: f64,
    /// Share of frames braking harder than [`HARD_BRAKE_MPS2`].
    pub hard_brake_share: f64,
    /// The smallest bumper-to-bumper gap to an actor ahead in the ego's lane (m), if any.
    pub min_gap_m: Option<f64>,
}

/// Longitudinal acceleration per frame: central differences of the speed (one-sided at
/// the ends), 0 where time does not advance.
pub fn accelerations(t: &[f64], v: &[f64]) -> Vec<f64> {
    let n = v.len();
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n.saturating_sub(1)));
            let dt = t[b] - t[a];
            if b > a && dt.is_finite() && dt > 1e-6 {
                (v[b] - v[a]) / dt
            } else {
                0.0
            }
        })
        .collect()
}

fn rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        0.0
    } else {
        (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
    }
}

/// Times from the first frame (s): the logged ones, or `dt_s` apart where a time is unknown.
fn times(r: &LoggedRoute) -> Vec<f64> {
    let t0 = r.frames[0].t_s;
    r.frames.iter().enumerate().map(|(i, f)| if f.t_s.is_finite() && t0.is_finite() { f.t_s - t0 } else { i as f64 * r.dt_s }).collect()
}

pub fn features(r: &LoggedRoute, ego: &VehicleParams) -> ClipFeatures {
    let t = times(r);
    let v: Vec<f64> = r.frames.iter().map(|f| f.speed_mps).collect();
    let a = accelerations(&t, &v);
    let j = accelerations(&t, &a);
    let distance_m = r.frames.windows(2).map(|w| ((w[1].pos[0] - w[0].pos[0]).powi(2) + (w[1].pos[1] - w[0].pos[1]).powi(2)).sqrt()).sum();
    let duration_s = t.last().copied().unwrap_or(0.0);
    let mut min_gap: Option<f64> = None;
    for (f, actors) in r.frames.iter().zip(&r.actors) {
        for act in actors.iter().filter(|a| a.kind != ActorKind::Static) {
            let [x, y] = to_local(act.obb.center, f.pos, f.yaw_rad);
            if x > 0.0 && y.abs() < LANE_HALF_M + act.obb.half[1] {
                let gap = (x - ego.half_length_m - act.obb.half[0]).max(0.0);
                min_gap = Some(min_gap.map_or(gap, |m: f64| m.min(gap)));
            }
        }
    }
    ClipFeatures {
        duration_s,
        distance_m,
        mean_speed_mps: if duration_s > 0.0 { distance_m / duration_s } else { 0.0 },
        max_speed_mps: v.iter().copied().fold(0.0, f64::max),
        accel_rms_mps2: rms(&a),
        jerk_rms_mps3: rms(&j),
        hard_brake_share: a.iter().filter(|&&x| x < HARD_BRAKE_MPS2).count() as f64 / a.len().max(1) as f64,
        min_gap_m: min_gap,
    }
}

/// How long the drive lasts (s).
pub fn duration_s(r: &LoggedRoute) -> f64 {
    times(r).last().copied().unwrap_or(0.0).max(0.0)
}

/// The whole number of times faster than real time a study plays: `clip.speedup`, or where
/// that is 0 the smallest that fits the longest of the drives (`durations`) into
/// `clip.max_seconds`. One factor for every clip, so that speeds compare on sight.
pub fn study_speedup(durations: &[f64], c: &ClipConfig) -> u32 {
    if c.speedup > 0 {
        return c.speedup;
    }
    let longest = durations.iter().copied().fold(0.0, f64::max);
    ((longest / c.max_seconds).ceil() as u32).max(1)
}

/// The logged frame shown at each animation frame of the drive played `speedup` times faster
/// than real time.
pub fn timeline(r: &LoggedRoute, c: &ClipConfig, speedup: u32) -> Vec<usize> {
    let t = times(r);
    let duration = duration_s(r);
    let step = f64::from(speedup) / f64::from(c.fps);
    let count = ((duration / step).floor() as usize + 1).max(1);
    let mut shown = Vec::with_capacity(count);
    let mut i = 0;
    for k in 0..count {
        let at = k as f64 * step;
        while i + 1 < t.len() && t[i + 1] <= at + 1e-9 {
            i += 1;
        }
        shown.push(i);
    }
    shown
}

/// Draws one frame: the top-down view of logged frame `i` above the strip.
struct Painter<'a> {
    r: &'a LoggedRoute,
    c: &'a ClipConfig,
    ego: &'a VehicleParams,
    t: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    v_max: f64,
    camera: Option<&'a Camera>,
}

impl<'a> Painter<'a> {
    fn new(r: &'a LoggedRoute, c: &'a ClipConfig, ego: &'a VehicleParams, camera: Option<&'a Camera>) -> Self {
        let t = times(r);
        let v: Vec<f64> = r.frames.iter().map(|f| f.speed_mps).collect();
        let a = accelerations(&t, &v);
        let v_max = v.iter().copied().fold(15.0, f64::max);
        Painter { r, c, ego, t, v, a, v_max, camera }
    }

    fn frame(&self, i: usize) -> Canvas {
        let (w, vh, sh) = (self.c.width_px as usize, self.c.view_height_px as usize, self.c.strip_height_px as usize);
        let mut out = Canvas::new(w * (1 + usize::from(self.camera.is_some())), vh + sh, Ink::Background);
        let view = self.view(i);
        let strip = self.strip(i);
        for (src, y0) in [(&view, 0), (&strip, vh)] {
            for y in 0..src.height {
                out.pixels[(y0 + y) * out.width..(y0 + y) * out.width + w].copy_from_slice(&src.pixels[y * w..(y + 1) * w]);
            }
        }
        if let Some(cam) = self.camera {
            let f = &self.r.frames[i];
            let state = crate::kinematics::VehicleState { pos: f.pos, yaw_rad: f.yaw_rad, speed_mps: f.speed_mps };
            let [cw, ch] = cam.size();
            out.image(&cam.image(self.r, &state, f.s_m, i, i, self.t[i]), cw, ch, w, 0);
        }
        out
    }

    fn view(&self, i: usize) -> Canvas {
        let (w, h) = (self.c.width_px as usize, self.c.view_height_px as usize);
        let mut cv = Canvas::new(w, h, Ink::Background);
        let f = &self.r.frames[i];
        let ppm = self.c.px_per_m;
        let (cx, cy) = (w as f64 / 2.0, h as f64 * 0.68);
        // Ego frame (x forward, y right) to pixels, heading up.
        let px = |p: P2| {
            let [x, y] = to_local(p, f.pos, f.yaw_rad);
            [cx + y * ppm, cy - x * ppm]
        };
        let reach = (w.max(h) as f64 / ppm) * 0.8 + LANE_M;
        let near = |p: P2| (p[0] - f.pos[0]).abs() < reach && (p[1] - f.pos[1]).abs() < reach;
        let path = &self.r.path;
        let step = (2.0 / ppm).max(0.5);
        let mut s = 0.0;
        let mut prev: Option<P2> = None;
        while s <= path.length() {
            let p = path.world(s, 0.0);
            if let Some(q) = prev.filter(|q| near(*q) || near(p)) {
                cv.line(px(q), px(p), LANE_M * ppm, Ink::Road);
            }
            prev = Some(p);
            s += step;
        }
        for k in 1..=i {
            let (a, b) = (self.r.frames[k - 1].pos, self.r.frames[k].pos);
            if near(a) || near(b) {
                cv.line(px(a), px(b), (0.6 * ppm).max(1.5), Ink::Trail);
            }
        }
        let stop_line = |cv: &mut Canvas, s_m: f64, ink: Ink| {
            let (p, yaw) = (path.world(s_m, 0.0), path.heading_at(s_m));
            if near(p) {
                let r = right(yaw);
                let half = LANE_M / 2.0;
                cv.line(px([p[0] - r[0] * half, p[1] - r[1] * half]), px([p[0] + r[0] * half, p[1] + r[1] * half]), (0.8 * ppm).max(2.0), ink);
                let side = [p[0] + r[0] * (half + 1.2), p[1] + r[1] * (half + 1.2)];
                cv.disc(px(side), (0.9 * ppm).max(2.5), ink);
            }
        };
        for sign in &self.r.stop_signs {
            stop_line(&mut cv, sign.s_stop_m, Ink::Red);
        }
        for light in &self.r.lights {
            let ink = match light.state.get(i).copied().unwrap_or(LightState::Green) {
                LightState::Red => Ink::Red,
                LightState::Yellow => Ink::Amber,
                LightState::Green => Ink::Green,
            };
            stop_line(&mut cv, light.s_stop_m, ink);
        }
        for act in self.r.actors.get(i).into_iter().flatten().filter(|a| near(a.obb.center)) {
            let ink = match act.kind {
                ActorKind::Vehicle => Ink::Vehicle,
                ActorKind::Walker => Ink::Walker,
                ActorKind::Static => Ink::Static,
            };
            let corners = corners(&act.obb).map(px);
            cv.fill_polygon(&corners, ink);
        }
        let ego = Obb { center: f.pos, yaw_rad: f.yaw_rad, half: [self.ego.half_length_m, self.ego.half_width_m] };
        cv.fill_polygon(&corners(&ego).map(px), Ink::Ego);
        // The windscreen, so that the heading reads at a glance.
        let fw = forward(f.yaw_rad);
        let nose = [f.pos[0] + fw[0] * self.ego.half_length_m * 0.55, f.pos[1] + fw[1] * self.ego.half_length_m * 0.55];
        let screen = Obb { center: nose, yaw_rad: f.yaw_rad, half: [self.ego.half_length_m * 0.18, self.ego.half_width_m * 0.8] };
        cv.fill_polygon(&corners(&screen).map(px), Ink::EgoDark);
        cv
    }

    fn strip(&self, i: usize) -> Canvas {
        let (w, h) = (self.c.width_px as f64, self.c.strip_height_px as f64);
        let mut cv = Canvas::new(w as usize, h as usize, Ink::StripBackground);
        let (pad, t_end) = (4.0, self.t.last().copied().unwrap_or(0.0).max(1e-6));
        let x = |t: f64| pad + (w - 2.0 * pad) * t / t_end;
        let half = h / 2.0;
        let y_speed = |v: f64| half - 3.0 - (half - 6.0) * (v / self.v_max).clamp(0.0, 1.0);
        let y_accel = |a: f64| h - 3.0 - (half - 6.0) * ((a - ACCEL_RANGE.0) / (ACCEL_RANGE.1 - ACCEL_RANGE.0)).clamp(0.0, 1.0);
        cv.fill_rect(0.0, half - 0.5, w, half + 0.5, Ink::Grid);
        cv.line([pad, y_accel(0.0)], [w - pad, y_accel(0.0)], 1.0, Ink::Grid);
        for k in 1..self.t.len() {
            let (a, b) = (k - 1, k);
            let strong = b <= i;
            cv.line([x(self.t[a]), y_speed(self.v[a])], [x(self.t[b]), y_speed(self.v[b])], 1.5, if strong { Ink::Speed } else { Ink::Faint });
            cv.line([x(self.t[a]), y_accel(self.a[a])], [x(self.t[b]), y_accel(self.a[b])], 1.5, if strong { Ink::Accel } else { Ink::Faint });
        }
        let at = x(self.t[i]);
        cv.fill_rect(at - 0.5, 0.0, at + 1.5, h, Ink::Cursor);
        cv
    }
}

fn corners(b: &Obb) -> [P2; 4] {
    let (f, r) = (forward(b.yaw_rad), right(b.yaw_rad));
    let [l, w] = b.half;
    let at = |sl: f64, sw: f64| [b.center[0] + f[0] * l * sl + r[0] * w * sw, b.center[1] + f[1] * l * sl + r[1] * w * sw];
    [at(1.0, -1.0), at(1.0, 1.0), at(-1.0, 1.0), at(-1.0, -1.0)]
}

/// What [`render`] wrote.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rendered {
    pub frames: usize,
    pub bytes: u64,
}

/// The front camera of the drive `r` for a clip (`camera` on): re-rendered on a synthetic
/// PDD (`logs`, the drivers' logs), else the recorded frames where `r`'s dataset `ds` has
/// them; None without either.
pub fn camera_for(c: &ClipConfig, logs: &crate::dataset::Dataset, ds: &crate::dataset::Dataset, r: &LoggedRoute) -> Option<Camera> {
    if !c.camera {
        return None;
    }
    let size = [c.width_px as usize, (c.width_px as usize / 2).min(c.view_height_px as usize + c.strip_height_px as usize)];
    if let Ok(Some(s)) = crate::sim::camera::SynthCamera::for_route(logs, r, size) {
        return Some(Camera::Synth(Box::new(s)));
    }
    crate::sim::camera::logged_thumbnails(ds, r, size).ok().filter(|t| t.missing < r.frames.len()).map(Camera::Logged)
}

/// Writes the drive `r`, played `speedup` times faster than real time, as the animation
/// `gif` and its poster `png`, with `camera` beside the top-down view.
pub fn render(
    r: &LoggedRoute,
    c: &ClipConfig,
    speedup: u32,
    ego: &VehicleParams,
    camera: Option<&Camera>,
    gif: &Path,
    png: &Path,
) -> Result<Rendered, StudyError> {
    let painter = Painter::new(r, c, ego, camera);
    let shown = timeline(r, c, speedup);
    let (w, h) = (c.width_px as u16 * (1 + u16::from(camera.is_some())), (c.view_height_px + c.strip_height_px) as u16);
    let enc_err = |path: &Path| {
        let path = path.to_path_buf();
        move |e: gif::EncodingError| StudyError::Encode { path: path.clone(), reason: e.to_string() }
    };
    let mut bytes = Vec::new();
    {
        let mut enc = gif::Encoder::new(&mut bytes, w, h, &gif_palette()).map_err(enc_err(gif))?;
        enc.set_repeat(gif::Repeat::Infinite).map_err(enc_err(gif))?;
        let delay = (100.0 / f64::from(c.fps)).round() as u16;
        for (k, &i) in shown.iter().enumerate() {
            let canvas = painter.frame(i);
            let mut frame = gif::Frame::from_indexed_pixels(w, h, canvas.pixels, None);
            frame.delay = delay;
            // The last frame holds a moment before the loop starts again.
            if k + 1 == shown.len() {
                frame.delay = delay.saturating_mul(10);
            }
            enc.write_frame(&frame).map_err(enc_err(gif))?;
        }
    }
    std::fs::write(gif, &bytes).map_err(io_at(gif))?;
    let poster = painter.frame(shown[shown.len() / 2]);
    let mut png_bytes = Vec::new();
    let enc = image::codecs::png::PngEncoder::new(&mut png_bytes);
    image::ImageEncoder::write_image(enc, &poster.rgb(), u32::from(w), u32::from(h), image::ExtendedColorType::Rgb8)
        .map_err(|e| StudyError::Encode { path: png.to_path_buf(), reason: e.to_string() })?;
    std::fs::write(png, &png_bytes).map_err(io_at(png))?;
    Ok(Rendered { frames: shown.len(), bytes: bytes.len() as u64 })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accelerations_are_central_differences() {
        let t = [0.0, 1.0, 2.0, 3.0];
        let v = [0.0, 1.0, 4.0, 9.0];
        assert_eq!(accelerations(&t, &v), vec![1.0, 2.0, 4.0, 5.0]);
        assert_eq!(accelerations(&[0.0, 0.0], &[1.0, 2.0]), vec![0.0, 0.0]);
        assert!(accelerations(&[], &[]).is_empty());
    }
}
