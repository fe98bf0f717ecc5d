//! Oriented bounding boxes in the ground plane and their overlap test (separating axes).

use crate::geometry::{dot, forward, right, sub, P2};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obb {
    pub center: P2,
    pub yaw_rad: f64,
    /// Half length (along the heading) and half width.
    pub half: [f64; 2],
}

impl Obb {
    fn axes(&self) -> [P2; 2] {
        [forward(self.yaw_rad), right(self.yaw_rad)]
    }

    /// Half the box's extent projected on a unit axis.
    fn radius_on(&self, axis: P2) -> f64 {
        let [f, r] = self.axes();
        self.half[0] * dot(f, axis).abs() + self.half[1] * dot(r, axis).abs()
    }

    /// Half the box's extent along the frame's two axes (x, y): the bounds of the box turned
    /// by its heading.
    pub fn half_extent(&self) -> [f64; 2] {
        [self.radius_on([1.0, 0.0]), self.radius_on([0.0, 1.0])]
    }

    /// Its four corners, in turn round the box.
    pub fn corners(&self) -> [P2; 4] {
        let [f, r] = self.axes();
        let [hl, hw] = self.half;
        let corner = |a: f64, b: f64| [self.center[0] + a * hl * f[0] + b * hw * r[0], self.center[1] + a * hl * f[1] + b * hw * r[1]];
        [corner(1.0, 1.0), corner(1.0, -1.0), corner(-1.0, -1.0), corner(-1.0, 1.0)]
    }

    /// Across which span (least, greatest y) the box reaches at `x`; None where it does not
    /// reach that far along x.
    pub fn span_across_at(&self, x: f64) -> Option<(f64, f64)> {
        let corners = self.corners();
        let mut span: Option<(f64, f64)> = None;
        for k in 0..4 {
            let (p, q) = (corners[k], corners[(k + 1) % 4]);
            if (p[0] - x) * (q[0] - x) > 0.0 {
                continue;
            }
            // Where that edge crosses x (an edge along x gives both its ends).
            let ys = if (q[0] - p[0]).abs() < 1e-12 { [p[1], q[1]] } else { [p[1] + (q[1] - p[1]) * (x - p[0]) / (q[0] - p[0]); 2] };
            for y in ys {
                span = Some(span.map_or((y, y), |(lo, hi)| (lo.min(y), hi.max(y))));
            }
        }
        span
    }

    /// Whether the two boxes overlap (touching counts).
    pub fn overlaps(&self, o: &Obb) -> bool {
        let d = sub(o.center, self.center);
        let [a0, a1] = self.axes();
        let [b0, b1] = o.axes();
        [a0, a1, b0, b1].iter().all(|&ax| dot(d, ax).abs() <= self.radius_on(ax) + o.radius_on(ax))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_4;

    fn b(x: f64, y: f64, yaw: f64, l: f64, w: f64) -> Obb {
        Obb { center: [x, y], yaw_rad: yaw, half: [l, w] }
    }

    #[test]
    fn separating_axes_match_analytic_cases() {
        let car = b(0.0, 0.0, 0.0, 2.0, 1.0);
        // Axis-aligned: bumpers 0.1 m apart, then 0.1 m overlapping.
        assert!(!car.overlaps(&b(4.1, 0.0, 0.0, 2.0, 1.0)));
        assert!(car.overlaps(&b(3.9, 0.0, 0.0, 2.0, 1.0)));
        // Side by side in adjacent lanes (3.5 m apart) do not touch.
        assert!(!car.overlaps(&b(0.0, 3.5, 0.0, 2.0, 1.0)));
        // A unit square turned 45°: its corner reaches sqrt(2) from its centre.
        let diamond = b(2.0 + 2f64.sqrt() - 0.01, 0.0, FRAC_PI_4, 1.0, 1.0);
        assert!(car.overlaps(&diamond));
        let apart = b(2.0 + 2f64.sqrt() + 0.01, 0.0, FRAC_PI_4, 1.0, 1.0);
        assert!(!car.overlaps(&apart));
        // Near the corner: the boxes' projections overlap on the first box's axes but the
        // rotated box's axis separates them (only the SAT on all four axes sees it).
        let corner = b(2.5, 1.5, FRAC_PI_4, 0.5, 0.5);
        assert!(!car.overlaps(&corner));
        assert_eq!(car.overlaps(&diamond), diamond.overlaps(&car));
    }

    #[test]
    fn the_half_extent_and_the_spans_are_the_corners_bounds() {
        for yaw in [0.0, 0.3, FRAC_PI_4, 1.2, -2.0] {
            let o = b(3.0, -1.0, yaw, 2.4, 0.9);
            let c = o.corners();
            let (xs, ys) = (c.map(|p| p[0]), c.map(|p| p[1]));
            let bound = |v: [f64; 4], k: usize| v.iter().map(|&z| (z - o.center[k]).abs()).fold(0.0, f64::max);
            let h = o.half_extent();
            assert!((h[0] - bound(xs, 0)).abs() < 1e-12 && (h[1] - bound(ys, 1)).abs() < 1e-12, "{yaw}: {h:?}");
            // Swept along x, the spans cover exactly the box's bounds across.
            let steps: Vec<(f64, f64)> = (0..=1000).filter_map(|i| o.span_across_at(3.0 - h[0] + 2.0 * h[0] * i as f64 / 1000.0)).collect();
            let lo = steps.iter().map(|s| s.0).fold(f64::INFINITY, f64::min);
            let hi = steps.iter().map(|s| s.1).fold(f64::NEG_INFINITY, f64::max);
            assert!((lo - (-1.0 - h[1])).abs() < 0.01 && (hi - (-1.0 + h[1])).abs() < 0.01, "{yaw}: {lo} {hi}");
            assert_eq!(o.span_across_at(3.0 + h[0] + 0.01), None);
        }
    }
}
