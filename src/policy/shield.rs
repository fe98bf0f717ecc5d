//! The closed loop's safety layer: a bound on the speed the policy commands, from what the
//! state features report (the same features the network reads, so recorded and simulated
//! worlds alike), applied after the residual in `pdd policy eval` and `pdd sim` (and in the
//! DAgger roll-outs, which visit the states the closed loop reaches), never in cloning or
//! GRPO. Four rules, each the largest speed from which the ego still stops in time
//! braking at `decel_mps2`, the room shortened by what the speed controller travels before
//! its speed follows the bound (its time constant τ times the closing speed):
//! - behind the front vehicle along the route (distance d centre to centre, speed v_f, from
//!   the closing speed the inverse TTC gives): v ≤ v_f + √(2·b·(d − stop_distance_m − τ·(v − v_f)));
//! - before the line of a red light governing the ego and of a stop sign it has not yet
//!   stopped for: v ≤ √(2·b·(d_line − line_margin_m − τ·v)), unless even the vehicle's
//!   hardest braking would take its front over the line (then it goes through, as a driver
//!   would on amber);
//! - before the line of an amber light governing the ego: the same bound, unless braking at
//!   [`AMBER_DECEL_FACTOR`] times `decel_mps2` would take its front over the line (then it
//!   goes through: the drivers' and the expert's rule; the light's `light_stop` feature is
//!   0.5 on amber, 1 on red);
//! - before the end of the lane the ego drives in, where that lane ends and the route goes
//!   on in another (a merge, an exit: the observation's `lane_end_m`, which the network does
//!   not read): the line bound, never driven through, unless the steer moves out of the lane
//!   to the side the route goes on ([`Shield::lane_end_limit`]).
//!   Near the end the gap check is as patient as a driver who has waited there
//!   ([`Shield::gap_times`]), so the ego waits at the end for a gap and then moves in, as the
//!   humans and the expert do, instead of driving on where the lane has ended.
//!
//! With `shield_gap_s` above 0 it also keeps the lane rules of [`super::gap`] ([`Shield::bound`]):
//! the gap check on the steer (a lane is moved into only where its vehicles leave a gap),
//! the pass (no steering back towards an obstacle standing still beside the path), then
//! every actor in the path the ego will drive braked for as the front vehicle is, and every
//! actor crossing that path without leaving the ego a gap stopped for before its track
//! ([`super::crossing`]), as before a red light's line.
//!
//! `shield_decel_mps2 = 0` turns it off; the base alone is also reported without it by a
//! rerun with it off (the README's figures). `shield_gap_s = 0` leaves the front, light and
//! stop-sign rules alone.

use super::crossing;
use super::data::N_STATE;
use super::gap::{self, GapTimes, Paths, Seen};
use super::params::PolicyConfig;
use super::residual::Pursuit;
use crate::ego_state::STATE;
use crate::kinematics::VehicleParams;

/// An amber light is stopped for where braking at this many times the shield's deceleration
/// stops the ego's front before the line; a light turning amber nearer is driven through.
pub const AMBER_DECEL_FACTOR: f64 = 1.5;
/// Within this far (m) beyond the line margin of the end of its lane, the ego waits there
/// for a gap: the gap check's times are [`LANE_END_PATIENCE`] of the usual.
pub const LANE_END_REACH_M: f64 = 5.0;
/// The share of the gap time a gap at the end of the lane needs.
pub const LANE_END_PATIENCE: f64 = 0.25;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shield {
    pub decel_mps2: f64,
    /// Front vehicle: the distance to stop at (m, centre to centre).
    pub stop_distance_m: f64,
    /// Lights and stop signs: how far before the line (m, from the ego's centre) to stop.
    pub line_margin_m: f64,
    /// The speed controller's time constant (s).
    pub lag_s: f64,
    /// The speed controller's comfort acceleration (m/s²): how fast the gap check takes the
    /// ego to drive into the lane it moves into ([`gap::Launch`]).
    pub launch_accel_mps2: f64,
    /// The lane rules' gap times (None: off).
    pub gap: Option<GapTimes>,
}

/// Position of a feature in the raw state.
fn at(name: &str) -> usize {
    STATE.iter().position(|n| *n == name).expect("an ego-state feature name")
}

impl Shield {
    /// The shield a policy's config asks for (None when off).
    pub fn of(cfg: &PolicyConfig) -> Option<Shield> {
        (cfg.shield_decel_mps2 > 0.0).then_some(Shield {
            decel_mps2: cfg.shield_decel_mps2,
            stop_distance_m: cfg.shield_stop_distance_m,
            line_margin_m: cfg.shield_line_margin_m,
            lag_s: cfg.controller_time_constant_s,
            launch_accel_mps2: cfg.comfort_accel_mps2,
            gap: (cfg.shield_gap_s > 0.0).then_some(GapTimes { gap_s: cfg.shield_gap_s, oncoming_s: cfg.shield_oncoming_s }),
        })
    }

    /// The largest speed at speed `v` behind a front vehicle (distance, speed).
    pub fn front_limit(&self, v: f64, front: (f64, f64)) -> f64 {
        let (d, vf) = front;
        let room = d - self.stop_distance_m - self.lag_s * (v - vf).max(0.0);
        vf.max(0.0) + (2.0 * self.decel_mps2 * room.max(0.0)).sqrt()
    }

    /// The largest speed before a line `d_line` ahead (from the ego's centre) at speed `v`,
    /// None when even `vehicle`'s hardest braking would take its front over the line.
    pub fn line_limit(&self, v: f64, d_line: f64, vehicle: &VehicleParams) -> Option<f64> {
        self.stop_limit(v, d_line, vehicle, vehicle.max_decel_mps2)
    }

    /// The largest speed before an amber light's line: as [`Self::line_limit`], but None where
    /// braking at [`AMBER_DECEL_FACTOR`] x `decel_mps2` would take the front over the line.
    pub fn amber_limit(&self, v: f64, d_line: f64, vehicle: &VehicleParams) -> Option<f64> {
        self.stop_limit(v, d_line, vehicle, AMBER_DECEL_FACTOR * self.decel_mps2)
    }

    /// The stopping bound before a line, None where braking at `go_decel_mps2` would take the
    /// front over it (too late: go through).
    fn stop_limit(&self, v: f64, d_line: f64, vehicle: &VehicleParams, go_decel_mps2: f64) -> Option<f64> {
        let late = v * v / (2.0 * go_decel_mps2) > d_line - vehicle.half_length_m;
        (!late).then(|| self.line_bound(v, d_line))
    }

    /// The largest speed at speed `v` from which the ego's centre stops `line_margin_m` before
    /// a line `d_line` ahead: √(2·b·(d_line − line_margin_m − τ·v)), 0 where no room is left.
    fn line_bound(&self, v: f64, d_line: f64) -> f64 {
        let room = d_line - self.line_margin_m - self.lag_s * v;
        (2.0 * self.decel_mps2 * room.max(0.0)).sqrt()
    }

    /// The steer to drive and the bound on the commanded speed for raw state `st`, where the
    /// policy commands `command_steer` and speed `command_mps` and `pursuit.hold` holds the
    /// ego's lane: with the lane rules on, the gap check's steer and the bound along its path;
    /// else the command and [`Self::limit`].
    pub fn bound(&self, st: &[f64; N_STATE], vehicle: &VehicleParams, pursuit: &Pursuit, command_steer: f64, command_mps: f64) -> (f64, f64) {
        let (steer, limit) = self.lane_bound(st, vehicle, pursuit, command_steer, command_mps);
        (steer, limit.min(self.lane_end_limit(st[at("speed_mps")], vehicle, pursuit, steer)))
    }

    /// The bound before the end of the lane held ([`Pursuit::lane_end_m`]) for steer `steer`
    /// at speed `v`: the ego stops `line_margin_m` before it (its centre), unless the steer
    /// moves out of the lane to the side the route goes on (its pursuit steer's side). A lane
    /// end is no line to drive through: nearer or past it, the bound is 0 until the ego moves
    /// out.
    pub fn lane_end_limit(&self, v: f64, vehicle: &VehicleParams, pursuit: &Pursuit, steer: f64) -> f64 {
        let d = pursuit.lane_end_m;
        let side = |s: f64| Paths::new(vehicle, pursuit.hold, s).side();
        let moves_on = side(pursuit.route).is_some() && side(steer) == side(pursuit.route);
        if !(d.is_finite() && v.is_finite()) || moves_on {
            return f64::INFINITY;
        }
        self.line_bound(v, d)
    }

    /// The gap check's times for an ego `lane_end_m` from the end of its lane (NaN: none):
    /// near the end ([`LANE_END_REACH_M`] beyond the line margin), a gap behind needs
    /// [`LANE_END_PATIENCE`] of the gap time, as synth's drivers accept smaller gaps the
    /// longer they wait (their gap time over 1 + wait/6 s: a quarter after 18 s); room now
    /// and the gap ahead are asked for as anywhere.
    pub fn gap_times(&self, times: GapTimes, lane_end_m: f64) -> GapTimes {
        if lane_end_m <= self.line_margin_m + LANE_END_REACH_M {
            GapTimes { gap_s: LANE_END_PATIENCE * times.gap_s, ..times }
        } else {
            times
        }
    }

    /// [`Self::bound`] before the lane's end.
    fn lane_bound(&self, st: &[f64; N_STATE], vehicle: &VehicleParams, pursuit: &Pursuit, command_steer: f64, command_mps: f64) -> (f64, f64) {
        let Some(times) = self.gap else { return (command_steer, self.limit(st, vehicle)) };
        let times = self.gap_times(times, pursuit.lane_end_m);
        let (seen, v) = (gap::seen(st, pursuit.road_yaw_rad), st[at("speed_mps")]);
        // The ego drives into the lane it moves into no faster than the bound along that path,
        // nor, moving, than it is commanded to. Standing, the command says that it waits, not
        // how fast it will go once the lane is free: it launches then.
        let moving = v >= gap::STANDING_MPS && !command_mps.is_nan();
        let cap = |limit: f64| if moving { command_mps.min(limit) } else { limit };
        let launch = |s: f64| gap::Launch {
            accel_mps2: self.launch_accel_mps2,
            cap_mps: cap(self.limit_along(st, vehicle, Some((&seen, &Paths::new(vehicle, pursuit.hold, s))))),
        };
        let mut steer = gap::gate(&seen, v, vehicle, pursuit, command_steer, times, launch(command_steer));
        // The pass and the clearing steer turn towards the hold: none without a finite one.
        let hold = pursuit.hold.is_finite();
        let passing = hold && v.is_finite() && gap::turns_back(&seen, v, &Paths::new(vehicle, pursuit.hold, steer), vehicle);
        if passing {
            steer = pursuit.hold;
        }
        let limit = self.limit_along(st, vehicle, Some((&seen, &Paths::new(vehicle, pursuit.hold, steer))));
        // Stopped behind an obstacle that the steer moving out (or the pass's hold) does not
        // clear: the least sharper turn that does, if the lane it moves into leaves a gap and
        // its path lets the ego move.
        if hold && limit < gap::STANDING_MPS && v < gap::STANDING_MPS {
            if let Some(out) = gap::clearing_steer(&seen, v, vehicle, pursuit.hold, steer, passing) {
                let lim = self.limit_along(st, vehicle, Some((&seen, &Paths::new(vehicle, pursuit.hold, out))));
                let launch = gap::Launch { accel_mps2: self.launch_accel_mps2, cap_mps: cap(lim) };
                if gap::gate(&seen, v, vehicle, pursuit, out, times, launch) == out && lim >= gap::STANDING_MPS {
                    return (out, lim);
                }
            }
        }
        (steer, limit)
    }

    /// The bound for raw state `st` (policy state order; infinite when nothing applies),
    /// without the lane rules.
    pub fn limit(&self, st: &[f64; N_STATE], vehicle: &VehicleParams) -> f64 {
        self.limit_along(st, vehicle, None)
    }

    /// The bound, with the corridor of `paths` when given ([`super::gap`]).
    fn limit_along(&self, st: &[f64; N_STATE], vehicle: &VehicleParams, lane: Option<(&[Seen], &Paths)>) -> f64 {
        let v = st[at("speed_mps")];
        if !v.is_finite() {
            return f64::INFINITY;
        }
        let mut limit = f64::INFINITY;
        let (seen, paths) = match lane {
            Some((seen, paths)) => (seen, Some(paths)),
            None => (&[][..], None),
        };
        let (d, present, inv_ttc) = (st[at("front_vehicle_distance_m")], st[at("front_vehicle_present")], st[at("inverse_ttc_per_s")]);
        // The front vehicle along the route, unless the ego's path clears it.
        let passed = |p: &Paths| seen.iter().any(|a| (a.x_m().hypot(a.y_m()) - d).abs() < 0.5 && !gap::in_path(a, p, vehicle));
        if present > 0.5 && d.is_finite() && !paths.is_some_and(passed) {
            let closing = if inv_ttc.is_finite() { (inv_ttc * d).max(0.0) } else { 0.0 };
            limit = limit.min(self.front_limit(v, (d, v - closing)));
        }
        if let Some(p) = paths {
            for a in seen.iter().filter(|a| gap::in_path(a, p, vehicle)) {
                let room = if a.stands(v) { gap::PASS_ROOM_M } else { 0.0 };
                limit = limit.min(self.front_limit(v, (a.x_m() - room, v + a.rel_forward_mps)));
            }
            // Actors crossing that path: stop before their track, as before a red light, or
            // where the ego is.
            for y in seen.iter().filter_map(|a| crossing::crossing_line(a, v, p, vehicle)) {
                let bound = match y {
                    crossing::Yield::Before(line) => self.line_limit(v, line, vehicle),
                    crossing::Yield::Here => Some(0.0),
                };
                if let Some(l) = bound {
                    limit = limit.min(l);
                }
            }
        }
        // The signal features close the state: light_stop, light_distance_m, stop_pending, stop_distance_m.
        let s = &st[N_STATE - 4..];
        for (on, line) in [(s[0], s[1]), (s[2], s[3])] {
            if !line.is_finite() {
                continue;
            }
            let bound = if on > 0.75 {
                self.line_limit(v, line, vehicle)
            } else if on > 0.25 {
                self.amber_limit(v, line, vehicle)
            } else {
                None
            };
            if let Some(l) = bound {
                limit = limit.min(l);
            }
        }
        limit
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::residual::{decode, Controller, IDENTITY, SIDE};

    fn state(v: f64, front: Option<(f64, f64)>, red: Option<f64>, stop: Option<f64>) -> [f64; N_STATE] {
        lit(v, front, red.map(|d| (d, 1.0)), stop)
    }

    /// A state with a light at (distance, `light_stop` value).
    fn lit(v: f64, front: Option<(f64, f64)>, light: Option<(f64, f64)>, stop: Option<f64>) -> [f64; N_STATE] {
        let mut st = [0.0; N_STATE];
        st[at("speed_mps")] = v;
        st[at("front_vehicle_distance_m")] = front.map_or(100.0, |f| f.0);
        st[at("front_vehicle_present")] = f64::from(front.is_some());
        st[at("inverse_ttc_per_s")] = front.map_or(0.0, |(d, closing)| if closing > 0.0 { closing / d } else { 0.0 });
        st[N_STATE - 4..].copy_from_slice(&[
            light.map_or(0.0, |l| l.1),
            light.map_or(80.0, |l| l.0),
            f64::from(stop.is_some()),
            stop.unwrap_or(80.0),
        ]);
        st
    }

    #[test]
    fn the_shield_bounds_the_speed_behind_a_car_and_before_lines() {
        let v = VehicleParams::default();
        let sh = Shield { decel_mps2: 3.0, stop_distance_m: 7.0, line_margin_m: 3.0, lag_s: 1.0, launch_accel_mps2: 2.0, gap: None };
        let c = Controller { vehicle: v, time_constant_s: 1.0, comfort_accel_mps2: 2.0, accel_gain: 0.0 };
        // Creeping 6.8 m (centre to centre) behind a stopped car: nothing above 0, it brakes
        // even on the 1.3 cell.
        let st = state(1.7, Some((6.8, 1.7)), None, None);
        assert_eq!(sh.limit(&st, &v), 0.0);
        let a = c.apply_scaled(1.7, 5.0, 0.0, decode(6 * SIDE + 3), sh.limit(&st, &v));
        assert_eq!(a.throttle, 0.0);
        assert!(a.brake > 0.0);
        // Far behind a car as fast (no closing), nothing ahead, or a green light: no bound
        // that matters; closing on it, the room shrinks by τ·closing.
        assert!((sh.limit(&state(8.0, Some((57.0, 0.0)), None, None), &v) - (8.0 + (300.0f64).sqrt())).abs() < 1e-9);
        assert!((sh.limit(&state(8.0, Some((57.0, 8.0)), None, None), &v) - (252.0f64).sqrt()).abs() < 1e-9);
        assert_eq!(sh.limit(&state(8.0, None, None, None), &v), f64::INFINITY);
        // A red light 35 m ahead at 8 m/s: at most √(2·3·(35 − 3 − 8)) = 12 m/s; a stop sign
        // 3 m ahead: stop.
        assert!((sh.limit(&state(8.0, None, Some(35.0), None), &v) - 12.0).abs() < 1e-9);
        assert_eq!(sh.limit(&state(0.5, None, None, Some(3.0)), &v), 0.0);
        // Too late to stop (14 m/s, the line 4 m ahead): it goes through.
        assert_eq!(sh.limit(&state(14.0, None, Some(4.0), None), &v), f64::INFINITY);
        assert_eq!(c.apply_scaled(8.0, 8.0, 0.1, decode(IDENTITY), f64::INFINITY), c.apply(8.0, 8.0, 0.1, IDENTITY));
    }

    #[test]
    fn an_amber_light_is_stopped_for_where_that_is_comfortable_and_driven_through_where_not() {
        let v = VehicleParams::default();
        let sh = Shield { decel_mps2: 3.0, stop_distance_m: 7.0, line_margin_m: 3.0, lag_s: 1.0, launch_accel_mps2: 2.0, gap: None };
        // 8 m/s, amber 35 m ahead: braking at 4.5 m/s² stops in 7.1 m: the red bound holds.
        let red = sh.limit(&lit(8.0, None, Some((35.0, 1.0)), None), &v);
        assert!(red.is_finite());
        assert_eq!(sh.limit(&lit(8.0, None, Some((35.0, 0.5)), None), &v), red);
        // 12 m/s, amber 15 m ahead: 4.5 m/s² needs 16 m, more than the front's 12.6: through
        // (red would brake, the vehicle's 8 m/s² stopping it in 9 m).
        assert_eq!(sh.limit(&lit(12.0, None, Some((15.0, 0.5)), None), &v), f64::INFINITY);
        assert!(sh.limit(&lit(12.0, None, Some((15.0, 1.0)), None), &v) < 12.0);
        // Through the speed controller (a = (bound − v) / τ), the stop is kept to the end.
        let (mut speed, mut d) = (8.0f64, 35.0f64);
        while speed > 0.05 {
            let l = sh.limit(&lit(speed, None, Some((d, 0.5)), None), &v);
            assert!(l.is_finite(), "the stop was abandoned at {speed:.2} m/s, {d:.2} m before the line");
            let a = ((l.min(speed) - speed) / 1.0).max(-v.max_decel_mps2);
            d -= speed * 0.05;
            speed = (speed + a * 0.05).max(0.0);
        }
        assert!(d > v.half_length_m, "the front stopped {:.2} m before the line", d - v.half_length_m);
        // Stopped at the line: stays stopped; green: no bound.
        assert_eq!(sh.limit(&lit(0.0, None, Some((3.0, 0.5)), None), &v), 0.0);
        assert_eq!(sh.limit(&lit(8.0, None, Some((35.0, 0.0)), None), &v), f64::INFINITY);
    }

    /// A state at speed `v` heading +x among vehicles (position, world velocity), with the
    /// front vehicle along the route when given (distance, closing speed).
    fn among(v: f64, cars: &[([f64; 2], [f64; 2])], front: Option<(f64, f64)>) -> [f64; N_STATE] {
        use crate::policy::surroundings::{row, ActorView};
        let views: Vec<ActorView> = cars.iter().map(|&(rel, vel)| ActorView::of_length(crate::record::ActorKind::Vehicle, rel, vel, 4.8)).collect();
        let mut st = state(v, front, None, None);
        st[STATE.len()..].copy_from_slice(&row(v, 0.0, &views, None, None));
        st
    }

    #[test]
    fn a_move_out_at_a_crawl_waits_for_the_car_behind_that_a_brisk_one_leaves() {
        // At 0.9 m/s, steering into the lane on the left, the car there 36 m behind at
        // 8.8 m/s: commanded on at speed, the ego is in that lane long before the car closes
        // in; commanded to creep at 1.2 m/s (R03's cones, DMW aggressive), it would still be
        // entering it when the car arrives: the lane is held. The command is taken only
        // moving.
        let v = VehicleParams::default();
        let sh = Shield { decel_mps2: 3.0, stop_distance_m: 7.0, line_margin_m: 3.0, lag_s: 1.0, launch_accel_mps2: 2.0, gap: None };
        let sh = Shield { gap: Some(GapTimes { gap_s: 2.0, oncoming_s: 6.0 }), ..sh };
        let go = crate::policy::residual::pursuit_steer(&v, [10.0, -3.5], [20.0, -3.5]);
        let st = among(0.9, &[([-36.0, -3.5], [8.8, 0.0])], None);
        assert_eq!(sh.bound(&st, &v, &Pursuit::along(0.0), go, 8.0).0, go);
        assert_eq!(sh.bound(&st, &v, &Pursuit::along(0.0), go, 1.2).0, 0.0);
        assert_eq!(sh.bound(&among(0.9, &[], None), &v, &Pursuit::along(0.0), go, 1.2).0, go);
        // Standing, waiting behind the obstacle (commanded 0), it launches once it moves out:
        // the same car leaves it the gap.
        assert_eq!(sh.bound(&among(0.0, &[([-36.0, -3.5], [8.8, 0.0])], None), &v, &Pursuit::along(0.0), go, 0.0).0, go);
    }

    #[test]
    fn the_lane_rules_wait_for_a_gap_behind_an_obstacle_then_pass_it() {
        let v = VehicleParams::default();
        let off = Shield { decel_mps2: 3.0, stop_distance_m: 7.0, line_margin_m: 3.0, lag_s: 1.0, launch_accel_mps2: 2.0, gap: None };
        let sh = Shield { gap: Some(GapTimes { gap_s: 2.0, oncoming_s: 6.0 }), ..off };
        let go = crate::policy::residual::pursuit_steer(&v, [10.0, -3.5], [20.0, -3.5]);
        // At 8 m/s, a stopped car 20 m ahead in the ego's lane (its front vehicle), the policy
        // steering into the lane on the left while a car closes there from 8 m behind: the
        // lane is held and the ego brakes for the stopped car. Without the lane rules it
        // pulls out in front of the car behind.
        let stopped = ([20.0, 0.3], [0.0, 0.0]);
        let st = among(8.0, &[stopped, ([-8.0, -3.5], [11.0, 0.0])], Some((20.0, 8.0)));
        let (steer, limit) = sh.bound(&st, &v, &Pursuit::along(0.0), go, f64::INFINITY);
        assert_eq!(steer, 0.0);
        assert!(limit < 8.0, "{limit}");
        // It stops the pass room farther back than the front rule would (12 m, centre to
        // centre, behind a car standing still).
        assert!((limit - sh.front_limit(8.0, (20.0 - gap::PASS_ROOM_M, 0.0))).abs() < 1e-9, "{limit}");
        assert!(limit < sh.limit(&st, &v));
        assert_eq!(off.bound(&st, &v, &Pursuit::along(0.0), go, f64::INFINITY), (go, off.limit(&st, &v)));
        // Once that car is 15 m ahead: the pass goes on, the stopped car out of its path, the
        // car ahead in the new lane far enough not to bound it.
        let st = among(8.0, &[stopped, ([15.0, -3.5], [11.0, 0.0])], Some((20.0, 8.0)));
        let (steer, limit) = sh.bound(&st, &v, &Pursuit::along(0.0), go, f64::INFINITY);
        assert_eq!(steer, go);
        assert!(limit > 8.0 + 6.0, "{limit}");
        // Stopped 7 m behind it, waiting: the bound holds it at 0 while the lane is taken,
        // and lets it go once the lane is free if it steers out sharply enough to clear the
        // car (the front rule alone keeps it at 0); the gentle pursuit steer would take its
        // side into the car's corner: the least sharper turn that clears it is taken.
        let sharp = v.steer_for_curvature(-0.2);
        let wait = among(0.0, &[([7.0, 0.3], [0.0, 0.0]), ([-3.0, -3.5], [10.0, 0.0])], Some((7.0, 0.0)));
        assert_eq!(sh.bound(&wait, &v, &Pursuit::along(0.0), sharp, f64::INFINITY), (0.0, 0.0));
        let free = among(0.0, &[([7.0, 0.3], [0.0, 0.0])], Some((7.0, 0.0)));
        let (steer, limit) = sh.bound(&free, &v, &Pursuit::along(0.0), sharp, f64::INFINITY);
        assert_eq!(steer, sharp);
        assert!(limit > 1.0, "{limit}");
        let (out, limit) = sh.bound(&free, &v, &Pursuit::along(0.0), go, f64::INFINITY);
        assert!(out < go && out >= -1.0 && limit >= gap::STANDING_MPS, "{out} {limit}");
        let clears = |s: f64| !gap::in_path(&gap::seen(&free, 0.0)[0], &Paths::new(&v, 0.0, s), &v);
        assert!(clears(out) && !clears(go));
        // Holding the lane behind it (a queue at a light), nothing is steered round.
        assert_eq!(sh.bound(&free, &v, &Pursuit::along(0.0), 0.0, f64::INFINITY), (0.0, 0.0));
        assert_eq!(off.bound(&free, &v, &Pursuit::along(0.0), sharp, f64::INFINITY).1, 0.0);
    }

    #[test]
    fn the_end_of_a_lane_is_stopped_at_until_the_flow_beside_it_leaves_a_gap() {
        let v = VehicleParams::default();
        let off = Shield { decel_mps2: 3.0, stop_distance_m: 7.0, line_margin_m: 3.0, lag_s: 1.0, launch_accel_mps2: 2.0, gap: None };
        let sh = Shield { gap: Some(GapTimes { gap_s: 2.0, oncoming_s: 6.0 }), ..off };
        let go = crate::policy::residual::pursuit_steer(&v, [10.0, -3.5], [20.0, -3.5]);
        // At 6 m/s, the lane ending 12 m ahead, the route going on a lane to the left:
        // holding the lane, or steering out to the right, the line bound there; steering out
        // to the left into a free lane, nothing; no lane end, nothing. Nearer or past the end
        // it stays at 0 (no driving through).
        let ends = |d: f64| Pursuit { lane_end_m: d, route: go, ..Pursuit::along(0.0) };
        let free = among(6.0, &[], None);
        assert_eq!(Some(sh.bound(&free, &v, &ends(12.0), 0.0, f64::INFINITY).1), sh.line_limit(6.0, 12.0, &v));
        assert!(sh.bound(&free, &v, &ends(12.0), 0.0, f64::INFINITY).1 < 6.0);
        assert_eq!(sh.bound(&free, &v, &ends(12.0), -go, f64::INFINITY).1, sh.bound(&free, &v, &ends(12.0), 0.0, f64::INFINITY).1);
        assert_eq!(sh.bound(&free, &v, &ends(f64::NAN), 0.0, f64::INFINITY).1, f64::INFINITY);
        assert_eq!(sh.bound(&free, &v, &ends(12.0), go, f64::INFINITY), (go, f64::INFINITY));
        for d in [2.0, 0.0, -5.0] {
            assert_eq!(sh.bound(&among(0.3, &[], None), &v, &ends(d), 0.0, f64::INFINITY).1, 0.0, "{d} m from the end");
        }
        // Without the lane rules the lane end is still stopped at.
        assert_eq!(off.bound(&free, &v, &ends(12.0), 0.0, f64::INFINITY).1, sh.bound(&free, &v, &ends(12.0), 0.0, f64::INFINITY).1);
        // Standing 3.5 m before the end beside a flow at 11 m/s: a car 32 m behind (bumpers),
        // one 12 m ahead. Launching at 2 m/s², the ego's box is in that lane 2.5 s later at
        // 5 m/s, the car behind then 10.8 m back and closing at 6 m/s. Away from a lane end
        // the gap check holds the lane (less than its 2 s); at the end the patient check lets
        // the ego move in behind the car ahead, and the bound lifts. A car alongside still
        // holds it there.
        let beside = |behind: f64| among(0.0, &[([-(behind + 4.8), -3.5], [11.0, 0.0]), ([12.0 + 4.8, -3.5], [11.0, 0.0])], None);
        let (steer, limit) = sh.bound(&beside(32.0), &v, &Pursuit::along(0.0), go, f64::INFINITY);
        assert_eq!(steer, 0.0, "no lane end: the gap check holds ({limit})");
        let (steer, limit) = sh.bound(&beside(32.0), &v, &ends(3.5), go, f64::INFINITY);
        assert_eq!(steer, go);
        assert!(limit >= 11.0, "{limit}");
        let (steer, limit) = sh.bound(&beside(-4.8), &v, &ends(3.5), go, f64::INFINITY);
        assert_eq!((steer, Some(limit)), (0.0, sh.line_limit(0.0, 3.5, &v)));
        assert_eq!(sh.gap_times(GapTimes { gap_s: 2.0, oncoming_s: 6.0 }, 20.0).gap_s, 2.0);
    }

    #[test]
    fn the_lane_rules_yield_to_a_crossing_flow_and_go_once_it_has_passed() {
        let v = VehicleParams::default();
        let off = Shield { decel_mps2: 3.0, stop_distance_m: 7.0, line_margin_m: 3.0, lag_s: 1.0, launch_accel_mps2: 2.0, gap: None };
        let sh = Shield { gap: Some(GapTimes { gap_s: 2.0, oncoming_s: 6.0 }), ..off };
        // At 5 m/s, a flow crossing from the left 10 m ahead (R07's actor flow): a car 25 m
        // to the left at 13 m/s. The ego stops before its track (its near edge, as before a
        // red light's line); without the lane rules nothing bounds it.
        let flow = among(5.0, &[([10.0, -25.0], [0.0, 13.0])], None);
        let (steer, limit) = sh.bound(&flow, &v, &Pursuit::along(0.0), 0.0, f64::INFINITY);
        let seen = gap::seen(&flow, 0.0);
        let line = seen[0].x_m() - seen[0].half_along_m();
        assert_eq!(steer, 0.0);
        assert_eq!(Some(limit), sh.line_limit(5.0, line, &v), "{limit}");
        assert!(limit < 5.0);
        assert_eq!(off.bound(&flow, &v, &Pursuit::along(0.0), 0.0, f64::INFINITY).1, f64::INFINITY);
        // The car past the path, moving away on the right: no bound.
        let passed = among(5.0, &[([10.0, 8.0], [0.0, 13.0])], None);
        assert_eq!(sh.bound(&passed, &v, &Pursuit::along(0.0), 0.0, f64::INFINITY).1, f64::INFINITY);
        // Crept in at 0.5 m/s with its front past the track's near edge (a longer actor's
        // track begins nearer) while the next car comes: it stops where it is.
        let crept = among(0.5, &[([3.0, -12.0], [0.0, 13.0])], None);
        assert_eq!(sh.bound(&crept, &v, &Pursuit::along(0.0), 0.0, f64::INFINITY).1, 0.0);
    }

    /// The tests' shield with the lane rules on.
    fn with_lane_rules() -> Shield {
        Shield {
            decel_mps2: 3.0,
            stop_distance_m: 7.0,
            line_margin_m: 3.0,
            lag_s: 1.0,
            launch_accel_mps2: 2.0,
            gap: Some(GapTimes { gap_s: 2.0, oncoming_s: 6.0 }),
        }
    }

    #[test]
    fn a_pass_keeps_its_offset_until_the_obstacle_is_behind() {
        let v = VehicleParams::default();
        let sh = with_lane_rules();
        // Swung out 2.5 m left of the route's lane beside a crash 10 m ahead in it: the
        // route's pursuit back into the lane would run into the crash (and the corridor would
        // stop the ego behind it, nose out); the offset is held and the ego drives on.
        let back = crate::policy::residual::pursuit_steer(&v, [10.0, 2.5], [20.0, 2.5]);
        let pursuit = Pursuit { hold: 0.0, ..Pursuit::along(back) };
        let beside = among(4.0, &[([10.0, 2.5], [0.0, 0.0])], None);
        let (steer, limit) = sh.bound(&beside, &v, &pursuit, back, f64::INFINITY);
        assert_eq!(steer, 0.0);
        assert_eq!(limit, f64::INFINITY);
        let turned_back = Shield { gap: None, ..sh };
        assert_eq!(turned_back.bound(&beside, &v, &pursuit, back, f64::INFINITY).0, back);
        // Stopped 7 m behind it, nose out, holding the offset would still touch it: the ego
        // turns out further until its path clears the crash (not while it holds a queue).
        let stuck = among(0.0, &[([7.0, 1.3], [0.0, 0.0])], Some((7.1, 0.0)));
        let hold = crate::policy::residual::pursuit_steer(&v, [12.0, 2.1], [22.0, 2.1]);
        let pursuit = Pursuit { road_yaw_rad: (2.1f64 / 12.0).atan(), ..Pursuit::along(hold) };
        let back = hold + 0.3;
        let (out, limit) = sh.bound(&stuck, &v, &pursuit, back, f64::INFINITY);
        assert!(out < hold && limit >= gap::STANDING_MPS, "{out} {limit}");
        assert!(!gap::in_path(&gap::seen(&stuck, pursuit.road_yaw_rad)[0], &Paths::new(&v, hold, out), &v));
        assert_eq!(sh.bound(&stuck, &v, &pursuit, hold, f64::INFINITY), (hold, 0.0));
        // Once it is behind (beyond the gap the lane rules leave to a car behind), the
        // route's pursuit takes the ego back.
        let passed = among(4.0, &[([-12.0, 2.5], [0.0, 0.0])], None);
        assert_eq!(sh.bound(&passed, &v, &pursuit, back, f64::INFINITY).0, back);
    }

    #[test]
    fn the_corridor_brakes_for_what_reaches_into_the_ego_s_path() {
        let v = VehicleParams::default();
        let off = Shield { decel_mps2: 3.0, stop_distance_m: 7.0, line_margin_m: 3.0, lag_s: 1.0, launch_accel_mps2: 2.0, gap: None };
        let sh = Shield { gap: Some(GapTimes { gap_s: 2.0, oncoming_s: 6.0 }), ..off };
        // A car parked 15 m ahead, 1.9 m to the right (no front vehicle by the route's rule:
        // more than 1.75 m across): the ego keeping its lane brakes for it; a car in the next
        // lane (3.5 m) is not in its path.
        let parked = among(8.0, &[([15.0, 1.9], [0.0, 0.0])], None);
        assert_eq!(off.bound(&parked, &v, &Pursuit::along(0.0), 0.0, f64::INFINITY).1, f64::INFINITY);
        let (steer, limit) = sh.bound(&parked, &v, &Pursuit::along(0.0), 0.0, f64::INFINITY);
        assert_eq!(steer, 0.0);
        assert!((limit - sh.front_limit(8.0, (15.0 - gap::PASS_ROOM_M, 0.0))).abs() < 1e-9, "{limit}");
        assert!(limit < 8.0);
        assert_eq!(sh.bound(&among(8.0, &[([15.0, 3.5], [0.0, 0.0])], None), &v, &Pursuit::along(0.0), 0.0, f64::INFINITY).1, f64::INFINITY);
    }

    #[test]
    fn standing_beside_a_crash_the_ego_drives_on_along_a_path_clear_of_it() {
        // Seed 11's R01, base alone: the ego standing 25° left of the road, its centre beside
        // a crashed car (1.6 m ahead, 3.1 m right, turned along the road), which is also the
        // route's front vehicle. Turned along the road the car's bound across comes within
        // the corridor's margin of the ego's side; the pursuit back to the road (a point
        // 10 m ahead, 4.7 m right) keeps clear of the car's side: it drives on.
        let v = VehicleParams::default();
        let sh = with_lane_rules();
        let road = 25f64.to_radians();
        let back = crate::policy::residual::pursuit_steer(&v, [10.0, 10.0 * road.tan()], [20.0, 20.0 * road.tan()]);
        let pursuit = Pursuit { road_yaw_rad: road, ..Pursuit::along(back) };
        let st = among(0.0, &[([1.6, 3.1], [0.0, 0.0])], Some((1.6f64.hypot(3.1), 0.0)));
        let crash = gap::seen(&st, road)[0];
        assert!(3.1 - crash.half_across_m() - v.half_width_m < gap::CORRIDOR_MARGIN_M, "the bound across is inside the margin");
        let (steer, limit) = sh.bound(&st, &v, &pursuit, back, f64::INFINITY);
        assert_eq!(steer, back);
        assert!(limit >= gap::STANDING_MPS, "{limit}");
        // Commanded hard into the car: it holds the lane (the gap check) or stands (the bound).
        let into = v.steer_for_curvature(0.3);
        let (steer, limit) = sh.bound(&st, &v, &pursuit, into, f64::INFINITY);
        assert!(steer != into || limit == 0.0, "{steer} {limit}");
    }
}
