//! The policy's observations from world-frame state, for a simulator other than pdd's own (a
//! CARLA agent): the route's path from its points (the global plan), and each frame the ego's
//! pose and speed, the actors' boxes, the route's traffic lights and stop signs at their stop
//! lines, and what the map says of the road. The rules are the simulator's own, through the
//! same functions (the arc length along the path, the route target points, the front vehicle,
//! the surroundings, the finite-difference accelerations, the stop-sign account), so the log
//! replay's frames give back the observations `pdd sim` decided from.

use super::observation::{assemble, surroundings_at, Memory, PolicyObservation};
use crate::geometry::{Path, P2};
use crate::kinematics::VehicleState;
use crate::record::ActorKind;
use crate::sim::obb::Obb;
use crate::sim::world::{route_targets, route_targets_at, ActorState, PATH_STEP_M};
use crate::sim::Situation;
use crate::synth::scene::LightState;
use serde::{Deserialize, Serialize};

/// A light or stop sign farther than this across the path from its stop line is not on the
/// route (m): another road's, or the opposite lane's.
pub const ON_ROUTE_M: f64 = 3.5;

/// One frame of the world, in the world frame (m, rad; CARLA's axes: x, y with y to the
/// right of x, yaw growing clockwise seen from above).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldFrame {
    pub ego: Pose,
    /// The time since the last frame (s).
    pub dt_s: f64,
    #[serde(default)]
    pub actors: Vec<WorldActor>,
    /// Traffic lights at their stop line's point.
    #[serde(default)]
    pub lights: Vec<WorldLight>,
    /// Stop signs at their stop line's point.
    #[serde(default)]
    pub stop_signs: Vec<WorldStopSign>,
    /// km/h; null: unknown.
    #[serde(default)]
    pub speed_limit_kmh: Option<f64>,
    #[serde(default)]
    pub expert_target_mps: Option<f64>,
    #[serde(default)]
    pub is_junction: Option<bool>,
    /// From the ego's centre along the route to the end of the lane it drives in, where the
    /// map says that lane ends and the route goes on in another (m; null: none, or unknown).
    #[serde(default)]
    pub lane_end_m: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
    pub speed_mps: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldActor {
    pub id: i64,
    /// `vehicle`, `walker` or `static`.
    pub kind: String,
    /// Its box: centre, heading, full length and width.
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
    pub speed_mps: f64,
    pub length_m: f64,
    pub width_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldLight {
    pub id: i64,
    pub x_m: f64,
    pub y_m: f64,
    /// `red`, `yellow` (`amber`) or `green` (anything else: green), in any case.
    pub state: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldStopSign {
    pub id: i64,
    pub x_m: f64,
    pub y_m: f64,
}

/// One route's observer: its path and what the observations carry from frame to frame.
#[derive(Debug, Clone)]
pub struct Observer {
    path: Path,
    s_m: Option<f64>,
    memory: Memory,
    front_lateral_m: f64,
}

impl Observer {
    /// The observer of the route through `points` (world frame, in driving order), with the
    /// simulator's front-vehicle rule.
    pub fn new(points: &[P2]) -> Self {
        let yaw_deg = match points {
            [a, b, ..] => (b[1] - a[1]).atan2(b[0] - a[0]).to_degrees(),
            _ => 0.0,
        };
        Observer {
            path: Path::from_points(points, yaw_deg, PATH_STEP_M),
            s_m: None,
            memory: Memory::default(),
            front_lateral_m: crate::sim::SimParams::default().front_lateral_m,
        }
    }

    /// The route's length along its path (m).
    pub fn length_m(&self) -> f64 {
        self.path.length()
    }

    /// How far along the route the ego was at the last frame (m).
    pub fn progress_m(&self) -> Option<f64> {
        self.s_m
    }

    /// The observation of frame `f`.
    pub fn observe(&mut self, f: &WorldFrame) -> PolicyObservation {
        let ego = VehicleState { pos: [f.ego.x_m, f.ego.y_m], yaw_rad: f.ego.yaw_rad, speed_mps: f.ego.speed_mps };
        // The log replay's tracking: from the start within 20 m, then within 10 m of the last place.
        let (s, d) = match self.s_m {
            None => self.path.project(ego.pos, 0.0, 20.0),
            Some(last) => self.path.project(ego.pos, last, 10.0),
        };
        self.s_m = Some(s);
        let actors: Vec<ActorState> = f
            .actors
            .iter()
            .map(|a| ActorState {
                id: a.id,
                kind: kind(&a.kind),
                obb: Obb { center: [a.x_m, a.y_m], yaw_rad: a.yaw_rad, half: [a.length_m / 2.0, a.width_m / 2.0] },
                speed_mps: a.speed_mps,
                parked: false,
            })
            .collect();
        let on_route = |x: f64, y: f64| {
            let (s_stop, d_stop) = self.path.project([x, y], s, crate::synth::logger::SIGNAL_RADIUS_M + 20.0);
            (d_stop.abs() <= ON_ROUTE_M).then_some(s_stop)
        };
        let lights: Vec<(i64, f64, LightState)> =
            f.lights.iter().filter_map(|l| on_route(l.x_m, l.y_m).map(|s_stop| (l.id, s_stop, LightState::parse_logged(&l.state)))).collect();
        let stops: Vec<(i64, f64)> = f.stop_signs.iter().filter_map(|x| on_route(x.x_m, x.y_m).map(|s_stop| (x.id, s_stop))).collect();
        let (target_point, target_point_next) = route_targets(&self.path, s, ego.pos, ego.yaw_rad);
        let (hold_point, hold_point_next) = route_targets_at(&self.path, s, d, ego.pos, ego.yaw_rad);
        let sit = Situation {
            speed_limit_kmh: f.speed_limit_kmh.unwrap_or(f64::NAN),
            expert_target_mps: f.expert_target_mps.unwrap_or(f64::NAN),
            is_junction: f.is_junction.map_or(f64::NAN, f64::from),
            target_point,
            target_point_next,
            hold_point,
            hold_point_next,
            lane_end_m: f.lane_end_m.unwrap_or(f64::NAN),
        };
        let front = crate::sim::engine::front_of(actors.iter(), &ego, s, d, &self.path, self.front_lateral_m);
        let parts = surroundings_at(&ego, s, &self.path, &actors, &lights, &stops);
        assemble(&ego, f.dt_s, &sit, front, parts, &mut self.memory)
    }
}

impl WorldFrame {
    /// The world of simulator frame `o` (what [`Observer::observe`] turns back into `o`'s
    /// observation): the lights and stop signs at their stop lines on the path.
    pub fn of(o: &crate::sim::Observation<'_>) -> Self {
        let scene = o.scene;
        let path = scene.path();
        let at = |s: f64| path.world(s, 0.0);
        let sit = &o.situation;
        WorldFrame {
            ego: Pose { x_m: o.state.pos[0], y_m: o.state.pos[1], yaw_rad: o.state.yaw_rad, speed_mps: o.state.speed_mps },
            dt_s: o.dt_s,
            actors: scene
                .actors()
                .iter()
                .map(|a| WorldActor {
                    id: a.id,
                    kind: a.kind.as_str().to_string(),
                    x_m: a.obb.center[0],
                    y_m: a.obb.center[1],
                    yaw_rad: a.obb.yaw_rad,
                    speed_mps: a.speed_mps,
                    length_m: 2.0 * a.obb.half[0],
                    width_m: 2.0 * a.obb.half[1],
                })
                .collect(),
            lights: scene
                .lights()
                .into_iter()
                .map(|(id, s, state)| {
                    let p = at(s);
                    WorldLight { id, x_m: p[0], y_m: p[1], state: state.as_str().to_ascii_lowercase() }
                })
                .collect(),
            stop_signs: scene
                .stop_signs()
                .into_iter()
                .map(|(id, s)| {
                    let p = at(s);
                    WorldStopSign { id, x_m: p[0], y_m: p[1] }
                })
                .collect(),
            speed_limit_kmh: Some(sit.speed_limit_kmh).filter(|v| v.is_finite()),
            expert_target_mps: Some(sit.expert_target_mps).filter(|v| v.is_finite()),
            is_junction: Some(sit.is_junction).filter(|v| v.is_finite()).map(|v| v > 0.5),
            lane_end_m: Some(sit.lane_end_m).filter(|v| v.is_finite()),
        }
    }
}

/// An actor kind's name (anything else is a vehicle).
fn kind(name: &str) -> ActorKind {
    match name {
        "walker" => ActorKind::Walker,
        "static" => ActorKind::Static,
        _ => ActorKind::Vehicle,
    }
}
