//! Planar geometry in the CARLA world frame: a route reference path with arc length `s`
//! and signed lateral offset `d` (positive to the right, as CARLA's `right_vector`).
//!
//! CARLA is left-handed: x forward, y right, z up, yaw in degrees growing clockwise seen
//! from above. With heading `h`, forward is `(cos h, sin h)` and right is `(-sin h, cos h)`.

/// A point in the ground plane (m).
pub type P2 = [f64; 2];

pub fn forward(yaw_rad: f64) -> P2 {
    [yaw_rad.cos(), yaw_rad.sin()]
}

pub fn right(yaw_rad: f64) -> P2 {
    [-yaw_rad.sin(), yaw_rad.cos()]
}

pub fn dot(a: P2, b: P2) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

pub fn sub(a: P2, b: P2) -> P2 {
    [a[0] - b[0], a[1] - b[1]]
}

/// Wraps an angle to (-pi, pi].
pub fn wrap_pi(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut x = a % t;
    if x <= -std::f64::consts::PI {
        x += t;
    } else if x > std::f64::consts::PI {
        x -= t;
    }
    x
}

/// World point expressed in a vehicle frame (x forward, y right) at `origin` with `yaw_rad`.
pub fn to_local(p: P2, origin: P2, yaw_rad: f64) -> P2 {
    let v = sub(p, origin);
    [dot(v, forward(yaw_rad)), dot(v, right(yaw_rad))]
}

/// One piece of a reference path.
#[derive(Debug, Clone, Copy)]
pub enum Segment {
    Straight {
        length_m: f64,
    },
    /// A circular arc; positive `angle_deg` turns right (yaw grows), as in CARLA.
    Arc {
        angle_deg: f64,
        radius_m: f64,
    },
}

/// A densely sampled reference path.
#[derive(Debug, Clone)]
pub struct Path {
    pts: Vec<P2>,
    heading: Vec<f64>,
    curvature: Vec<f64>,
    step: f64,
}

impl Path {
    /// Builds a path from `start` with heading `yaw_deg`, sampled every `step` metres
    /// (the total length is rounded to a whole number of steps).
    pub fn from_segments(start: P2, yaw_deg: f64, segments: &[Segment], step: f64) -> Self {
        // Piecewise-constant curvature: (from_s, to_s, curvature).
        let mut pieces = Vec::new();
        let mut total = 0.0;
        for seg in segments {
            let (len, k) = match *seg {
                Segment::Straight { length_m } => (length_m, 0.0),
                Segment::Arc { angle_deg, radius_m } => (angle_deg.to_radians().abs() * radius_m, angle_deg.signum() / radius_m),
            };
            pieces.push((total, total + len, k));
            total += len;
        }
        let h0 = yaw_deg.to_radians();
        // Heading at arc length s: the integral of the curvature.
        let heading = |s: f64| h0 + pieces.iter().map(|&(a, b, k)| k * (s.min(b) - a).max(0.0)).sum::<f64>();
        let n = (total / step).round().max(1.0) as usize;
        let mut pts = vec![start];
        let mut headings = vec![h0];
        let mut curvature = vec![pieces.first().map_or(0.0, |p| p.2)];
        let mut p = start;
        for i in 1..=n {
            let s = i as f64 * step;
            let hm = heading(s - 0.5 * step);
            p = [p[0] + step * hm.cos(), p[1] + step * hm.sin()];
            pts.push(p);
            headings.push(heading(s));
            curvature.push((heading(s) - heading(s - step)) / step);
        }
        Self { pts, heading: headings, curvature, step }
    }

    /// Resamples a polyline (a logged trajectory, say) every `step` metres; points closer
    /// than 1 mm to the previous kept one are dropped (a stopped car logs the same place).
    /// Fewer than two distinct points give a straight stub of one step along `yaw_deg`.
    pub fn from_points(points: &[P2], yaw_deg: f64, step: f64) -> Self {
        let mut pts: Vec<P2> = Vec::with_capacity(points.len());
        for &p in points {
            if pts.last().is_none_or(|q: &P2| dot(sub(p, *q), sub(p, *q)) > 1e-6) {
                pts.push(p);
            }
        }
        if pts.len() < 2 {
            let start = pts.first().copied().unwrap_or([0.0, 0.0]);
            return Self::from_segments(start, yaw_deg, &[Segment::Straight { length_m: step }], step);
        }
        let mut cum = vec![0.0];
        for w in pts.windows(2) {
            let d = sub(w[1], w[0]);
            cum.push(cum.last().copied().unwrap_or(0.0) + dot(d, d).sqrt());
        }
        let total = *cum.last().unwrap_or(&0.0);
        let n = (total / step).floor().max(1.0) as usize;
        let mut out = Vec::with_capacity(n + 1);
        let mut j = 0;
        for i in 0..=n {
            let s = (i as f64 * step).min(total);
            while j + 2 < cum.len() && cum[j + 1] < s {
                j += 1;
            }
            let f = if cum[j + 1] > cum[j] { ((s - cum[j]) / (cum[j + 1] - cum[j])).clamp(0.0, 1.0) } else { 0.0 };
            out.push([pts[j][0] + f * (pts[j + 1][0] - pts[j][0]), pts[j][1] + f * (pts[j + 1][1] - pts[j][1])]);
        }
        let heading: Vec<f64> = (0..out.len())
            .map(|i| {
                let (a, b) = if i + 1 < out.len() { (out[i], out[i + 1]) } else { (out[i - 1], out[i]) };
                (b[1] - a[1]).atan2(b[0] - a[0])
            })
            .collect();
        let mut curvature = vec![0.0];
        curvature.extend(heading.windows(2).map(|h| wrap_pi(h[1] - h[0]) / step));
        let mut unwrapped = heading.clone();
        for i in 1..unwrapped.len() {
            unwrapped[i] = unwrapped[i - 1] + wrap_pi(heading[i] - heading[i - 1]);
        }
        Self { pts: out, heading: unwrapped, curvature, step }
    }

    /// The path's sample points, every `step` metres.
    pub fn points(&self) -> &[P2] {
        &self.pts
    }

    pub fn length(&self) -> f64 {
        (self.pts.len() - 1) as f64 * self.step
    }

    fn index(&self, s: f64) -> (usize, f64) {
        let x = (s / self.step).clamp(0.0, (self.pts.len() - 1) as f64);
        let i = (x.floor() as usize).min(self.pts.len().saturating_sub(2));
        (i, x - i as f64)
    }

    /// Heading (rad) at arc length `s`; beyond the ends the path continues straight.
    pub fn heading_at(&self, s: f64) -> f64 {
        let (i, f) = self.index(s);
        let j = (i + 1).min(self.pts.len() - 1);
        self.heading[i] + f * (self.heading[j] - self.heading[i])
    }

    pub fn curvature_at(&self, s: f64) -> f64 {
        let (i, f) = self.index(s);
        if f < 0.5 || i + 1 >= self.curvature.len() {
            self.curvature[i]
        } else {
            self.curvature[i + 1]
        }
    }

    /// Largest |curvature| (1/m) over `[s0, s1]`.
    pub fn max_curvature(&self, s0: f64, s1: f64) -> f64 {
        let (i0, _) = self.index(s0);
        let (i1, _) = self.index(s1);
        self.curvature[i0..=(i1 + 1).min(self.curvature.len() - 1)].iter().fold(0.0f64, |m, k| m.max(k.abs()))
    }

    /// World point at `(s, d)`; beyond the ends the path is extended straight.
    pub fn world(&self, s: f64, d: f64) -> P2 {
        let len = self.length();
        let (base_s, extra) = if s < 0.0 {
            (0.0, s)
        } else if s > len {
            (len, s - len)
        } else {
            (s, 0.0)
        };
        let (i, f) = self.index(base_s);
        let j = (i + 1).min(self.pts.len() - 1);
        let c = [self.pts[i][0] + f * (self.pts[j][0] - self.pts[i][0]), self.pts[i][1] + f * (self.pts[j][1] - self.pts[i][1])];
        let h = self.heading_at(base_s);
        let (fw, r) = (forward(h), right(h));
        [c[0] + extra * fw[0] + d * r[0], c[1] + extra * fw[1] + d * r[1]]
    }

    /// Projects a world point to `(s, d)`, searching near `s_hint` (within `window` m).
    pub fn project(&self, p: P2, s_hint: f64, window: f64) -> (f64, f64) {
        let n = self.pts.len();
        let lo = ((s_hint - window) / self.step).floor().max(0.0) as usize;
        let hi = (((s_hint + window) / self.step).ceil() as usize).min(n - 1);
        let mut best = (f64::INFINITY, 0usize);
        for i in lo..=hi {
            let v = sub(p, self.pts[i]);
            let d2 = dot(v, v);
            if d2 < best.0 {
                best = (d2, i);
            }
        }
        let i = best.1;
        let h = self.heading[i];
        let v = sub(p, self.pts[i]);
        let along = dot(v, forward(h));
        let s = i as f64 * self.step + along;
        (s, dot(v, right(h)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn right_turn_increases_yaw_and_projects_back() {
        let path = Path::from_segments(
            [0.0, 0.0],
            0.0,
            &[Segment::Straight { length_m: 20.0 }, Segment::Arc { angle_deg: 90.0, radius_m: 10.0 }, Segment::Straight { length_m: 20.0 }],
            0.5,
        );
        let expected = 40.0 + std::f64::consts::FRAC_PI_2 * 10.0;
        assert!((path.length() - expected).abs() <= 0.25, "{}", path.length());
        assert!((path.heading_at(path.length()) - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        // The end of a right turn from +x heads to +y (CARLA: right is +y).
        let end = path.world(path.length(), 0.0);
        let overshoot = path.length() - expected;
        assert!((end[0] - 30.0).abs() < 5e-3 && (end[1] - 30.0 - overshoot).abs() < 5e-3, "{end:?}");
        for &(s, d) in &[(5.0, 1.5), (30.0, -2.0), (50.0, 3.0)] {
            let (s2, d2) = path.project(path.world(s, d), s, 10.0);
            assert!((s2 - s).abs() < 0.05 && (d2 - d).abs() < 0.05, "{s},{d} -> {s2},{d2}");
        }
    }

    #[test]
    fn a_resampled_polyline_keeps_its_shape() {
        let arc =
            Path::from_segments([3.0, -2.0], 30.0, &[Segment::Straight { length_m: 15.0 }, Segment::Arc { angle_deg: -60.0, radius_m: 20.0 }], 0.1);
        // A coarse log of the same path, with a stop (repeated points).
        let mut pts: Vec<P2> = (0..=60).map(|i| arc.world(i as f64 * arc.length() / 60.0, 0.0)).collect();
        pts.insert(10, pts[10]);
        let p = Path::from_points(&pts, 0.0, 0.5);
        assert!((p.length() - arc.length()).abs() < 0.6, "{} vs {}", p.length(), arc.length());
        for s in [2.0, 14.0, 25.0, 30.0] {
            let (a, b) = (p.world(s, 0.0), arc.world(s, 0.0));
            assert!(dot(sub(a, b), sub(a, b)).sqrt() < 0.05, "{s}: {a:?} vs {b:?}");
            assert!(wrap_pi(p.heading_at(s) - arc.heading_at(s)).abs() < 0.03);
        }
        assert!((p.curvature_at(25.0) + 1.0 / 20.0).abs() < 0.01, "{}", p.curvature_at(25.0));
        let stub = Path::from_points(&[[1.0, 1.0], [1.0, 1.0]], 90.0, 0.5);
        assert!((stub.length() - 0.5).abs() < 1e-12 && (stub.heading_at(0.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn local_frame_has_y_to_the_right() {
        let p = to_local([0.0, 1.0], [0.0, 0.0], 0.0);
        assert_eq!(p, [0.0, 1.0]);
        let q = to_local([1.0, 0.0], [0.0, 0.0], std::f64::consts::FRAC_PI_2);
        assert!((q[0]).abs() < 1e-12 && (q[1] + 1.0).abs() < 1e-12);
    }
}
