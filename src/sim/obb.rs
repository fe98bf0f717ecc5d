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
}
