//! What the policy's base sees around the ego besides the route processor's ego-state
//! features ([`crate::ego_state::STATE`]): the nearest actors in six sectors of the ego's
//! frame (their relative position and velocity, length, width and kind), the traffic light that
//! governs the ego (its state: red, amber or neither; the distance to its stop line) and the next stop
//! sign the ego has not stopped for yet. Built the same way from a converted dataset's
//! `actors` and `signals` tables (training, [`super::data`]) and from the simulated scene
//! (closed loop, [`super::sim_driver`]), through [`ActorView`], [`StopMemory`] and [`row`].

use crate::geometry::{dot, forward, right, P2};
use crate::record::ActorKind;
use crate::synth::scene::LightState;

/// Actors farther than this from the ego are not seen (m): the logger's radius.
pub const RANGE_M: f64 = 50.0;
/// Half width of the ego's corridor (m): an actor within it is ahead or behind, one beyond
/// it to a side.
pub const CORRIDOR_M: f64 = 2.0;
/// A light or stop sign farther than this, or none, reads as this distance (m).
pub const SIGNAL_CAP_M: f64 = 100.0;
/// The ego has stopped for a stop sign once it was at or below [`STOP_SPEED_MPS`] within
/// this distance of the sign's stop line (m, from the ego's centre: the simulator's 10 m
/// before the line, measured from the front).
pub const STOP_ZONE_M: f64 = 12.0;
pub const STOP_SPEED_MPS: f64 = 0.3;

/// The sectors (x forward, y to the right of the ego) and how many of their nearest actors
/// each shows.
pub const SECTORS: [(&str, usize); 6] = [("ahead", 2), ("ahead_left", 2), ("ahead_right", 2), ("behind", 1), ("behind_left", 1), ("behind_right", 1)];
/// What each shown actor is described by; an empty slot reads present 0, the range along
/// its sector's direction, 0 elsewhere.
pub const SLOT_FIELDS: [&str; 9] =
    ["present", "forward_m", "right_m", "rel_vel_forward_mps", "rel_vel_right_mps", "length_m", "width_m", "walker", "static"];
const SLOTS: usize = 9;
/// The signal features, after the slots.
pub const SIGNAL_FIELDS: [&str; 4] = ["light_stop", "light_distance_m", "stop_pending", "stop_distance_m"];

/// The `light_stop` feature of a governing light's state: 1 red, 0.5 amber (the drivers and
/// the expert stop for it where they comfortably can), 0 green; no light reads 0.
pub fn light_stop(state: LightState) -> f64 {
    match state {
        LightState::Red => 1.0,
        LightState::Yellow => 0.5,
        LightState::Green => 0.0,
    }
}
/// Features in all.
pub const N: usize = SLOTS * SLOT_FIELDS.len() + SIGNAL_FIELDS.len();

/// The feature names, in [`row`]'s order (`ahead_0_forward_m`, ..., `stop_distance_m`).
pub fn names() -> Vec<String> {
    let mut out = Vec::with_capacity(N);
    for (sector, k) in SECTORS {
        for i in 0..k {
            out.extend(SLOT_FIELDS.iter().map(|f| format!("{sector}_{i}_{f}")));
        }
    }
    out.extend(SIGNAL_FIELDS.iter().map(|s| s.to_string()));
    out
}

/// One other actor as the ego sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActorView {
    pub kind: ActorKind,
    /// Its centre in the ego's frame (m; x forward, y to the right).
    pub rel: P2,
    /// Its velocity in the world frame (m/s).
    pub vel: P2,
    /// Its full length and width (m): its box's extent along and across its own heading.
    pub length_m: f64,
    pub width_m: f64,
}

impl ActorView {
    /// An actor whose width is not known: [`width_of_length_m`] stands in for it.
    pub fn of_length(kind: ActorKind, rel: P2, vel: P2, length_m: f64) -> Self {
        ActorView { kind, rel, vel, length_m, width_m: width_of_length_m(length_m) }
    }

    /// The same actor, `width_m` wide where that is known, else as wide as
    /// [`width_or_guess_m`] guesses from its length.
    pub fn with_width(self, width_m: Option<f64>) -> Self {
        ActorView { width_m: width_or_guess_m(width_m.unwrap_or(f64::NAN), self.length_m), ..self }
    }
}

/// An actor's width (m): `width_m` where it is known (finite and above 0), else
/// [`width_of_length_m`] of its length.
pub fn width_or_guess_m(width_m: f64, length_m: f64) -> f64 {
    if width_m.is_finite() && width_m > 0.0 {
        width_m
    } else {
        width_of_length_m(length_m)
    }
}

/// The width that stands in for an actor's where only its length is known (a caller that
/// leaves it out; m): two fifths of the length within [0.7, 2.6] (a car's 1.92 m, a
/// bicycle's 0.7 m, a truck's 2.6 m). A short, wide box (a traffic-warning sign, 1.1 m by
/// 1.8 m) is far wider than this says: give its width where it is known.
pub fn width_of_length_m(length_m: f64) -> f64 {
    (0.4 * length_m).clamp(0.7, 2.6)
}

/// The stop signs the ego has stopped for, over one episode (or one logged route, in frame
/// order).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StopMemory {
    stopped: Vec<i64>,
}

impl StopMemory {
    /// The distance to stop sign `stop` (id, distance from the ego's centre to its line) if
    /// the ego has not stopped for it yet; a stop now counts.
    pub fn pending(&mut self, stop: Option<(i64, f64)>, speed_mps: f64) -> Option<f64> {
        let (id, d) = stop?;
        if d <= STOP_ZONE_M && speed_mps <= STOP_SPEED_MPS && !self.stopped.contains(&id) {
            self.stopped.push(id);
        }
        (!self.stopped.contains(&id)).then_some(d)
    }
}

fn sector(rel: P2) -> usize {
    let side = if rel[1] < -CORRIDOR_M {
        1
    } else if rel[1] > CORRIDOR_M {
        2
    } else {
        0
    };
    if rel[0] > 0.0 {
        side
    } else {
        3 + side
    }
}

/// The features: the ego (speed, yaw) among `actors`, the governing light (distance to its
/// stop line, state) and the pending stop sign's distance ([`StopMemory::pending`]).
pub fn row(speed_mps: f64, yaw_rad: f64, actors: &[ActorView], light: Option<(f64, LightState)>, stop_pending_m: Option<f64>) -> [f64; N] {
    let mut by_sector: [Vec<(f64, &ActorView)>; 6] = Default::default();
    for a in actors {
        let d = (a.rel[0] * a.rel[0] + a.rel[1] * a.rel[1]).sqrt();
        if d <= RANGE_M && d.is_finite() {
            by_sector[sector(a.rel)].push((d, a));
        }
    }
    let ego_vel = [speed_mps * yaw_rad.cos(), speed_mps * yaw_rad.sin()];
    let (f, r) = (forward(yaw_rad), right(yaw_rad));
    let mut out = [0.0; N];
    let mut k = 0;
    for (s, (_, slots)) in SECTORS.iter().enumerate() {
        let near = &mut by_sector[s];
        near.sort_by(|a, b| a.0.total_cmp(&b.0));
        for i in 0..*slots {
            let o = &mut out[k * SLOT_FIELDS.len()..(k + 1) * SLOT_FIELDS.len()];
            match near.get(i) {
                Some((_, a)) => {
                    let dv = [a.vel[0] - ego_vel[0], a.vel[1] - ego_vel[1]];
                    o.copy_from_slice(&[
                        1.0,
                        a.rel[0],
                        a.rel[1],
                        dot(dv, f),
                        dot(dv, r),
                        a.length_m,
                        a.width_m,
                        f64::from(a.kind == ActorKind::Walker),
                        f64::from(a.kind == ActorKind::Static),
                    ]);
                }
                None => o[1] = if s < 3 { RANGE_M } else { -RANGE_M },
            }
            k += 1;
        }
    }
    let signals = &mut out[SLOTS * SLOT_FIELDS.len()..];
    let cap = |d: f64| if d.is_finite() { d.clamp(0.0, SIGNAL_CAP_M) } else { SIGNAL_CAP_M };
    signals[0] = light.map_or(0.0, |l| light_stop(l.1));
    signals[1] = light.map_or(SIGNAL_CAP_M, |l| cap(l.0));
    signals[2] = f64::from(stop_pending_m.is_some());
    signals[3] = stop_pending_m.map_or(SIGNAL_CAP_M, cap);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car(rel: P2, vel: P2) -> ActorView {
        ActorView { kind: ActorKind::Vehicle, rel, vel, length_m: 4.8, width_m: 2.1 }
    }

    #[test]
    fn actors_fill_the_nearest_slots_of_their_sectors() {
        assert_eq!(names().len(), N);
        assert_eq!(names()[1], "ahead_0_forward_m");
        // Heading along +x at 10 m/s: a car 20 m ahead at 6 m/s closes at 4 m/s; a nearer one
        // 8 m ahead takes slot 0; a walker crossing 15 m ahead on the left; a car beyond range.
        let actors = [
            car([20.0, 0.5], [6.0, 0.0]),
            car([8.0, -0.5], [10.0, 0.0]),
            ActorView { kind: ActorKind::Walker, rel: [15.0, -4.0], vel: [0.0, 1.2], length_m: 0.6, width_m: 0.5 },
            car([60.0, 0.0], [0.0, 0.0]),
            car([-10.0, 3.0], [12.0, 0.0]),
        ];
        let r = row(10.0, 0.0, &actors, Some((30.0, LightState::Red)), None);
        let w = SLOT_FIELDS.len();
        let slot = |k: usize| &r[k * w..(k + 1) * w];
        assert_eq!(slot(0), &[1.0, 8.0, -0.5, 0.0, 0.0, 4.8, 2.1, 0.0, 0.0]);
        assert_eq!(slot(1), &[1.0, 20.0, 0.5, -4.0, 0.0, 4.8, 2.1, 0.0, 0.0]);
        assert_eq!(slot(2), &[1.0, 15.0, -4.0, -10.0, 1.2, 0.6, 0.5, 1.0, 0.0]);
        assert_eq!(slot(3), &[0.0, RANGE_M, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        // behind, behind_left empty; behind_right holds the overtaking car.
        assert_eq!(slot(6)[1], -RANGE_M);
        assert_eq!(slot(8), &[1.0, -10.0, 3.0, 2.0, 0.0, 4.8, 2.1, 0.0, 0.0]);
        let signals = 9 * w;
        assert_eq!(&r[signals..], &[1.0, 30.0, 0.0, SIGNAL_CAP_M]);
        // An amber light reads half way; a green one or none, 0.
        assert_eq!(row(10.0, 0.0, &[], Some((30.0, LightState::Yellow)), None)[signals..signals + 2], [0.5, 30.0]);
        assert_eq!(row(10.0, 0.0, &[], Some((30.0, LightState::Green)), None)[signals..signals + 2], [0.0, 30.0]);
        assert_eq!(row(10.0, 0.0, &[], None, None)[signals..signals + 2], [0.0, SIGNAL_CAP_M]);
    }

    #[test]
    fn relative_velocity_turns_with_the_ego() {
        // Heading +y (yaw 90°): a car ahead moving +y at the ego's speed has no relative velocity.
        let yaw = std::f64::consts::FRAC_PI_2;
        let r = row(5.0, yaw, &[car([10.0, 0.0], [0.0, 5.0])], None, None);
        assert!(r[3].abs() < 1e-12 && r[4].abs() < 1e-12);
    }

    #[test]
    fn a_stop_sign_stays_pending_until_the_ego_stops_near_it() {
        let mut m = StopMemory::default();
        assert_eq!(m.pending(Some((4, 30.0)), 0.0), Some(30.0), "stopping far from the line does not count");
        assert_eq!(m.pending(Some((4, 11.0)), 2.0), Some(11.0));
        assert_eq!(m.pending(Some((4, 9.0)), 0.2), None);
        assert_eq!(m.pending(Some((4, 3.0)), 4.0), None, "once stopped, the sign is done");
        assert_eq!(m.pending(Some((5, 40.0)), 4.0), Some(40.0), "the next sign is pending");
        assert_eq!(m.pending(None, 0.0), None);
    }
}
