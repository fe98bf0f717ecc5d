//! The safety layer's lane rules ([`super::shield`]), read from the surroundings' slots
//! (the nearest actors in six sectors of the ego's frame, x forward and y to the right) and
//! two steers: the one the policy commands and the one that holds the ego's lane (pure
//! pursuit towards the hold points, the route's path moved to the ego's own offset).
//!
//! The paths they stand for: holding the lane follows the arc of the hold steer's curvature
//! κ_h (the road's bend through the ego), y_h(x) = κ_h·x²/2; the commanded path departs from
//! it over the pursuit's look-ahead L and then runs parallel to it,
//! y_c(x) = y_h(x) + (κ_c − κ_h)·min(x, L)²/2. Two rules follow:
//! - **the gap check** (steer): where the commanded path ends more than [`MOVE_M`] to a
//!   side of the held one, the ego is moving into the lane on that side. Every actor in
//!   that lane (0.5 m to a lane width and 1.5 m across from the held path: vehicles,
//!   walkers, props; beyond the hold point, across from the road's direction from there;
//!   behind the ego, across from the road's direction through it, [`lane_y`]) must leave a
//!   gap, as synth's drivers ask of a lane before they change
//!   into it: ahead, more than [`MIN_GAP_M`] plus half the gap time of closing speed
//!   between the bumpers; oncoming,
//!   more than the oncoming time before it arrives; behind, more than 0.8 s of its speed
//!   (at least 4 m) and more than the gap time before it closes in, both when the ego's box
//!   reaches that actor's line ([`Launch`]: a slow ego creeping out round an obstacle is
//!   still entering the lane seconds later, and the vehicle behind has closed in by then).
//!   Without a gap the ego holds its lane: the hold steer replaces the commanded one.
//! - **the corridor** (speed): every actor ahead whose centre is within the two half widths
//!   and [`CORRIDOR_MARGIN_M`] of the path the ego will drive (after the gap check), where
//!   the ego's front reaches the actor's rear, is braked for as the front vehicle is (the
//!   shield's front rule, from its distance and speed along the ego's heading): a car the
//!   ego moves in behind, a walker or a parked car reaching into its lane; behind one
//!   standing still it stops [`PASS_ROOM_M`] farther back, with room to steer round it. An
//!   actor the ego is already alongside (its box begins behind the ego's front) is in the
//!   path only where the path, over the part of its box still ahead, comes within the
//!   margin of the box itself ([`in_path`]): braking cannot clear what is beside the ego.
//!   The front vehicle along the route stops counting once the ego's path clears it (the
//!   ego steering round it), which keeps a stop behind an obstacle from blocking the pass
//!   after it.
//! - **the pass** (steer): where the commanded path would take the ego nearer an actor
//!   standing still less than [`PASS_HOLD_M`] ahead in it than holding its offset would
//!   (the route's pursuit turning it back towards the obstacle it is steering round), the
//!   hold steer replaces the commanded one: the ego keeps its offset, or widens it, until
//!   the obstacle is behind, as synth's drivers keep their lateral target in the next lane
//!   while they pass. Stopped behind such an actor, with the commanded path moving out but
//!   still into it (the learned correction cannot steer out sharply enough) or in a pass,
//!   the ego takes the least turn beyond that steer, away from the actor, whose path clears
//!   every actor standing still ([`clearing_steer`]), if the gap check lets it.
//!
//! Each actor's box is its slot's length and width (a slot without a width takes
//! [`surroundings::width_or_guess_m`]); headings are not in the slots: the box is turned
//! along the actor's velocity, or along the road (the direction of the hold points) when it
//! stands still: a parked car beside an ego swung out to pass it reaches that much nearer
//! across.

use super::data::N_STATE;
use super::residual::Pursuit;
use super::surroundings::{self, SECTORS, SLOT_FIELDS};
use crate::ego_state::STATE;
use crate::kinematics::VehicleParams;
use crate::sim::obb::Obb;

/// The commanded path must end this far (m) to a side of the held one to count as a move
/// into the lane there.
pub const MOVE_M: f64 = 0.5;
/// The pursuit's look-ahead over which the commanded path departs from the held one (m):
/// the route target points' spacing.
pub const LOOKAHEAD_M: f64 = crate::sim::world::TARGET_SPACING_M;
/// The lane the ego moves into spans this far across from the held path, beyond the
/// first [`MOVE_M`] (m): a lane width and a half car width.
pub const LANE_SPAN_M: f64 = 3.5 + 1.5;
/// The least room between bumpers to a vehicle ahead in the lane moved into (m).
pub const MIN_GAP_M: f64 = 2.0;
/// Clearance beyond the two half widths within which an actor is in the ego's path (m).
pub const CORRIDOR_MARGIN_M: f64 = 0.3;
/// Behind an actor that stands still (below 0.5 m/s) in its path the ego stops this much
/// farther back than behind a moving one (m): room to steer round it once the next lane
/// is free (from the shield's 7 m centre to centre, no pursuit of the next lane clears a
/// car's corner; from 12 m the pursuit of a point 10 m ahead in it does).
pub const PASS_ROOM_M: f64 = 5.0;
/// An actor slower than this (m/s) stands still.
pub const STANDING_MPS: f64 = 0.5;
/// The pass rule looks this far ahead (m, to the actor's centre): nearer than this an
/// obstacle passed is not turned back towards.
pub const PASS_HOLD_M: f64 = 20.0;

/// One present slot of the surroundings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seen {
    /// Its box in the ego's frame (m; x ahead, y to the right; heading positive to the
    /// right).
    pub body: Obb,
    /// Its velocity relative to the ego, along the ego's heading and across it (m/s, to the
    /// right).
    pub rel_forward_mps: f64,
    pub rel_right_mps: f64,
}

impl Seen {
    /// An actor at `at` in the ego's frame (m), moving at `rel_vel` relative to the ego
    /// (forward, right; m/s), its box `size_m` (length, width) turned by `yaw_rad` in the
    /// ego's frame.
    pub fn boxed(at: [f64; 2], rel_vel: [f64; 2], size_m: [f64; 2], yaw_rad: f64) -> Self {
        let body = Obb { center: at, yaw_rad, half: [size_m[0] / 2.0, size_m[1] / 2.0] };
        Seen { body, rel_forward_mps: rel_vel[0], rel_right_mps: rel_vel[1] }
    }

    /// Its centre ahead of the ego's centre and to its right (m).
    pub fn x_m(&self) -> f64 {
        self.body.center[0]
    }
    pub fn y_m(&self) -> f64 {
        self.body.center[1]
    }

    /// Half its box's extent along the ego's heading and across it (m): the bounds of the
    /// box turned by its heading.
    pub fn half_along_m(&self) -> f64 {
        self.body.half_extent()[0]
    }
    pub fn half_across_m(&self) -> f64 {
        self.body.half_extent()[1]
    }

    /// Across which span (m, to the right: least, greatest) its box reaches at `x` m ahead of
    /// the ego's centre; None where the box does not reach that far ahead or back.
    pub fn span_at(&self, x: f64) -> Option<(f64, f64)> {
        self.body.span_across_at(x)
    }

    /// Where its box begins along the ego's heading (m, at least 0).
    pub fn rear_m(&self) -> f64 {
        (self.x_m() - self.half_along_m()).max(0.0)
    }

    /// Whether it stands still ([`STANDING_MPS`]) beside an ego at speed `v`.
    pub fn stands(&self, v: f64) -> bool {
        (v + self.rel_forward_mps).abs() < STANDING_MPS
    }

    /// Whether it stands still ahead of the ego, less than [`PASS_HOLD_M`] away: an obstacle
    /// a pass goes round.
    pub fn stands_ahead(&self, v: f64) -> bool {
        self.stands(v) && self.x_m() > 0.0 && self.x_m() < PASS_HOLD_M
    }
}

/// The present slots of raw state `st`, their boxes turned by their heading in the ego's
/// frame: along their velocity when they move (above 1 m/s), else along the road
/// (`road_yaw_rad`, from the hold points).
pub fn seen(st: &[f64; N_STATE], road_yaw_rad: f64) -> Vec<Seen> {
    let slots: usize = SECTORS.iter().map(|s| s.1).sum();
    let w = SLOT_FIELDS.len();
    let v = if st[0].is_finite() { st[0] } else { 0.0 };
    let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
    (0..slots)
        .map(|k| &st[STATE.len() + k * w..STATE.len() + (k + 1) * w])
        .filter(|f| f[0] > 0.5 && f[1].is_finite() && f[2].is_finite())
        .map(|f| {
            let (rel_forward_mps, rel_right_mps) = (finite(f[3]), finite(f[4]));
            let length_m = if f[5].is_finite() && f[5] > 0.0 { f[5] } else { 4.8 };
            let width_m = surroundings::width_or_guess_m(f[6], length_m);
            let vel = [v + rel_forward_mps, rel_right_mps];
            let yaw = if vel[0].hypot(vel[1]) > 1.0 { vel[1].atan2(vel[0]) } else { road_yaw_rad };
            Seen::boxed([f[1], f[2]], [rel_forward_mps, rel_right_mps], [length_m, width_m], yaw)
        })
        .collect()
}

const _: () = assert!(surroundings::SLOT_FIELDS.len() == 9);

/// The held and commanded paths of one decision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Paths {
    /// Curvatures (1/m, positive to the right) of the hold steer and the commanded one.
    pub hold_k: f64,
    pub command_k: f64,
}

impl Paths {
    pub fn new(vehicle: &VehicleParams, hold_steer: f64, command_steer: f64) -> Self {
        let k = |s: f64| if s.is_finite() { vehicle.curvature(s) } else { 0.0 };
        Paths { hold_k: k(hold_steer), command_k: k(command_steer) }
    }

    /// Across from the ego at `x` m ahead on the held path (m, to the right).
    pub fn hold_y(&self, x: f64) -> f64 {
        self.hold_k * x * x / 2.0
    }

    /// Across from the ego at `x` m ahead on the commanded path.
    pub fn command_y(&self, x: f64) -> f64 {
        let l = x.clamp(0.0, LOOKAHEAD_M);
        self.hold_y(x) + (self.command_k - self.hold_k) * l * l / 2.0
    }

    /// The commanded path's heading at `x` m ahead (rad, positive to the right): the slope of
    /// [`Self::command_y`].
    pub fn command_heading(&self, x: f64) -> f64 {
        let l = x.clamp(0.0, LOOKAHEAD_M);
        (self.hold_k * x + (self.command_k - self.hold_k) * l).atan()
    }

    /// The side the commanded path moves to (1 right, −1 left), None when it stays in the lane.
    pub fn side(&self) -> Option<f64> {
        let shift = (self.command_k - self.hold_k) * LOOKAHEAD_M * LOOKAHEAD_M / 2.0;
        (shift.abs() > MOVE_M).then_some(shift.signum())
    }
}

/// The gap rule's times (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GapTimes {
    /// Before a vehicle behind closes in; half of it per m/s of closing speed ahead.
    pub gap_s: f64,
    /// Before an oncoming vehicle arrives.
    pub oncoming_s: f64,
}

/// How the ego will drive along the commanded path into the lane it moves into: from its
/// speed, accelerating at `accel_mps2` (the speed controller's comfort acceleration) up to
/// `cap_mps` (the safety layer's bound along that path: behind obstacles beside it the ego
/// creeps, and a creeping ego stays in the next lane's way for long).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Launch {
    pub accel_mps2: f64,
    pub cap_mps: f64,
}

impl Launch {
    /// A launch with no bound on the speed.
    pub fn free(accel_mps2: f64) -> Self {
        Launch { accel_mps2, cap_mps: f64::INFINITY }
    }

    /// The time (s) the ego at speed `v` takes to drive `x_m` along its path, and its speed
    /// then (m/s): up to the cap at the acceleration, then at the cap (from at most the cap,
    /// where it drives faster now). Infinite where the cap holds it standing.
    pub fn reach(&self, v: f64, x_m: f64) -> (f64, f64) {
        let cap = if self.cap_mps.is_nan() { f64::INFINITY } else { self.cap_mps.max(0.0) };
        let v0 = v.max(0.0).min(cap);
        if x_m <= 0.0 {
            return (0.0, v0);
        }
        if cap < STANDING_MPS {
            return (f64::INFINITY, cap);
        }
        let a = self.accel_mps2.max(1e-6);
        let (t_cap, x_cap) = ((cap - v0) / a, (cap * cap - v0 * v0) / (2.0 * a));
        if x_m <= x_cap {
            let t = ((v0 * v0 + 2.0 * a * x_m).sqrt() - v0) / a;
            (t, v0 + a * t)
        } else {
            (t_cap + (x_m - x_cap) / cap, cap)
        }
    }
}

/// Where the ego's box reaches the line of an actor `across` m to the side of the held path
/// (half `half_across_m` wide) on the commanded path of `paths` (m along it): where that
/// path comes within the two half widths and [`CORRIDOR_MARGIN_M`] of it; 0 where it is
/// already that near, the look-ahead where the path ends short of it (the next decisions
/// carry the move on).
pub fn entry_m(paths: &Paths, across: f64, half_across_m: f64, vehicle: &VehicleParams) -> f64 {
    let need = across - half_across_m - vehicle.half_width_m - CORRIDOR_MARGIN_M;
    let dk = (paths.command_k - paths.hold_k).abs();
    if need <= 0.0 {
        0.0
    } else if need >= dk * LOOKAHEAD_M * LOOKAHEAD_M / 2.0 {
        LOOKAHEAD_M
    } else {
        (2.0 * need / dk).sqrt()
    }
}

/// Whether actor `a` leaves the ego (speed `v`, `vehicle`) a gap in the lane it moves into,
/// the ego's box reaching the actor's line `entry` = (s from now, m driven, speed then;
/// (0, 0, v): now). Behind, the room and the time before it closes in are those left then,
/// the actor driving on at its speed (it has not seen the ego yet); an ego that will stand
/// there leaves no gap to any vehicle coming from behind.
pub fn leaves_gap(a: &Seen, v: f64, vehicle: &VehicleParams, t: GapTimes, entry: (f64, f64, f64)) -> bool {
    let va = v + a.rel_forward_mps;
    let bumpers = a.x_m().abs() - a.half_along_m() - vehicle.half_length_m;
    if a.x_m() > 0.0 {
        if va < -0.5 {
            return a.x_m() / (v + va.abs()).max(0.1) > t.oncoming_s;
        }
        bumpers > MIN_GAP_M + (v - va).max(0.0) * t.gap_s / 2.0
    } else {
        if va < -0.5 {
            return true;
        }
        let (t_in, x_in, u) = entry;
        if !t_in.is_finite() {
            return va < STANDING_MPS && bumpers > 4.0;
        }
        let room = bumpers - va.max(0.0) * t_in + x_in;
        let closing = va - u;
        room > (0.8 * va).max(4.0) && (closing <= 0.0 || room / closing > t.gap_s)
    }
}

/// Across from the ego (m, to the right) at `x` m along its heading, the line of the lane it
/// holds ([`Pursuit`]'s hold steer, road direction and hold point):
/// - ahead, up to the hold point, the held path ([`Paths::hold_y`]);
/// - beyond it, the road's direction from there: the hold steer's arc is the steer back to
///   the lane, not the lane; run on to 40 m, an arc that corrects 0.4 m at 8 m bends 10 m
///   away from the road, and an oncoming car in the next lane falls outside the lane span;
/// - behind, the road's direction through the ego: an ego standing angled into the next
///   lane has that lane's traffic behind it coming along the road, not along its own
///   heading, and a parabola run backwards would bend the wrong way.
///
/// Where the road's direction is not finite the held path runs on ahead and the ego's
/// heading stands in behind; where the hold point's distance is not (unknown), the held path
/// runs on.
pub fn lane_y(paths: &Paths, lane: &Pursuit, x: f64) -> f64 {
    let slope = if lane.road_yaw_rad.is_finite() { Some(lane.road_yaw_rad.tan()) } else { None };
    match slope {
        Some(k) if x < 0.0 => x * k,
        Some(k) if lane.hold_m.is_finite() && lane.hold_m > 0.0 && x > lane.hold_m => paths.hold_y(lane.hold_m) + (x - lane.hold_m) * k,
        _ if x < 0.0 => 0.0,
        _ => paths.hold_y(x),
    }
}

/// The gap check among the actors `seen` at speed `v`: the steer to drive, the commanded one
/// or, where an actor in the lane it moves into leaves no gap (the ego driving into it as
/// `launch` says), the hold steer (`lane.hold`). Which lane an actor is in is measured
/// across from the held lane's line ([`lane_y`]).
pub fn gate(seen: &[Seen], v: f64, vehicle: &VehicleParams, lane: &Pursuit, command_steer: f64, t: GapTimes, launch: Launch) -> f64 {
    let hold_steer = lane.hold;
    let paths = Paths::new(vehicle, hold_steer, command_steer);
    let Some(side) = paths.side() else { return command_steer };
    let v = if v.is_finite() { v.max(0.0) } else { 0.0 };
    let blocked = seen.iter().any(|a| {
        let across = side * (a.y_m() - lane_y(&paths, lane, a.x_m()));
        across > MOVE_M && across <= LANE_SPAN_M && {
            let x_in = entry_m(&paths, across, a.half_across_m(), vehicle);
            let (t_in, u) = launch.reach(v, x_in);
            !leaves_gap(a, v, vehicle, t, (t_in, x_in, u))
        }
    });
    if blocked && hold_steer.is_finite() {
        hold_steer
    } else {
        command_steer
    }
}

/// Steps (m) along the part of an actor alongside that lies ahead of the ego's front, where
/// [`in_path`] checks the path's clearance.
pub const SWEEP_STEP_M: f64 = 0.1;

/// Whether actor `a` ahead (its centre) is in the path of `paths`' commanded steer:
/// - an actor whose box begins beyond the ego's front: the path where the ego's front
///   reaches the actor's rear passes it nearer than the two half widths and
///   [`CORRIDOR_MARGIN_M`] (the ego's corner clears the actor there, or not at all);
/// - an actor alongside (its box begins behind the ego's front: braking does not clear it,
///   the ego is beside it already): the path, over the part of the box still ahead of the
///   ego's front, passes its box (turned by its heading, [`Seen::span_at`]) nearer than the
///   ego's half width and the margin; a box that ends before the ego's front is behind it.
///   An ego standing angled beside a crashed car whose corner is near its side drives on
///   along a path that keeps clear of the car's side; a path turning into it is still
///   braked for.
pub fn in_path(a: &Seen, paths: &Paths, vehicle: &VehicleParams) -> bool {
    let front = vehicle.half_length_m;
    if a.x_m() <= 0.0 {
        return false;
    }
    if a.x_m() - a.half_along_m() >= front {
        return reaches_at_rear(a, paths, vehicle, CORRIDOR_MARGIN_M);
    }
    let far = a.x_m() + a.half_along_m();
    if far <= front {
        return false;
    }
    let steps = ((far - front) / SWEEP_STEP_M).ceil() as usize;
    (0..=steps).map(|k| (front + k as f64 * SWEEP_STEP_M).min(far)).any(|x| {
        a.span_at(x).is_some_and(|(lo, hi)| {
            let y = paths.command_y(x);
            // How far the path passes outside the span (0 inside it).
            (lo - y).max(y - hi).max(0.0) < vehicle.half_width_m + CORRIDOR_MARGIN_M
        })
    })
}

/// Whether actor `a` ahead (its centre) reaches the path of `paths` where the ego's front
/// reaches the actor's rear, by its box's bound across and clearance `margin_m` beyond the
/// two half widths: [`in_path`]'s rule for an actor ahead of the ego's front, and
/// [`clearing_steer`]'s for every actor, alongside or not (a sharp turn from a standstill
/// beside an actor is beyond what the paths' parabola models).
fn reaches_at_rear(a: &Seen, paths: &Paths, vehicle: &VehicleParams, margin_m: f64) -> bool {
    a.x_m() > 0.0 && (a.y_m() - paths.command_y(a.rear_m())).abs() < vehicle.half_width_m + a.half_across_m() + margin_m
}

/// Whether the commanded path of `paths` (at ego speed `v`) turns back towards an actor
/// standing still ahead in it, less than [`PASS_HOLD_M`] away: where the ego's front
/// reaches the actor's rear, the commanded path passes it nearer than the held one.
pub fn turns_back(seen: &[Seen], v: f64, paths: &Paths, vehicle: &VehicleParams) -> bool {
    seen.iter().any(|a| {
        let rear = a.rear_m();
        a.stands_ahead(v) && in_path(a, paths, vehicle) && (a.y_m() - paths.command_y(rear)).abs() < (a.y_m() - paths.hold_y(rear)).abs()
    })
}

/// Steps of the search for a steer that clears the actors standing still in the path.
pub const CLEAR_STEP: f64 = 0.05;
/// The clearance beyond the two half widths that steer must leave (m): wider than the
/// corridor's, as a sharp turn from a standstill swings the ego's body wider than the
/// paths' model and the boxes' headings are the road's, not their own.
pub const CLEAR_MARGIN_M: f64 = 1.0;

/// Where the commanded path moves out of the lane away from the nearest actor standing
/// still ahead in it (the policy steering round it, too gently to clear it), or the ego is
/// in a pass (`passing`: [`turns_back`] held its offset), the steer nearest `command_steer`
/// that turns further away from that actor and whose path (beside the held one,
/// `hold_steer`) clears every actor standing still ahead less than [`PASS_HOLD_M`] away by
/// [`CLEAR_MARGIN_M`], each taken at its rear by its box's bound across, alongside or not
/// ([`reaches_at_rear`]: no sharp turn launches beside a car whose nose is at the ego's
/// front);
/// None when none does, when nothing stands in the path, or when the command holds the lane
/// outside a pass (a queue at a light is not steered round).
pub fn clearing_steer(seen: &[Seen], v: f64, vehicle: &VehicleParams, hold_steer: f64, command_steer: f64, passing: bool) -> Option<f64> {
    let standing: Vec<&Seen> = seen.iter().filter(|a| a.stands_ahead(v)).collect();
    let blocks = |s: f64, margin_m: f64| {
        let p = Paths::new(vehicle, hold_steer, s);
        standing.iter().copied().filter(move |a| reaches_at_rear(a, &p, vehicle, margin_m))
    };
    let nearest = blocks(command_steer, CORRIDOR_MARGIN_M).min_by(|a, b| a.x_m().total_cmp(&b.x_m()))?;
    let p = Paths::new(vehicle, hold_steer, command_steer);
    // Away from it: the side the commanded path passes it on (left where dead ahead).
    let away = if p.command_y(nearest.rear_m()) > nearest.y_m() { 1.0 } else { -1.0 };
    if !passing && p.side() != Some(away) {
        return None;
    }
    let steps = (2.0 / CLEAR_STEP).ceil() as usize;
    (1..=steps)
        .map(|k| command_steer + away * k as f64 * CLEAR_STEP)
        .take_while(|s| s.abs() <= 1.0 + 1e-9)
        .find(|&s| blocks(s, CLEAR_MARGIN_M).next().is_none())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::surroundings::{width_of_length_m, ActorView};
    use crate::record::ActorKind;

    /// A state at speed `v` heading +x among `cars` (position, world velocity).
    fn state_among(v: f64, cars: &[([f64; 2], [f64; 2])]) -> [f64; N_STATE] {
        let views: Vec<ActorView> = cars.iter().map(|&(rel, vel)| ActorView::of_length(ActorKind::Vehicle, rel, vel, 4.8)).collect();
        let mut st = [0.0; N_STATE];
        st[0] = v;
        st[STATE.len()..].copy_from_slice(&surroundings::row(v, 0.0, &views, None, None));
        st
    }

    fn left_move(vp: &VehicleParams) -> f64 {
        // Pursuit towards a point 10 m ahead and a lane to the left.
        crate::policy::residual::pursuit_steer(vp, [10.0, -3.5], [20.0, -3.5])
    }

    const T: GapTimes = GapTimes { gap_s: 2.0, oncoming_s: 6.0 };

    /// The lane held by `hold`, the road at `road_yaw` in the ego's frame, no hold point known.
    fn held(hold: f64, road_yaw: f64) -> Pursuit {
        Pursuit { hold, road_yaw_rad: road_yaw, ..Pursuit::along(0.0) }
    }

    #[test]
    fn a_move_into_a_lane_waits_for_its_gap() {
        let vp = VehicleParams::default();
        let go = left_move(&vp);
        assert_eq!(Paths::new(&vp, 0.0, go).side(), Some(-1.0));
        assert_eq!(Paths::new(&vp, 0.0, 0.02).side(), None, "a small correction is no lane change");
        // An empty lane, or traffic only on the other side or two lanes over: go.
        let gate_in = |st: &[f64; N_STATE], hold: f64| gate(&seen(st, 0.0), st[0], &vp, &held(hold, 0.0), go, T, Launch::free(2.0));
        assert_eq!(gate_in(&state_among(8.0, &[]), 0.0), go);
        assert_eq!(gate_in(&state_among(8.0, &[([0.0, 3.5], [8.0, 0.0])]), 0.0), go);
        assert_eq!(gate_in(&state_among(8.0, &[([2.0, -7.5], [8.0, 0.0])]), 0.0), go);
        // A car beside it in that lane, one closing from 8 m behind, an oncoming one 40 m
        // ahead at 9 m/s (2.4 s away): hold the lane.
        for car in [([0.0, -3.5], [8.0, 0.0]), ([-8.0, -3.5], [11.0, 0.0]), ([40.0, -3.5], [-9.0, 0.0])] {
            assert_eq!(gate_in(&state_among(8.0, &[car]), 0.001), 0.001, "{car:?}");
        }
        // Far enough: a car 30 m behind closing at 3 m/s (7.6 s), a slower one 20 m ahead,
        // an oncoming car that has passed.
        for car in [([-30.0, -3.5], [11.0, 0.0]), ([20.0, -3.5], [6.0, 0.0]), ([-10.0, -3.5], [-9.0, 0.0])] {
            assert_eq!(gate_in(&state_among(8.0, &[car]), 0.0), go, "{car:?}");
        }
        // A walker or a prop there counts as a parked car does: room ahead, or passed.
        let walker = ActorView::of_length(ActorKind::Walker, [6.0, -3.5], [0.0, 0.0], 0.6);
        let mut st = state_among(8.0, &[]);
        st[STATE.len()..].copy_from_slice(&surroundings::row(8.0, 0.0, &[walker], None, None));
        assert_eq!(gate_in(&st, 0.0), 0.0);
        let prop = ActorView::of_length(ActorKind::Static, [-8.0, -3.5], [0.0, 0.0], 0.6);
        st[STATE.len()..].copy_from_slice(&surroundings::row(8.0, 0.0, &[prop], None, None));
        assert_eq!(gate_in(&st, 0.0), go);
    }

    #[test]
    fn the_lane_behind_an_ego_angled_into_it_runs_along_the_road() {
        // R03 (D08, DMW aggressive): the ego moving out round the cones at 1.8 m/s, turned 20°
        // left of the road, the next lane's sedan 12.8 m behind along the road at 8.8 m/s.
        // Along the ego's heading that sedan is 7.7 m to the left, beyond the lane moved into;
        // along the road it is in it, and it leaves no gap: the lane is held. A car two lanes
        // over is no matter either way.
        let vp = VehicleParams::default();
        let road = 20f64.to_radians();
        let (u, left) = ([road.cos(), road.sin()], [road.sin(), -road.cos()]);
        let at = |back: f64, over: f64| [-back * u[0] + over * left[0], -back * u[1] + over * left[1]];
        let hold = crate::policy::residual::pursuit_steer(&vp, [10.0 * u[0], 10.0 * u[1]], [20.0 * u[0], 20.0 * u[1]]);
        let go = left_move(&vp);
        let gate_at = |car: [f64; 2], road_yaw: f64| {
            let st = state_among(1.8, &[(car, [8.8 * u[0], 8.8 * u[1]])]);
            gate(&seen(&st, road_yaw), 1.8, &vp, &held(hold, road_yaw), go, T, Launch::free(2.0))
        };
        let sedan = at(12.8, 3.5);
        assert!(sedan[1] < -(MOVE_M + LANE_SPAN_M), "along the heading it is beyond the lane: {sedan:?}");
        assert_eq!(gate_at(sedan, 0.0), go, "the heading's line lets the ego in");
        assert_eq!(gate_at(sedan, road), hold);
        assert_eq!(gate_at(at(12.8, 7.0), road), go);
        assert_eq!(gate_at(at(60.0, 3.5), road), go, "far behind, a gap");
        // Ahead of the ego, with no hold point known, the held path is the line, whatever the
        // road's direction.
        let p = Paths::new(&vp, hold, go);
        assert_eq!(lane_y(&p, &held(hold, road), 6.0), p.hold_y(6.0));
        assert_eq!(lane_y(&p, &held(hold, road), 40.0), p.hold_y(40.0));
        assert!((lane_y(&p, &held(hold, road), -10.0) + 10.0 * road.tan()).abs() < 1e-12);
    }

    #[test]
    fn beyond_the_hold_point_the_lane_held_runs_along_the_road() {
        // R05 (VehicleOpensDoorTwoWays, seed 11, D19, DMW): the ego, on its lane's line and
        // turned 3 degrees towards the oncoming lane, steers on left round the walker; the
        // oncoming car (3.8 m left of the lane's line) is 44 m ahead, 1.1 m to the left of
        // the ego's heading. The hold arc (0.44 m right at 8.3 m) run on to 44 m puts it
        // 13.4 m across, beyond the lane span, and the ego drove into its lane; along the
        // road from the hold point it is 3.4 m across, in the lane moved into, 2.9 s away.
        let vp = VehicleParams::default();
        // The observation's own pursuit of those hold points; `before` is the same without
        // the hold point's distance (the arc run on to any x, as before this rule).
        let lane = |hp: [f64; 2], hn: [f64; 2]| {
            let o: crate::policy::observation::PolicyObservation = serde_json::from_value(serde_json::json!({
                "speed_mps": 6.2, "target_point": hp, "target_point_next": hn, "hold_point": hp, "hold_point_next": hn,
            }))
            .unwrap();
            let now = o.pursuit(&vp);
            assert_eq!(now.hold_m, hp[0], "the hold point pursued is the first");
            (now, Pursuit { hold_m: f64::NAN, ..now })
        };
        let (v, go) = (6.2, -0.03);
        let st = state_among(v, &[([44.0, -1.1], [-8.8, 0.0])]);
        let (now, before) = lane([8.3, 0.44], [18.29, 0.97]);
        assert_eq!(Paths::new(&vp, now.hold, go).side(), Some(-1.0), "a move left");
        assert_eq!(gate(&seen(&st, now.road_yaw_rad), v, &vp, &before, go, T, Launch::free(2.0)), go, "the arc let it in");
        assert_eq!(gate(&seen(&st, now.road_yaw_rad), v, &vp, &now, go, T, Launch::free(2.0)), now.hold);
        // A step after it came into sight, the ego turned 1 degree to the left: the same car
        // 47 m ahead, 2.5 m to the left. The arc (0.19 m right at 9.6 m) puts it 7.1 m
        // across, the road's line 3.4 m.
        let st = state_among(6.2, &[([47.0, -2.5], [-8.8, 0.0])]);
        let (now, before) = lane([9.56, 0.19], [19.56, 0.39]);
        assert_eq!(gate(&seen(&st, now.road_yaw_rad), 6.2, &vp, &before, -0.062, T, Launch::free(2.0)), -0.062);
        assert_eq!(gate(&seen(&st, now.road_yaw_rad), 6.2, &vp, &now, -0.062, T, Launch::free(2.0)), now.hold);
        // Once it has passed (behind the ego) the move goes ahead; the lane's line is
        // continuous at the hold point and runs at the road's slope beyond it.
        let passed = state_among(6.4, &[([-8.0, -4.0], [-8.8, 0.0])]);
        assert_eq!(gate(&seen(&passed, now.road_yaw_rad), 6.4, &vp, &now, -0.07, T, Launch::free(2.0)), -0.07);
        let p = Paths::new(&vp, now.hold, -0.07);
        let at = |x: f64| lane_y(&p, &now, x);
        assert!((at(now.hold_m + 1e-9) - p.hold_y(now.hold_m)).abs() < 1e-6);
        assert!((at(40.0) - at(30.0) - 10.0 * now.road_yaw_rad.tan()).abs() < 1e-9);
        assert_eq!(at(5.0), p.hold_y(5.0));
    }

    #[test]
    fn a_short_wide_sign_beside_the_path_is_in_it_by_its_own_width() {
        // A traffic-warning sign (1.1 m long, 1.8 m wide) standing 10 m ahead, 1.9 m to the
        // left of a straight path: its edge reaches 1.0 m across, inside the ego's half width
        // and the corridor's margin. The width two fifths of its length stand for (0.7 m)
        // would leave it 0.5 m clear: what the slot's width is there for.
        let vp = VehicleParams::default();
        let sign = ActorView::of_length(ActorKind::Static, [10.0, -1.9], [0.0, 0.0], 1.1);
        let seen_as = |view: ActorView| {
            let mut st = state_among(5.0, &[]);
            st[STATE.len()..].copy_from_slice(&surroundings::row(5.0, 0.0, &[view], None, None));
            seen(&st, 0.0)[0]
        };
        let straight = Paths::new(&vp, 0.0, 0.0);
        let wide = seen_as(sign.with_width(Some(1.8)));
        assert!((wide.half_across_m() - 0.9).abs() < 1e-12 && (wide.half_along_m() - 0.55).abs() < 1e-12, "{wide:?}");
        assert!(in_path(&wide, &straight, &vp));
        let guessed = seen_as(sign);
        assert!((guessed.half_across_m() - width_of_length_m(1.1) / 2.0).abs() < 1e-12);
        assert!(!in_path(&guessed, &straight, &vp));
        // Unknown widths (NaN, 0) fall back to the guess.
        assert_eq!(seen_as(sign.with_width(Some(f64::NAN))), guessed);
        assert_eq!(seen_as(sign.with_width(Some(0.0))), guessed);
    }

    #[test]
    fn a_launch_reaches_its_distance_at_its_acceleration_up_to_its_cap() {
        let free = Launch::free(2.0);
        assert_eq!(free.reach(3.0, 0.0), (0.0, 3.0));
        for (v, x) in [(0.0, 8.0), (0.9, 6.0), (8.0, 20.0)] {
            let (t, u) = free.reach(v, x);
            assert!((v * t + t * t - x).abs() < 1e-9 && (u - v - 2.0 * t).abs() < 1e-9, "{v} {x}: {t} {u}");
        }
        // Capped at 1.2 m/s from 0.9 m/s: 0.15 s to the cap (0.1575 m), then at the cap.
        let capped = Launch { accel_mps2: 2.0, cap_mps: 1.2 };
        let (t, u) = capped.reach(0.9, 6.0);
        assert!((t - (0.15 + (6.0 - 0.1575) / 1.2)).abs() < 1e-9 && u == 1.2, "{t} {u}");
        // Faster than the cap now: at the cap from the start; a cap that holds it standing:
        // never there.
        assert_eq!(capped.reach(8.0, 6.0), (5.0, 1.2));
        assert_eq!(Launch { accel_mps2: 2.0, cap_mps: 0.2 }.reach(0.0, 6.0).0, f64::INFINITY);
        // The distance grows with the offset to be covered, the look-ahead where the path ends
        // short of it; 0 once the ego is that near.
        let vp = VehicleParams::default();
        let p = Paths::new(&vp, 0.0, left_move(&vp));
        let (near, far) = (entry_m(&p, 3.0, 0.96, &vp), entry_m(&p, 3.5, 0.96, &vp));
        assert!(0.0 < near && near < far && far < LOOKAHEAD_M, "{near} {far}");
        assert_eq!(entry_m(&p, 2.0, 0.96, &vp), 0.0);
        assert_eq!(entry_m(&p, 9.0, 0.96, &vp), LOOKAHEAD_M);
    }

    #[test]
    fn a_creeping_move_out_waits_for_the_car_that_would_close_in_while_it_creeps() {
        // R03 traced (DMW, aggressive): the ego moves out round the cones at 0.9 m/s, the
        // next lane's sedan 36 m behind at 8.8 m/s. Launching at 2 m/s², its box is in that
        // lane 2.1 s later and the sedan still 19 m behind: go. Held to 1.2 m/s by the
        // cones beside its path, it gets there 5 s later, when the sedan has passed its
        // place: hold the lane (the gap check of now, 3.9 s before it closes in, let it go).
        let vp = VehicleParams::default();
        let go = left_move(&vp);
        let behind = |x: f64, speed: f64| state_among(0.9, &[([x, -3.5], [speed, 0.0])]);
        let crawl = Launch { accel_mps2: 2.0, cap_mps: 1.2 };
        let gate_in = |st: &[f64; N_STATE], l: Launch| gate(&seen(st, 0.0), 0.9, &vp, &held(0.0, 0.0), go, T, l);
        let sedan = behind(-36.0, 8.8);
        assert_eq!(gate_in(&sedan, Launch::free(2.0)), go);
        assert_eq!(gate_in(&sedan, crawl), 0.0);
        assert!(leaves_gap(&seen(&sedan, 0.0)[0], 0.9, &vp, T, (0.0, 0.0, 0.9)));
        // Creeping, a free lane, or the sedan where the 50 m the ego sees behind ends: go.
        assert_eq!(gate_in(&state_among(0.9, &[]), crawl), go);
        assert_eq!(gate_in(&behind(-50.0, 8.8), Launch { accel_mps2: 2.0, cap_mps: 2.0 }), go);
        // Held standing by the bound along that path: no move into a lane with a vehicle
        // coming, a parked one behind is no matter.
        let stands = Launch { accel_mps2: 2.0, cap_mps: 0.0 };
        assert_eq!(gate_in(&behind(-40.0, 3.0), stands), 0.0);
        assert_eq!(gate_in(&behind(-12.0, 0.0), stands), go);
    }

    #[test]
    fn the_path_bends_with_the_road_and_the_corridor_follows_it() {
        let vp = VehicleParams::default();
        // Holding a right bend of radius 100 m: a car 30 m ahead 4.5 m right is in the lane
        // (the bend puts it there), one 30 m ahead on the straight line is not.
        let hold = vp.steer_for_curvature(0.01);
        let p = Paths::new(&vp, hold, hold);
        let car = |x, y| Seen::boxed([x, y], [0.0, 0.0], [4.8, width_of_length_m(4.8)], 0.0);
        assert!((p.hold_y(30.0) - 4.5).abs() < 1e-9);
        assert!(in_path(&car(30.0, 4.5), &p, &vp) && !in_path(&car(30.0, 0.0), &p, &vp));
        // Steering a lane to the left: the stopped car 12 m ahead in the ego's lane is passed,
        // a car in the lane moved into is in the path, one behind never is.
        let go = left_move(&vp);
        let p = Paths::new(&vp, 0.0, go);
        assert!(!in_path(&car(12.0, 0.2), &p, &vp));
        assert!(in_path(&car(25.0, p.command_y(25.0) + 0.5), &p, &vp));
        assert!(!in_path(&car(-6.0, 0.0), &p, &vp));
    }

    #[test]
    fn a_box_s_span_across_follows_its_heading() {
        // Straight: the box's width wherever it reaches, nothing beyond its ends.
        let car = Seen::boxed([10.0, 2.0], [0.0, 0.0], [4.8, 2.0], 0.0);
        assert_eq!(car.span_at(9.0), Some((1.0, 3.0)));
        assert_eq!(car.span_at(12.5), None);
        assert_eq!(car.span_at(7.5), None);
        // Turned 25°: over the x it reaches (its bound along), the spans' extremes are its
        // bound across; at each x the span lies within it.
        let turned = Seen::boxed([10.0, 2.0], [0.0, 0.0], [4.8, 2.0], 25f64.to_radians());
        let xs: Vec<f64> = (-400..=400).map(|k| 10.0 + f64::from(k) * 0.01).collect();
        let spans: Vec<(f64, (f64, f64))> = xs.iter().filter_map(|&x| turned.span_at(x).map(|s| (x, s))).collect();
        let (first, last) = (spans[0].0, spans[spans.len() - 1].0);
        assert!((first - (10.0 - turned.half_along_m())).abs() < 0.011 && (last - (10.0 + turned.half_along_m())).abs() < 0.011, "{first} {last}");
        let lo = spans.iter().map(|s| s.1 .0).fold(f64::INFINITY, f64::min);
        let hi = spans.iter().map(|s| s.1 .1).fold(f64::NEG_INFINITY, f64::max);
        assert!((lo - (2.0 - turned.half_across_m())).abs() < 0.01 && (hi - (2.0 + turned.half_across_m())).abs() < 0.01, "{lo} {hi}");
        // Its near side rises to the right along x: nearest across at its rear.
        assert!(turned.span_at(9.0).unwrap().0 < turned.span_at(11.0).unwrap().0);
    }

    #[test]
    fn an_actor_alongside_is_in_the_path_only_where_the_path_turns_into_it() {
        let vp = VehicleParams::default();
        // Seed 11's R01: the ego standing 25° left of the road, beside a crashed car (4.8 m
        // by 2.0 m, along the road) whose centre is 1.6 m ahead and 3.1 m to the right. Its
        // bound across (turned along the road) comes within 0.13 m of the ego's side, inside
        // the corridor's margin: as a box ahead it would be braked for, and braking cannot
        // clear it. The car's side runs away from the ego along x: straight on, the path
        // keeps 1.3 m from it beyond the ego's front.
        let crash = Seen::boxed([1.6, 3.1], [0.0, 0.0], [4.8, 2.0], 25f64.to_radians());
        assert!(crash.x_m() - crash.half_along_m() < vp.half_length_m, "alongside");
        assert!(3.1 - crash.half_across_m() - vp.half_width_m < CORRIDOR_MARGIN_M);
        assert!(!in_path(&crash, &Paths::new(&vp, 0.0, 0.0), &vp));
        // Turning sharply right into it: in the path, braked for.
        assert!(in_path(&crash, &Paths::new(&vp, 0.0, vp.steer_for_curvature(0.3)), &vp));
        // Beside the ego's body and ending before its front: never in the path; a car whose
        // box begins beyond the front keeps the rule at its rear.
        assert!(!in_path(&Seen::boxed([0.5, 1.5], [0.0, 0.0], [0.6, 0.6], 0.0), &Paths::new(&vp, 0.0, 0.0), &vp));
        assert!(in_path(&Seen::boxed([6.0, 2.2], [0.0, 0.0], [4.8, 2.0], 0.0), &Paths::new(&vp, 0.0, 0.0), &vp));
        // Alongside and overlapping the ego's lane ahead of its front (a car cutting in): in.
        assert!(in_path(&Seen::boxed([3.0, 1.5], [0.0, 0.0], [4.8, 2.0], 0.0), &Paths::new(&vp, 0.0, 0.0), &vp));
    }

    #[test]
    fn a_pass_is_not_turned_back_towards_the_obstacle_beside_it() {
        let vp = VehicleParams::default();
        // The ego 2.5 m left of its lane, beside a crash standing 10 m ahead in it; the
        // route's pursuit steers back right (towards the lane 10 m ahead), holding the
        // offset steers straight.
        let back = crate::policy::residual::pursuit_steer(&vp, [10.0, 2.5], [20.0, 2.5]);
        let crash = ([10.0, 2.5], [0.0, 0.0]);
        let p = Paths::new(&vp, 0.0, back);
        let at = |v: f64, cars: &[([f64; 2], [f64; 2])]| turns_back(&seen(&state_among(v, cars), 0.0), v, &p, &vp);
        assert!(at(4.0, &[crash]));
        // Not once it is behind, nor farther than PASS_HOLD_M, nor for a car that moves (the
        // gap check and the corridor see to those), nor where holding passes it no farther.
        assert!(!at(4.0, &[([-3.0, 2.5], [0.0, 0.0])]));
        assert!(!at(4.0, &[([PASS_HOLD_M + 5.0, 2.5], [0.0, 0.0])]));
        assert!(!at(4.0, &[([10.0, 2.5], [4.0, 0.0])]));
        let wider = Paths::new(&vp, 0.0, left_move(&vp));
        assert!(!turns_back(&seen(&state_among(4.0, &[crash]), 0.0), 4.0, &wider, &vp));
    }

    #[test]
    fn boxes_turn_with_the_road_when_still_and_with_their_velocity_when_moving() {
        let vp = VehicleParams::default();
        // The ego swung 20° left of the road beside a parked car 6 m ahead, 2.4 m right:
        // turned along the road the car reaches 1.72 m across, into the ego's path; taken
        // straight it would not.
        let st = state_among(3.0, &[([6.0, 2.4], [0.0, 0.0])]);
        let p = Paths::new(&vp, 0.0, vp.steer_for_curvature(0.005));
        let (straight, turned) = (seen(&st, 0.0)[0], seen(&st, 20f64.to_radians())[0]);
        assert!((turned.half_across_m() - (2.4 * 20f64.to_radians().sin() + 0.96 * 20f64.to_radians().cos())).abs() < 1e-9);
        assert!(!in_path(&straight, &p, &vp) && in_path(&turned, &p, &vp));
        // A car moving along the ego's heading keeps its length along, whatever the road.
        let moving = seen(&state_among(3.0, &[([0.0, -3.5], [8.0, 0.0])]), 20f64.to_radians())[0];
        assert!((moving.half_along_m() - 2.4).abs() < 1e-9 && (moving.half_across_m() - 0.96).abs() < 1e-9);
    }
}
