//! The two worlds an episode runs in, behind one interface for the closed loop:
//! - [`Replay`]: a recorded route; the other actors replay their logged boxes frame by frame
//!   (or, in the reactive mode, vehicles that find the ego ahead follow it), lights keep
//!   their logged states, and what a driver reads of the road (speed limit, the expert's
//!   target, junction) comes from the logged frame nearest along the path;
//! - [`Synthetic`]: a synthetic PDD's route simulated again around the ego
//!   ([`super::synthetic`]), the expert planning at the simulated ego's state, every frame
//!   logged as synth logs it.

use super::camera::{Camera, Shot};
use super::params::SimParams;
use super::reactive::ReactiveActors;
use super::synthetic::{self, SyntheticRoute};
use super::world::{route_targets_at, ActorState, LoggedRoute};
use crate::geometry::Path;
use crate::kinematics::{Pedals, VehicleParams, VehicleState};
use crate::raw::FrameAnno;
use crate::synth::closed_loop::ClosedLoop;
use crate::synth::scene::LightState;
use serde::{Deserialize, Serialize};

/// Which world ran an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum WorldKind {
    /// The recorded route's log replayed around the ego.
    Replay,
    /// The synthetic PDD's scene simulated again around the ego.
    Synthetic,
}

impl WorldKind {
    pub fn as_str(self) -> &'static str {
        match self {
            WorldKind::Replay => "replay",
            WorldKind::Synthetic => "synthetic",
        }
    }
}

/// Which world to run episodes in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum WorldChoice {
    /// The synthetic world on a dataset converted from a synthetic PDD, else the log replay.
    #[default]
    Auto,
    /// The log replay, also on synthetic data.
    Replay,
    /// The synthetic world (an error on recorded data).
    Synthetic,
}

/// What a driver reads of the road at the ego's place.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Situation {
    pub speed_limit_kmh: f64,
    /// The expert's target speed (m/s; NaN where unknown).
    pub expert_target_mps: f64,
    /// 1 in a junction, 0 outside, NaN unknown.
    pub is_junction: f64,
    /// The route's next two target points in the ego's frame.
    pub target_point: [f64; 2],
    pub target_point_next: [f64; 2],
    /// The same two points of the path moved to the ego's own offset across it (ego frame):
    /// where the ego goes holding its lane, the safety layer's steer when the lane it would
    /// move into has no gap ([`crate::policy::gap`]).
    pub hold_point: [f64; 2],
    pub hold_point_next: [f64; 2],
    /// From the ego's centre along the route to the end of the lane it drives in, where that
    /// lane ends and the route goes on in another (a merge, an exit; negative past the end;
    /// NaN: none, or unknown, as in the log replay).
    pub lane_end_m: f64,
}

/// Lateral distance from a recorded path beyond which the ego counts as outside the route's
/// lanes: half a 3.5 m lane plus the leaderboard's 0.5 m allowance (the recorded path
/// stands for the lane the driver used).
const REPLAY_OUT_OF_LANE_M: f64 = 1.75 + 0.5;

/// A recorded route replayed.
pub struct Replay<'a> {
    pub route: &'a LoggedRoute,
    camera: Option<&'a Camera>,
    reactive: Option<(ReactiveActors, Vec<Vec<ActorState>>)>,
    step: usize,
    log_frame: usize,
    ego: VehicleState,
    s: f64,
    d: f64,
}

/// A synthetic route simulated again.
pub struct Synthetic<'a> {
    pub route: &'a SyntheticRoute,
    /// The driver's log of the route, whose controls a replay driver replays.
    log: Option<&'a LoggedRoute>,
    cl: ClosedLoop<'a>,
    actors: Vec<ActorState>,
    /// The thumbnail size an image policy reads.
    camera: Option<[usize; 2]>,
    /// The frames as logged (kept for roll-outs).
    frames: Vec<FrameAnno>,
}

/// A route to run an episode on, in its world.
#[derive(Clone, Copy)]
pub enum WorldRoute<'a> {
    /// A recorded route, the driver seeing through `camera`.
    Replay { route: &'a LoggedRoute, camera: Option<&'a Camera> },
    /// A synthetic route (with the driver's log of it, for its controls), an image policy
    /// reading `camera`-sized thumbnails.
    Synthetic { route: &'a SyntheticRoute, log: Option<&'a LoggedRoute>, camera: Option<[usize; 2]> },
}

impl<'a> WorldRoute<'a> {
    /// The episode's world at its start.
    pub fn scene(self, p: &SimParams) -> Scene<'a> {
        match self {
            WorldRoute::Replay { route, camera } => Scene::replay(route, camera, p),
            WorldRoute::Synthetic { route, log, camera } => Scene::synthetic(route, log, camera),
        }
    }
}

/// The world of one episode in progress.
pub enum Scene<'a> {
    Replay(Replay<'a>),
    Synthetic(Box<Synthetic<'a>>),
}

impl<'a> Scene<'a> {
    /// `route`'s log replayed, reactive as `p` says, the driver seeing through `camera`.
    pub fn replay(route: &'a LoggedRoute, camera: Option<&'a Camera>, p: &SimParams) -> Self {
        let f0 = route.frames[0];
        let ego = VehicleState { pos: f0.pos, yaw_rad: f0.yaw_rad, speed_mps: f0.speed_mps.max(0.0) };
        let (s, d) = route.path.project(ego.pos, f0.s_m, 20.0);
        let reactive = p.reactive.then(|| {
            let r = ReactiveActors::new(route);
            let first = r.now.clone();
            (r, vec![first])
        });
        Scene::Replay(Replay { route, camera, reactive, step: 0, log_frame: 0, ego, s, d })
    }

    /// `route` simulated again from its start; an image policy reads `camera`-sized
    /// thumbnails; `log` is the driver's log of it (its controls, for a replay driver).
    pub fn synthetic(route: &'a SyntheticRoute, log: Option<&'a LoggedRoute>, camera: Option<[usize; 2]>) -> Self {
        let cl = route.start();
        let actors = synthetic::actor_boxes(&cl);
        Scene::Synthetic(Box::new(Synthetic { route, log, cl, actors, camera, frames: Vec::new() }))
    }

    pub fn kind(&self) -> WorldKind {
        match self {
            Scene::Replay(_) => WorldKind::Replay,
            Scene::Synthetic(_) => WorldKind::Synthetic,
        }
    }

    /// The driver and route ids (a synthetic route's driver: the one whose log it stands for).
    pub fn route_id(&self) -> &str {
        match self {
            Scene::Replay(r) => &r.route.route,
            Scene::Synthetic(x) => &x.route.route,
        }
    }

    pub fn dt_s(&self) -> f64 {
        match self {
            Scene::Replay(r) => r.route.dt_s,
            Scene::Synthetic(x) => x.cl.dt,
        }
    }

    /// The route's reference path (progress and deviation are measured along it).
    pub fn path(&self) -> &Path {
        match self {
            Scene::Replay(r) => &r.route.path,
            Scene::Synthetic(x) => &x.cl.world.path,
        }
    }

    /// The ego now, and its place along and across the path.
    pub fn ego(&self) -> (VehicleState, f64, f64) {
        match self {
            Scene::Replay(r) => (r.ego, r.s, r.d),
            Scene::Synthetic(x) => {
                let e = x.cl.ego_view();
                (e.state, e.s, e.d)
            }
        }
    }

    /// The logged frame nearest along the path (replay) or the frame now (synthetic).
    pub fn frame_index(&self) -> usize {
        match self {
            Scene::Replay(r) => r.log_frame,
            Scene::Synthetic(x) => x.cl.frame(),
        }
    }

    /// The other actors now.
    pub fn actors(&self) -> &[ActorState] {
        match self {
            Scene::Replay(r) => match &r.reactive {
                Some((a, _)) => &a.now,
                None => &r.route.actors[r.step.min(r.route.frames.len() - 1)],
            },
            Scene::Synthetic(x) => &x.actors,
        }
    }

    /// The lights that govern the ego: id, stop line along the path, red now.
    pub fn lights(&self) -> Vec<(i64, f64, LightState)> {
        match self {
            Scene::Replay(r) => {
                let k = r.step.min(r.route.frames.len() - 1);
                r.route.lights.iter().map(|l| (l.id, l.s_stop_m, l.state[k])).collect()
            }
            Scene::Synthetic(x) => synthetic::governing_lights(x.cl.world, x.cl.lights()),
        }
    }

    /// The stop signs on the route: id and stop line along the path.
    pub fn stop_signs(&self) -> Vec<(i64, f64)> {
        match self {
            Scene::Replay(r) => r.route.stop_signs.iter().map(|s| (s.id, s.s_stop_m)).collect(),
            Scene::Synthetic(x) => x.cl.world.stops.iter().map(|s| (s.id, s.stop_s)).collect(),
        }
    }

    /// When the episode times out (s): replay, `p`'s factor of the logged duration plus its
    /// margin; synthetic, synth's time limit of the route.
    pub fn timeout_s(&self, p: &SimParams) -> f64 {
        match self {
            Scene::Replay(r) => {
                let logged = r.route.frames.last().map_or(0.0, |l| l.t_s) - r.route.frames[0].t_s;
                p.timeout_factor * logged.max(0.0) + p.timeout_margin_s
            }
            Scene::Synthetic(x) => x.cl.world.time_limit_s,
        }
    }

    /// Whether the world has no more frames (synth's route end or time limit).
    pub fn exhausted(&self) -> bool {
        matches!(self, Scene::Synthetic(x) if x.cl.done())
    }

    /// What the driver reads of the road now.
    pub fn situation(&self) -> Situation {
        match self {
            Scene::Replay(r) => {
                let lf = &r.route.frames[r.log_frame];
                let (target_point, target_point_next) = r.route.targets_at(r.s, r.ego.pos, r.ego.yaw_rad);
                let (hold_point, hold_point_next) = route_targets_at(&r.route.path, r.s, r.d, r.ego.pos, r.ego.yaw_rad);
                Situation {
                    speed_limit_kmh: lf.speed_limit_kmh,
                    expert_target_mps: lf.expert_target_mps,
                    is_junction: lf.is_junction,
                    target_point,
                    target_point_next,
                    hold_point,
                    hold_point_next,
                    lane_end_m: f64::NAN,
                }
            }
            Scene::Synthetic(x) => {
                let w = x.cl.world;
                let e = x.cl.ego_view();
                let (target_point, target_point_next) = synthetic::targets(&x.cl);
                let (hold_point, hold_point_next) = route_targets_at(&w.path, e.s, e.d, e.state.pos, e.state.yaw_rad);
                Situation {
                    speed_limit_kmh: w.speed_limit_kmh,
                    expert_target_mps: x.cl.expert().target_speed,
                    is_junction: if w.in_junction(e.s) { 1.0 } else { 0.0 },
                    target_point,
                    target_point_next,
                    hold_point,
                    hold_point_next,
                    lane_end_m: synthetic::lane_end_m(w, e.s, e.d),
                }
            }
        }
    }

    /// The logged controls of frame `step`, where the driver's log is known.
    pub fn logged_pedals(&self, step: usize) -> Option<Pedals> {
        let log = match self {
            Scene::Replay(r) => r.route,
            Scene::Synthetic(x) => x.log?,
        };
        Some(log.frames[step.min(log.frames.len() - 1)].pedals)
    }

    /// The synthetic closed loop (drivers that run synth's models read it).
    pub fn closed_loop(&self) -> Option<&ClosedLoop<'a>> {
        match self {
            Scene::Replay(_) => None,
            Scene::Synthetic(x) => Some(&x.cl),
        }
    }

    /// What the ego sees through the camera now (None without one).
    pub fn image(&self, t_s: f64) -> Option<Vec<u8>> {
        self.shot(t_s).map(Shot::into_thumbnail)
    }

    /// The camera frame behind [`Self::image`] (None without a camera).
    pub fn shot(&self, t_s: f64) -> Option<Shot> {
        match self {
            Scene::Replay(r) => r.camera.map(|c| c.shot(r.route, &r.ego, r.s, r.step, r.log_frame, t_s)),
            Scene::Synthetic(x) => x.camera.map(|size| {
                let c = &x.route.source.settings;
                let mut shapes: Vec<_> = x.cl.shapes().collect();
                let e = x.cl.ego_view();
                let mut px = Vec::new();
                crate::synth::render::render(
                    x.cl.world,
                    x.route.weather,
                    &e.state,
                    e.s,
                    &mut shapes,
                    c.image_width,
                    c.image_height,
                    c.fov_deg,
                    &mut px,
                );
                Shot::Rendered { rgb: px, width: c.image_width, height: c.image_height, size }
            }),
        }
    }

    /// Whether the ego is outside the route's lanes now (Bench2Drive's outside-route-lanes
    /// test): in the synthetic world against its lanes; on a recorded route, farther than
    /// [`REPLAY_OUT_OF_LANE_M`] from the recorded path.
    pub fn outside_lanes(&self) -> bool {
        match self {
            Scene::Replay(r) => r.d.abs() > REPLAY_OUT_OF_LANE_M,
            Scene::Synthetic(x) => {
                let e = x.cl.ego_view();
                synthetic::outside_lanes(x.cl.world, e.s, e.d)
            }
        }
    }

    /// Applies `pedals` (clamped) for one frame: the ego moves, then the world takes its next
    /// frame. The synthetic world logs the frame it leaves with the pedals applied.
    pub fn advance(&mut self, pedals: Pedals, vehicle: &VehicleParams, p: &SimParams) {
        match self {
            Scene::Replay(r) => {
                let route = r.route;
                let dt = route.dt_s;
                r.ego = vehicle.step_frame(r.ego, pedals, dt);
                (r.s, r.d) = route.path.project(r.ego.pos, r.s, 10.0);
                r.step += 1;
                r.log_frame = route.frame_near(r.s, r.step as f64 * dt, r.log_frame, 1.0);
                let k = r.step.min(route.frames.len() - 1);
                if let Some((a, trace)) = &mut r.reactive {
                    a.update(route, k, &r.ego, vehicle.half_length_m, dt, &p.idm);
                    trace.push(a.now.clone());
                }
            }
            Scene::Synthetic(x) => {
                x.frames.push(x.cl.annotate(&pedals));
                x.cl.advance(pedals);
                x.actors = synthetic::actor_boxes(&x.cl);
            }
        }
    }

    /// What the episode keeps of its world: the reactive vehicles' states (replay, reactive
    /// mode) and the logged frames (synthetic).
    pub fn finish(self) -> (Option<Vec<Vec<ActorState>>>, Option<Vec<FrameAnno>>) {
        match self {
            Scene::Replay(r) => (r.reactive.map(|(_, t)| t), None),
            Scene::Synthetic(x) => (None, Some(x.frames)),
        }
    }
}
