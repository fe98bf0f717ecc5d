//! How the base's closed-loop speed answers the residual's speed scale, route by route: the
//! reference that `residual_target = "route"` measures a driver's route scale against. A
//! driver's route scale is its speed over the base label, summed over the route's moving
//! frames ([`super::context::route_scales`]); a roll-out is read the same way by the
//! clusters' features. But the base does not drive its label in closed loop: the safety
//! layer, the lane rules' waits and the controller's lag keep its speed below k times the
//! label, by an amount that differs by route. The DAgger round ([`super::dagger`]) drives
//! every route at every speed factor through that closed loop; its speed over its own labels
//! at each factor is this response, and a driver's target scale is the factor at which the
//! base's closed loop would reach the driver's ratio (the inverse of a least-squares line
//! through the factors). Without a response for a route (no DAgger round, recorded data) or
//! where the base's speed barely answers the factor there, the driver's ratio is the target
//! as it is.

use super::residual::SPEED_FLOOR_MPS;
use std::collections::BTreeMap;

/// Below this slope (ratio per unit of scale) a route's response is not inverted: the base's
/// speed barely depends on the factor there (a queue, a wait), and any scale would do.
pub const MIN_SLOPE: f64 = 0.25;

/// Σ speed and Σ label over a closed-loop episode's frames whose label is at least
/// [`SPEED_FLOOR_MPS`], per route and speed factor.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScaleResponse {
    sums: BTreeMap<String, Vec<(f64, f64, f64)>>,
}

impl ScaleResponse {
    /// Adds a frame of the base driving `route` at `factor`: its speed and its base label.
    pub fn add(&mut self, route: &str, factor: f64, speed_mps: f64, label_mps: f64) {
        if !(label_mps.is_finite() && label_mps >= SPEED_FLOOR_MPS && speed_mps.is_finite()) {
            return;
        }
        let points = self.sums.entry(route.to_string()).or_default();
        match points.iter_mut().find(|p| p.0 == factor) {
            Some(p) => (p.1, p.2) = (p.1 + speed_mps, p.2 + label_mps),
            None => points.push((factor, speed_mps, label_mps)),
        }
    }

    /// The base's speed over its label at each factor on `route`, in the factors' order.
    pub fn points(&self, route: &str) -> Vec<(f64, f64)> {
        let mut p: Vec<(f64, f64)> = self.sums.get(route).into_iter().flatten().map(|&(k, v, l)| (k, v / l)).collect();
        p.sort_by(|a, b| a.0.total_cmp(&b.0));
        p
    }

    /// The least-squares line ratio = a + b·k through the route's points, where there are
    /// two factors or more.
    pub fn line(&self, route: &str) -> Option<(f64, f64)> {
        let p = self.points(route);
        if p.len() < 2 {
            return None;
        }
        let n = p.len() as f64;
        let (mk, mr) = (p.iter().map(|x| x.0).sum::<f64>() / n, p.iter().map(|x| x.1).sum::<f64>() / n);
        let sxx: f64 = p.iter().map(|x| (x.0 - mk).powi(2)).sum();
        let sxy: f64 = p.iter().map(|x| (x.0 - mk) * (x.1 - mr)).sum();
        (sxx > 0.0).then(|| (mr - sxy / sxx * mk, sxy / sxx))
    }

    /// The speed scale at which the base's closed loop on `route` reaches speed-over-label
    /// `ratio` (a driver's route scale); `ratio` itself where the route has no response or
    /// its slope is below [`MIN_SLOPE`].
    pub fn scale_for(&self, route: &str, ratio: f64) -> f64 {
        match self.line(route) {
            Some((a, b)) if b >= MIN_SLOPE && ratio.is_finite() => (ratio - a) / b,
            _ => ratio,
        }
    }

    /// Each route's (ratio at scale 1, slope), for the training report.
    pub fn summary(&self) -> BTreeMap<String, [f64; 2]> {
        self.sums.keys().filter_map(|r| self.line(r).map(|(a, b)| (r.clone(), [a + b, b]))).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_driver_s_scale_is_the_factor_at_which_the_base_reaches_its_ratio() {
        let mut r = ScaleResponse::default();
        // The base reaches 0.8 of its label at factor 1 and gains 0.6 per unit of factor:
        // ratio = 0.2 + 0.6 k. Frames below the speed floor or non-finite do not count.
        for k in [0.7, 1.0, 1.3] {
            for _ in 0..3 {
                r.add("R01", k, (0.2 + 0.6 * k) * 10.0, 10.0);
            }
            r.add("R01", k, 0.0, 1.0);
            r.add("R01", k, f64::NAN, 10.0);
        }
        let (a, b) = r.line("R01").unwrap();
        assert!((a - 0.2).abs() < 1e-9 && (b - 0.6).abs() < 1e-9, "{a} {b}");
        // A driver at 0.8 of the label drives what the base drives at 1; one at the label
        // needs 1.33; the inverse takes the base to the driver's ratio.
        assert!((r.scale_for("R01", 0.8) - 1.0).abs() < 1e-9);
        assert!((r.scale_for("R01", 1.0) - 4.0 / 3.0).abs() < 1e-9);
        for h in [0.7, 0.95, 1.1] {
            let k = r.scale_for("R01", h);
            assert!((a + b * k - h).abs() < 1e-9);
        }
        // No response, one factor only, or a flat one: the ratio as it is.
        assert_eq!(r.scale_for("R02", 0.9), 0.9);
        let mut flat = ScaleResponse::default();
        flat.add("R03", 1.0, 5.0, 10.0);
        assert_eq!(flat.scale_for("R03", 0.9), 0.9);
        for k in [0.7, 1.3] {
            flat.add("R03", k, 5.0 + k, 10.0);
        }
        assert!(flat.line("R03").unwrap().1 < MIN_SLOPE);
        assert_eq!(flat.scale_for("R03", 0.9), 0.9);
        assert_eq!(r.summary()["R01"].map(|x| (x * 1e6).round() / 1e6), [0.8, 0.6]);
    }
}
