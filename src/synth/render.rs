//! A simple perspective renderer for the synthetic front camera: sky, ground, road with
//! lane markings, junction areas, and vehicles, walkers, props, traffic lights and stop
//! signs as shaded boxes, seen from the ego camera with the logged field of view.
//!
//! Pixels are computed in the ground plane row by row (each image row below the horizon
//! is one forward distance), which keeps a 256x128 frame well under a millisecond.

use super::scene::{World, LANE_WIDTH_M};
use crate::geometry::{dot, forward, right, sub, P2};
use crate::kinematics::VehicleState;

/// Where the camera sits on the ego, in the vehicle frame (m).
pub const CAMERA_X_M: f64 = 1.5;
pub const CAMERA_Z_M: f64 = 2.0;

/// A box to draw: centre on the ground, half sizes, heading and colour.
#[derive(Debug, Clone, Copy)]
pub struct Shape {
    pub center: P2,
    pub base_z: f64,
    pub extent: [f64; 3],
    pub yaw_rad: f64,
    pub color: [u8; 3],
}

/// Colours and light of one weather preset.
#[derive(Debug, Clone, Copy)]
struct Look {
    sky_top: [f32; 3],
    sky_horizon: [f32; 3],
    light: f32,
    fog_m: f32,
    wet: bool,
}

fn look(weather: &str) -> Look {
    let night = weather.contains("Night");
    let sunset = weather.contains("Sunset");
    let rain = weather.contains("Rain");
    let cloudy = weather.contains("Cloudy") || rain;
    let (sky_top, sky_horizon) = if night {
        ([10.0, 12.0, 30.0], [35.0, 38.0, 60.0])
    } else if sunset {
        ([70.0, 90.0, 150.0], [240.0, 150.0, 90.0])
    } else if cloudy {
        ([120.0, 125.0, 135.0], [185.0, 188.0, 192.0])
    } else {
        ([60.0, 120.0, 210.0], [175.0, 205.0, 235.0])
    };
    Look {
        sky_top,
        sky_horizon,
        light: if night {
            0.35
        } else if sunset {
            0.8
        } else if cloudy {
            0.85
        } else {
            1.0
        },
        fog_m: if rain {
            90.0
        } else if night {
            120.0
        } else {
            250.0
        },
        wet: weather.contains("Wet") || rain,
    }
}

/// Renders one RGB frame (row-major, 3 bytes per pixel).
pub fn render(
    world: &World,
    weather: &str,
    ego: &VehicleState,
    ego_s: f64,
    shapes: &mut [Shape],
    width: u32,
    height: u32,
    fov_deg: f64,
    out: &mut Vec<u8>,
) {
    let (w, h) = (width as usize, height as usize);
    out.clear();
    out.resize(w * h * 3, 0);
    let lk = look(weather);
    let f = (w as f64 / 2.0) / (fov_deg.to_radians() / 2.0).tan();
    let (cx, cy) = (w as f64 / 2.0, h as f64 / 2.0);
    let (fw, rt) = (forward(ego.yaw_rad), right(ego.yaw_rad));
    let cam = [ego.pos[0] + fw[0] * CAMERA_X_M, ego.pos[1] + fw[1] * CAMERA_X_M];

    let d_min = world.lanes.iter().map(|l| l.d).fold(f64::INFINITY, f64::min) - LANE_WIDTH_M / 2.0;
    let d_max = world.lanes.iter().map(|l| l.d).fold(f64::NEG_INFINITY, f64::max) + LANE_WIDTH_M / 2.0;
    let mut boundaries: Vec<(f64, bool)> = vec![(d_min, false), (d_max, false)];
    let mut lanes = world.lanes.clone();
    lanes.sort_by(|a, b| a.d.total_cmp(&b.d));
    for pair in lanes.windows(2) {
        boundaries.push((0.5 * (pair[0].d + pair[1].d), pair[0].same_direction == pair[1].same_direction));
    }
    let asphalt: [f32; 3] = if lk.wet { [58.0, 58.0, 62.0] } else { [88.0, 88.0, 92.0] };
    let len = world.path.length();

    let mut s_hint = ego_s;
    for v in 0..h {
        let row = &mut out[v * w * 3..(v + 1) * w * 3];
        let dv = v as f64 + 0.5 - cy;
        if dv <= 0.0 {
            let t = (v as f32 / cy as f32).clamp(0.0, 1.0);
            let c = mix(lk.sky_top, lk.sky_horizon, t);
            for px in row.chunks_exact_mut(3) {
                px.copy_from_slice(&to_u8(c));
            }
            continue;
        }
        let x = f * CAMERA_Z_M / dv;
        let center = [cam[0] + fw[0] * x, cam[1] + fw[1] * x];
        let (s_c, d_c) = world.path.project(center, s_hint, 30.0);
        s_hint = s_c;
        let hd = world.path.heading_at(s_c.clamp(0.0, len));
        let (tc, nc) = (forward(hd), right(hd));
        let fog = 1.0 - (-(x as f32) / lk.fog_m).exp();
        let mark_w = (0.12f64).max(x / f * 0.6);
        for (u, px) in row.chunks_exact_mut(3).enumerate() {
            let y = (u as f64 + 0.5 - cx) * x / f;
            let off = [rt[0] * y, rt[1] * y];
            let s = s_c + dot(off, tc);
            let d = d_c + dot(off, nc);
            let junction = world.junction.is_some_and(|(a, b)| s > a && s < b && d.abs() < 22.0);
            let on_road = s > -40.0 && s < len + 60.0 && d > d_min && d < d_max;
            let mut c: [f32; 3] = if junction || on_road {
                asphalt
            } else if s > -40.0 && s < len + 60.0 && (d > d_min - 2.5 && d < d_max + 2.5) {
                [150.0, 148.0, 140.0]
            } else {
                [86.0, 112.0, 64.0]
            };
            if on_road && !junction {
                for &(bd, dashed) in &boundaries {
                    if (d - bd).abs() < mark_w * 0.5 {
                        let solid_edge = bd == d_min || bd == d_max;
                        if solid_edge || !dashed || s.rem_euclid(9.0) < 3.0 {
                            c = if !dashed && !solid_edge { [200.0, 170.0, 40.0] } else { [225.0, 225.0, 225.0] };
                        }
                    }
                }
            }
            let c = scale(c, lk.light);
            px.copy_from_slice(&to_u8(mix(c, lk.sky_horizon, fog)));
        }
    }

    // Boxes, far to near.
    shapes.sort_by(|a, b| {
        let da = dot(sub(a.center, cam), fw);
        let db = dot(sub(b.center, cam), fw);
        db.total_cmp(&da)
    });
    for sh in shapes.iter() {
        let depth = dot(sub(sh.center, cam), fw);
        if !(0.5..=120.0).contains(&depth) {
            continue;
        }
        draw_box(out, w, h, f, cx, cy, cam, fw, rt, sh, lk);
    }
}

#[allow(clippy::too_many_arguments)]
fn draw_box(out: &mut [u8], w: usize, h: usize, f: f64, cx: f64, cy: f64, cam: P2, fw: P2, rt: P2, sh: &Shape, lk: Look) {
    let (bf, br) = (forward(sh.yaw_rad), right(sh.yaw_rad));
    let [ex, ey, ez] = sh.extent;
    // Corners: index bit 0 = +x, bit 1 = +y, bit 2 = top.
    let mut cam_pts = [[0.0f64; 3]; 8];
    for (i, cp) in cam_pts.iter_mut().enumerate() {
        let sx = if i & 1 != 0 { ex } else { -ex };
        let sy = if i & 2 != 0 { ey } else { -ey };
        let z = sh.base_z + if i & 4 != 0 { 2.0 * ez } else { 0.0 };
        let p = [sh.center[0] + bf[0] * sx + br[0] * sy, sh.center[1] + bf[1] * sx + br[1] * sy];
        let rel = sub(p, cam);
        *cp = [dot(rel, fw), dot(rel, rt), z - CAMERA_Z_M];
    }
    if cam_pts.iter().all(|p| p[0] < 0.3) {
        return;
    }
    let project = |p: [f64; 3]| {
        let x = p[0].max(0.3);
        [cx + f * p[1] / x, cy - f * p[2] / x]
    };
    // Faces as corner lists with an outward normal in the ego frame.
    let faces: [([usize; 4], [f64; 3], f32); 5] = [
        ([4, 5, 7, 6], [0.0, 0.0, 1.0], 1.15),
        ([1, 3, 7, 5], [dot(bf, fw), dot(bf, rt), 0.0], 0.85),
        ([0, 4, 6, 2], [-dot(bf, fw), -dot(bf, rt), 0.0], 0.85),
        ([2, 6, 7, 3], [dot(br, fw), dot(br, rt), 0.0], 0.7),
        ([0, 1, 5, 4], [-dot(br, fw), -dot(br, rt), 0.0], 0.7),
    ];
    let base = [sh.color[0] as f32, sh.color[1] as f32, sh.color[2] as f32];
    let depth = cam_pts.iter().map(|p| p[0]).sum::<f64>() / 8.0;
    let fog = 1.0 - (-(depth as f32) / lk.fog_m).exp();
    for (idx, normal, shade) in faces {
        let c = [0, 1, 2, 3].map(|k| cam_pts[idx[k]]);
        let mid = [(c[0][0] + c[2][0]) / 2.0, (c[0][1] + c[2][1]) / 2.0, (c[0][2] + c[2][2]) / 2.0];
        if normal[0] * mid[0] + normal[1] * mid[1] + normal[2] * mid[2] >= 0.0 {
            continue; // facing away
        }
        let poly = c.map(project);
        let col = to_u8(mix(scale(base, shade * lk.light.max(0.45)), lk.sky_horizon, fog));
        fill_convex(out, w, h, &poly, col);
    }
}

/// Scanline fill of a convex quad.
fn fill_convex(out: &mut [u8], w: usize, h: usize, poly: &[[f64; 2]; 4], col: [u8; 3]) {
    let y0 = poly.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min).max(0.0).floor() as usize;
    let y1 = poly.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max).min(h as f64 - 1.0);
    if y1 < 0.0 {
        return;
    }
    for y in y0..=(y1 as usize).min(h - 1) {
        let yc = y as f64 + 0.5;
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for k in 0..4 {
            let (a, b) = (poly[k], poly[(k + 1) % 4]);
            if (a[1] <= yc && b[1] > yc) || (b[1] <= yc && a[1] > yc) {
                let x = a[0] + (yc - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
                lo = lo.min(x);
                hi = hi.max(x);
            }
        }
        if lo > hi {
            continue;
        }
        let x0 = lo.max(0.0).round() as usize;
        let x1 = hi.min(w as f64).round() as usize;
        for x in x0..x1.min(w) {
            out[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&col);
        }
    }
}

fn mix(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t]
}

fn scale(a: [f32; 3], k: f32) -> [f32; 3] {
    [a[0] * k, a[1] * k, a[2] * k]
}

fn to_u8(c: [f32; 3]) -> [u8; 3] {
    c.map(|x| x.clamp(0.0, 255.0) as u8)
}
