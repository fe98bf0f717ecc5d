//! The safety layer's crossing rule ([`super::shield`]): yield to an actor that moves across
//! the path the ego will drive (a crossing flow at a junction, a walker stepping out), read
//! from the same slots as the lane rules ([`super::gap`]).
//!
//! Each actor is taken at constant velocity, and the ego's path as straight through the point
//! where the actor's track meets it, with the path's heading there (so that traffic following
//! a bend does not cross it). The actor's speed across the path must be at least
//! [`MIN_CROSSING_MPS`] and more than its speed along it: a car changing lanes ahead is the
//! corridor's front vehicle, not a crossing. A flow may cross at an angle, from beside or
//! behind the ego. From the actor's offset to the path, that speed gives the interval
//! [t_in, t_out] in which its box is within the corridor: the two half widths and
//! [`super::gap::CORRIDOR_MARGIN_M`]. Over that interval its box covers a stretch of the path.
//! The ego's front reaches the stretch's near end at t_arr, and its rear clears the far end
//! at t_clear. Both times are counted from the ego's speed, accelerating at
//! [`LAUNCH_ACCEL_MPS2`]. They conflict, as synth's drivers judge a crossing gap, when
//! t_in − [`MARGIN_S`] < t_clear and t_out + 0.3·[`MARGIN_S`] > t_arr. The ego then stops
//! before the near end, as before a red light's line. An ego whose front is already past the
//! near end (a longer actor's stretch begins nearer than the one it stopped for) stops where
//! it is while slower than [`COMMITTED_MPS`], rather than creep on into the flow.

use super::gap::{Paths, Seen, CORRIDOR_MARGIN_M};
use crate::kinematics::{time_to_cover, VehicleParams};

/// An actor moving across the ego's path slower than this (m/s) is left to the corridor
/// rule: traffic along the road, whose speed across it is the road's bend and its drift.
pub const MIN_CROSSING_MPS: f64 = 1.0;
/// The margin of the crossing gap (s): the actor must reach the corridor this much after the
/// ego has cleared it. Synth's drivers ask 0.5 of their gap acceptance (1.5 to 3 s).
pub const MARGIN_S: f64 = 1.0;
/// An ego whose front has entered a crossing actor's stretch at this speed or faster (m/s)
/// drives on; slower, it stops where it is.
pub const COMMITTED_MPS: f64 = 2.0;
/// The acceleration the ego is counted on for while it crosses (m/s²): the default
/// controller's comfort acceleration on the grid's slowest row (2 x 0.7).
pub const LAUNCH_ACCEL_MPS2: f64 = 1.4;

/// How the ego yields to an actor crossing its path ([`crossing_line`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Yield {
    /// Stop before the stretch the actor's box covers: its near end, ahead of the ego's
    /// centre (m), as before a red light's line.
    Before(f64),
    /// The ego's front has already entered that stretch while slower than
    /// [`COMMITTED_MPS`]: stop where it is.
    Here,
}

/// How the ego at speed `v`, driving `paths`' commanded path, must yield to actor `a`
/// moving across it ([`Yield`]). None when the actor does not cross, has passed, meets the
/// path where the ego's front already is at [`COMMITTED_MPS`] or faster, or leaves the ego
/// the gap to cross first.
pub fn crossing_line(a: &Seen, v: f64, paths: &Paths, vehicle: &VehicleParams) -> Option<Yield> {
    if !v.is_finite() {
        return None;
    }
    // Its velocity in the ego's frame.
    let (ux, uy) = (v + a.rel_forward_mps, a.rel_right_mps);
    // The path taken straight through the point where the actor's track meets it: that point
    // estimated with the path's heading abeam the actor, then the heading there.
    let track = |x_ref: f64| {
        let (x_ref, heading) = (x_ref.max(0.0), paths.command_heading(x_ref.max(0.0)));
        let (c, s) = (heading.cos(), heading.sin());
        let (dx, dy) = (a.x_m() - x_ref, a.y_m() - paths.command_y(x_ref));
        // Offset from the path and velocity across it (to its right); position and velocity
        // along it, from the ego.
        (-dx * s + dy * c, -ux * s + uy * c, x_ref + dx * c + dy * s, ux * c + uy * s)
    };
    let meets = |(offset, across, at, along): (f64, f64, f64, f64)| at - along * offset / across;
    let first = track(a.x_m());
    if first.1.abs() < MIN_CROSSING_MPS {
        return None;
    }
    let (offset, across, at, along) = track(meets(first));
    if across.abs() < MIN_CROSSING_MPS || across.abs() <= along.abs() {
        return None;
    }
    let half = vehicle.half_width_m + a.half_across_m() + CORRIDOR_MARGIN_M;
    let (t1, t2) = ((-half - offset) / across, (half - offset) / across);
    let (t_in, t_out) = (t1.min(t2).max(0.0), t1.max(t2));
    if t_out <= 0.0 {
        return None;
    }
    // Where its box is along the path while it is in the corridor.
    let (s_in, s_out) = (at + along * t_in, at + along * t_out);
    let (near, far) = (s_in.min(s_out) - a.half_along_m(), s_in.max(s_out) + a.half_along_m());
    // The ego's front already in the stretch: an ego still slower than COMMITTED_MPS stops
    // where it is (its front in the stretch's margins, not yet in the actor's way); a faster
    // one is committed and goes on.
    let gap = near - vehicle.half_length_m;
    if (gap <= 0.0 && v >= COMMITTED_MPS) || far + vehicle.half_length_m <= 0.0 {
        return None;
    }
    let t_arr = time_to_cover(v, LAUNCH_ACCEL_MPS2, gap);
    let t_clear = time_to_cover(v, LAUNCH_ACCEL_MPS2, far + vehicle.half_length_m);
    let conflict = t_in - MARGIN_S < t_clear && t_out + 0.3 * MARGIN_S > t_arr;
    conflict.then_some(if gap <= 0.0 { Yield::Here } else { Yield::Before(near) })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A car at (x, y) in the ego's frame, moving at world velocity `vel` (ego frame axes)
    /// beside an ego at speed `v`, its box turned along its velocity.
    fn car(v: f64, x: f64, y: f64, vel: [f64; 2]) -> Seen {
        Seen::boxed([x, y], [vel[0] - v, vel[1]], [4.8, crate::policy::surroundings::width_of_length_m(4.8)], vel[1].atan2(vel[0]))
    }

    #[test]
    fn a_crossing_car_is_yielded_to_until_it_has_passed_or_is_far_enough() {
        let vp = VehicleParams::default();
        let straight = Paths::new(&vp, 0.0, 0.0);
        let line = |a: &Seen, v: f64| crossing_line(a, v, &straight, &vp);
        // A car 12 m ahead, 25 m to the left, crossing to the right at 13 m/s: it reaches the
        // corridor at 1.6 s, when the ego at 4 m/s reaches its track: stop before the near
        // edge of the track.
        let crossing = car(4.0, 12.0, -25.0, [0.0, 13.0]);
        let Some(Yield::Before(near)) = line(&crossing, 4.0) else { panic!("a conflict") };
        assert!((near - (12.0 - crossing.half_along_m())).abs() < 1e-9);
        // The same car moving away, or already past the path by more than the corridor: none.
        assert_eq!(line(&car(4.0, 12.0, -15.0, [0.0, -13.0]), 4.0), None);
        assert_eq!(line(&car(4.0, 12.0, 6.0, [0.0, 13.0]), 4.0), None);
        // Far enough away that the ego clears the track first: 120 m to the left (9 s).
        assert_eq!(line(&car(4.0, 12.0, -120.0, [0.0, 13.0]), 4.0), None);
        // From a standstill the ego's front reaches the track at 3.5 s and its rear clears it at
        // 4.7 s: a car 50 m out (in the corridor from 3.6 s) is yielded to; one 30 m out has
        // left the corridor by 2.6 s and one 90 m out enters it at 6.6 s: neither is.
        assert!(matches!(line(&car(0.0, 12.0, -50.0, [0.0, 13.0]), 0.0), Some(Yield::Before(_))));
        assert_eq!(line(&car(0.0, 12.0, -30.0, [0.0, 13.0]), 0.0), None);
        assert_eq!(line(&car(0.0, 12.0, -90.0, [0.0, 13.0]), 0.0), None);
        // Its track already under the ego's front: at 4 m/s the ego is committed and goes on;
        // creeping at 1 m/s it stops where it is. Its track behind the ego's rear: none.
        assert_eq!(line(&car(4.0, 2.0, -8.0, [0.0, 13.0]), 4.0), None);
        assert_eq!(line(&car(1.0, 2.0, -8.0, [0.0, 13.0]), 1.0), Some(Yield::Here));
        assert_eq!(line(&car(1.0, -6.0, -8.0, [0.0, 13.0]), 1.0), None);
        // Traffic along the road: a car ahead in the lane, an oncoming one, one changing into
        // the ego's lane ahead: none.
        assert_eq!(line(&car(8.0, 20.0, 0.0, [6.0, 0.0]), 8.0), None);
        assert_eq!(line(&car(8.0, 20.0, -3.5, [-9.0, 0.0]), 8.0), None);
        assert_eq!(line(&car(8.0, 15.0, -3.0, [8.0, 1.5]), 8.0), None);
    }

    #[test]
    fn a_flow_crossing_at_an_angle_is_yielded_to_where_its_track_meets_the_path() {
        let vp = VehicleParams::default();
        let straight = Paths::new(&vp, 0.0, 0.0);
        // A car behind and 26 m to the left of an ego at 4 m/s, crossing at 57° (8.6 m/s
        // along, 13.5 across): its track meets the path 11 m ahead, where it is in the
        // corridor from 1.7 s to 2.2 s, its box over about 7.3 to 14.9 m along it; the ego's
        // front gets there at 1.0 s: stop before that stretch.
        let a = car(4.0, -5.6, -26.2, [8.6, 13.5]);
        let Some(Yield::Before(near)) = crossing_line(&a, 4.0, &straight, &vp) else { panic!("a conflict") };
        let t_in = (26.2 - (vp.half_width_m + a.half_across_m() + CORRIDOR_MARGIN_M)) / 13.5;
        assert!((near - (-5.6 + 8.6 * t_in - a.half_along_m())).abs() < 1e-9, "{near}");
        assert!(near > 6.0 && near < 8.0);
        // The same car on a track at 30° to the path (more along it than across): none.
        assert_eq!(crossing_line(&car(4.0, -5.6, -10.0, [13.5, 7.8]), 4.0, &straight, &vp), None);
    }

    #[test]
    fn traffic_that_follows_a_bend_is_not_crossing_it() {
        let vp = VehicleParams::default();
        // Holding a right bend of radius 40 m: an oncoming car 20 m ahead in the other lane
        // heads along the bend there, so its velocity in the ego's frame points across the
        // ego's heading; measured against the path's heading it does not cross.
        let k = 1.0 / 40.0;
        let hold = vp.steer_for_curvature(k);
        let p = Paths::new(&vp, hold, hold);
        let (x, heading) = (20.0, (k * 20.0f64).atan());
        let y = p.command_y(x) - 3.5 / heading.cos();
        let vel = [-9.0 * heading.cos(), -9.0 * heading.sin()];
        let oncoming = car(8.0, x, y, vel);
        assert!(oncoming.rel_right_mps.abs() > MIN_CROSSING_MPS, "across the ego's heading it moves");
        assert_eq!(crossing_line(&oncoming, 8.0, &p, &vp), None);
        // The same car crossing the bend's path at right angles is yielded to.
        let across = [9.0 * heading.sin(), -9.0 * heading.cos()];
        assert!(matches!(crossing_line(&car(8.0, x, p.command_y(x) + 20.0, across), 8.0, &p, &vp), Some(Yield::Before(_))));
    }
}
