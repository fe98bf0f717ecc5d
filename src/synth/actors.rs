//! Scripted actors of a synthetic scenario: parked obstacles, traffic flows, cut-ins,
//! crossing pedestrians and bicycles, in the route's `(s, d)` frame. Parked actors and
//! cut-ins are closed-form functions of the time since their trigger; traffic flows and
//! crossing actors react to the ego and are stepped by the episode, which keeps a history
//! of states for the drivers' delayed perception.

use crate::geometry::{forward, right, Path, P2};

use crate::record::ActorKind;

/// When an actor starts its scripted motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Trigger {
    /// Moving from the start of the route.
    Always,
    /// At a fixed time after the route starts (s).
    Time(f64),
    /// When the ego's front comes within `gap_m` of the actor (along the route), or within
    /// 2.6 s of travel at the ego's speed if that is farther, plus `delay_s`.
    EgoWithin { gap_m: f64, delay_s: f64 },
}

/// Scripted motion in the route frame (`s` along the route, `d` to the right).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// Never moves; `yaw_deg` is relative to the route heading.
    Fixed { s: f64, d: f64, yaw_deg: f64 },
    /// Waits at `s0` until triggered, then drives along lane `d` at up to `speed` (negative:
    /// oncoming), following the vehicle ahead (the ego included) with IDM.
    Lane { s0: f64, d: f64, speed: f64 },
    /// Drives along `d0` at `speed_before` until triggered, then moves laterally to `d1`
    /// at `lat_speed` while driving at `speed_after`.
    CutIn { s0: f64, d0: f64, d1: f64, speed_before: f64, speed_after: f64, lat_speed: f64 },
    /// Waits at `(s, d0)` until triggered, then crosses the route perpendicularly at
    /// `speed` (m/s) until it reaches `d1`, where it stays; it waits while the ego blocks its way.
    Cross { s: f64, d0: f64, d1: f64, speed: f64 },
}

/// One scripted actor.
#[derive(Debug, Clone)]
pub struct ActorSpec {
    pub id: i64,
    /// CARLA blueprint id.
    pub blueprint: &'static str,
    pub category: ActorKind,
    /// Bounding box half sizes `[x, y, z]` (m).
    pub extent: [f64; 3],
    pub color: [u8; 3],
    pub motion: Motion,
    pub trigger: Trigger,
}

/// The state of an actor at one time, in route and world coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActorState {
    pub s: f64,
    pub d: f64,
    /// ds/dt and dd/dt (m/s).
    pub vs: f64,
    pub vd: f64,
    pub pos: P2,
    pub yaw_rad: f64,
    pub vel: P2,
    /// Whether the scripted motion has started.
    pub moving: bool,
}

impl ActorSpec {
    /// Arc length used for trigger checks.
    pub fn anchor_s(&self) -> f64 {
        match self.motion {
            Motion::Fixed { s, .. } | Motion::Cross { s, .. } => s,
            Motion::Lane { s0, .. } | Motion::CutIn { s0, .. } => s0,
        }
    }

    /// State at time `t`, given the trigger time (if it has fired by then). Lane-following
    /// and crossing actors react to the ego, so the episode moves them step by step
    /// ([`ActorSpec::lane_state`], [`ActorSpec::cross_state`]); here they are at their start.
    pub fn state(&self, path: &Path, t: f64, trigger_t: Option<f64>) -> ActorState {
        let since = trigger_t.filter(|&tt| t >= tt).map(|tt| t - tt);
        let (s, d, vs, vd, yaw_rel) = match self.motion {
            Motion::Fixed { s, d, yaw_deg } => (s, d, 0.0, 0.0, yaw_deg.to_radians()),
            Motion::Lane { s0, .. } => return self.lane_state(path, s0, 0.0, false),
            Motion::Cross { .. } => return self.cross_state(path, 0.0, 0.0, false),
            Motion::CutIn { s0, d0, d1, speed_before, speed_after, lat_speed } => {
                let tt = trigger_t.unwrap_or(f64::INFINITY);
                match since {
                    None => (s0 + speed_before * t.min(tt), d0, speed_before, 0.0, 0.0),
                    Some(e) => {
                        let span = (d1 - d0).abs();
                        let moved = (lat_speed * e).min(span);
                        let dir = (d1 - d0).signum();
                        let vd = if moved < span { dir * lat_speed } else { 0.0 };
                        let s = s0 + speed_before * tt + speed_after * e;
                        (s, d0 + dir * moved, speed_after, vd, vd.atan2(speed_after.max(0.5)))
                    }
                }
            }
        };
        Self::place(path, s, d, vs, vd, yaw_rel, since.is_some() || matches!(self.trigger, Trigger::Always))
    }

    /// State of a crossing actor that has covered `moved` metres of its crossing.
    pub fn cross_state(&self, path: &Path, moved: f64, speed: f64, moving: bool) -> ActorState {
        let Motion::Cross { s, d0, d1, .. } = self.motion else { return Self::place(path, 0.0, 0.0, 0.0, 0.0, 0.0, moving) };
        let dir = (d1 - d0).signum();
        let moved = moved.min((d1 - d0).abs());
        Self::place(path, s, d0 + dir * moved, 0.0, dir * speed, dir * std::f64::consts::FRAC_PI_2, moving)
    }

    /// State of a lane-following actor driven by the traffic model: at `s` with signed
    /// speed `vs` along the route (negative: oncoming).
    pub fn lane_state(&self, path: &Path, s: f64, vs: f64, moving: bool) -> ActorState {
        let (d, oncoming) = match self.motion {
            Motion::Lane { d, speed, .. } => (d, speed < 0.0),
            _ => (0.0, false),
        };
        Self::place(path, s, d, vs, 0.0, if oncoming { std::f64::consts::PI } else { 0.0 }, moving)
    }

    fn place(path: &Path, s: f64, d: f64, vs: f64, vd: f64, yaw_rel: f64, moving: bool) -> ActorState {
        let h = path.heading_at(s);
        let (fw, r) = (forward(h), right(h));
        ActorState { s, d, vs, vd, pos: path.world(s, d), yaw_rad: h + yaw_rel, vel: [fw[0] * vs + r[0] * vd, fw[1] * vs + r[1] * vd], moving }
    }

    /// Half length and half width of the footprint in the route frame, for an actor whose
    /// body is turned by `yaw_rel` relative to the route.
    pub fn footprint(&self, yaw_rel: f64) -> (f64, f64) {
        turned_footprint(self.extent[0], self.extent[1], yaw_rel)
    }
}

/// Half length and half width in the route frame of a box of half length `hl` and half
/// width `hw` turned by `yaw_rel` relative to the route.
pub fn turned_footprint(hl: f64, hw: f64, yaw_rel: f64) -> (f64, f64) {
    let (c, s) = (yaw_rel.cos().abs(), yaw_rel.sin().abs());
    (hl * c + hw * s, hl * s + hw * c)
}

/// Blueprint ids, extents and colours of the actor types the scenarios use.
pub mod kinds {
    #[derive(Debug, Clone, Copy)]
    pub struct Kind {
        pub blueprint: &'static str,
        pub extent: [f64; 3],
        pub category: super::ActorKind,
    }
    use super::ActorKind::*;
    pub const SEDAN: Kind = Kind { blueprint: "vehicle.lincoln.mkz_2020", extent: [2.45, 1.05, 0.76], category: Vehicle };
    pub const HATCH: Kind = Kind { blueprint: "vehicle.mini.cooper_s_2021", extent: [1.9, 0.98, 0.73], category: Vehicle };
    pub const SUV: Kind = Kind { blueprint: "vehicle.nissan.patrol_2021", extent: [2.78, 1.07, 0.98], category: Vehicle };
    pub const VAN: Kind = Kind { blueprint: "vehicle.mercedes.sprinter", extent: [2.96, 0.99, 1.28], category: Vehicle };
    pub const TRUCK: Kind = Kind { blueprint: "vehicle.carlamotors.european_hgv", extent: [4.2, 1.3, 1.9], category: Vehicle };
    pub const POLICE: Kind = Kind { blueprint: "vehicle.dodge.charger_police_2020", extent: [2.5, 1.05, 0.8], category: Vehicle };
    pub const AMBULANCE: Kind = Kind { blueprint: "vehicle.ford.ambulance", extent: [3.2, 1.18, 1.2], category: Vehicle };
    pub const FIRETRUCK: Kind = Kind { blueprint: "vehicle.carlamotors.firetruck", extent: [4.2, 1.45, 1.9], category: Vehicle };
    pub const BICYCLE: Kind = Kind { blueprint: "vehicle.bh.crossbike", extent: [0.74, 0.43, 0.55], category: Vehicle };
    pub const PEDESTRIAN: Kind = Kind { blueprint: "walker.pedestrian.0012", extent: [0.19, 0.19, 0.93], category: Walker };
    pub const CONE: Kind = Kind { blueprint: "static.prop.constructioncone", extent: [0.17, 0.17, 0.36], category: Static };
    pub const WARNING: Kind = Kind { blueprint: "static.prop.trafficwarning", extent: [0.55, 0.9, 1.1], category: Static };
}
