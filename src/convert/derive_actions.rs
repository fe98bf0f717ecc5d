//! `pdd convert --derive-actions`: the fallback for logs without human controls (DMW's metric
//! log has no control key). A frame whose throttle, brake or steer is null gets the pedals
//! that take pdd's vehicle model ([`crate::kinematics`], with the simulator's substeps) from
//! that frame's logged speed and yaw to the next frame's in one frame interval: throttle or
//! brake by bisection on the speed reached, then steer by bisection on the yaw reached with
//! those pedals. The last frame repeats the one before it. Targets outside what the model can
//! do saturate at the pedal limits. So the derived actions are what pdd's simulator needs to
//! replay the log; they are not the human's pedal positions, and the routes row says which
//! routes have them (`action_source` = `derived`).

use crate::kinematics::{Pedals, VehicleParams, VehicleState};
use crate::record::FrameRecord;

/// Bisection steps (the interval [-1, 1] shrinks to 2^-40).
const ITERATIONS: usize = 40;

/// The state after one frame interval `dt` with `p` held, as the simulator integrates it.
fn after(vehicle: &VehicleParams, speed_mps: f64, p: Pedals, dt: f64) -> VehicleState {
    vehicle.step_frame(VehicleState { pos: [0.0, 0.0], yaw_rad: 0.0, speed_mps }, p, dt)
}

/// The u in [-1, 1] where the increasing function `f` crosses `target` (an end when it does
/// not; 0 where `f` is flat, as yaw is for any steer at a standstill).
fn bisect(f: impl Fn(f64) -> f64, target: f64) -> f64 {
    let (mut lo, mut hi) = (-1.0f64, 1.0f64);
    if f(hi) - f(lo) < 1e-12 {
        return 0.0;
    }
    if f(lo) >= target {
        return lo;
    }
    if f(hi) <= target {
        return hi;
    }
    for _ in 0..ITERATIONS {
        let mid = 0.5 * (lo + hi);
        if f(mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The pedals that take the model from (`v0`, `yaw0`) to (`v1`, `yaw1`) in `dt`.
pub fn pedals_between(vehicle: &VehicleParams, v0: f64, yaw0_rad: f64, v1: f64, yaw1_rad: f64, dt: f64) -> Pedals {
    // u > 0 is throttle, u < 0 brake: the speed reached grows with u.
    let pedals = |u: f64| Pedals { throttle: u.max(0.0), brake: (-u).max(0.0), steer: 0.0 };
    let u = bisect(|u| after(vehicle, v0, pedals(u), dt).speed_mps, v1);
    let p = pedals(u);
    // Positive steer turns right, where yaw grows.
    let turn = crate::geometry::wrap_pi(yaw1_rad - yaw0_rad);
    let steer = bisect(|s| after(vehicle, v0, Pedals { steer: s, ..p }, dt).yaw_rad, turn);
    Pedals { steer, ..p }
}

/// Fills the actions of every frame that lacks one; returns how many frames were filled.
/// `frames` are one route's, in frame order, logged at `fps`.
pub fn fill(frames: &mut [FrameRecord], fps: f64, vehicle: &VehicleParams) -> usize {
    let dt = 1.0 / fps;
    let missing = |r: &FrameRecord| r.throttle.is_none() || r.brake.is_none() || r.steer.is_none();
    let mut filled = 0;
    for k in 0..frames.len() {
        if !missing(&frames[k]) {
            continue;
        }
        let p = match (frames.get(k + 1), k.checked_sub(1).map(|j| &frames[j])) {
            (Some(next), _) => {
                let (a, b) = (&frames[k], next);
                let gap = ((b.frame - a.frame) as f64).max(1.0);
                pedals_between(vehicle, a.speed_mps, a.yaw_deg.to_radians(), b.speed_mps, b.yaw_deg.to_radians(), gap * dt)
            }
            (None, Some(prev)) => {
                Pedals { throttle: prev.throttle.unwrap_or(0.0), brake: prev.brake.unwrap_or(0.0), steer: prev.steer.unwrap_or(0.0) }
            }
            (None, None) => Pedals::default(),
        };
        let r = &mut frames[k];
        (r.throttle, r.brake, r.steer) = (Some(p.throttle), Some(p.brake), Some(p.steer));
        filled += 1;
    }
    filled
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_derived_pedals_are_the_ones_that_moved_the_model() {
        let v = VehicleParams::default();
        for (speed, p) in [
            (8.0, Pedals { throttle: 0.35, brake: 0.0, steer: 0.04 }),
            (12.0, Pedals { throttle: 0.0, brake: 0.4, steer: -0.02 }),
            (3.0, Pedals { throttle: 0.8, brake: 0.0, steer: 0.2 }),
        ] {
            let s = after(&v, speed, p, 0.05);
            let got = pedals_between(&v, speed, 0.0, s.speed_mps, s.yaw_rad, 0.05);
            for (a, b) in [(got.throttle, p.throttle), (got.brake, p.brake), (got.steer, p.steer)] {
                assert!((a - b).abs() < 1e-6, "{got:?} vs {p:?}");
            }
        }
        // A speed the model cannot reach in one interval saturates the pedal.
        assert_eq!(pedals_between(&v, 10.0, 0.0, 30.0, 0.0, 0.05).throttle, 1.0);
        assert_eq!(pedals_between(&v, 10.0, 0.0, 0.0, 0.0, 0.05).brake, 1.0);
        // At a standstill the steer has no effect: none is derived.
        assert_eq!(pedals_between(&v, 0.0, 0.0, 0.0, 0.1, 0.05).steer, 0.0);
    }
}
