//! The closed loop: the ego starts at the logged initial state and is driven by a
//! [`Driver`] at the log's frame rate through the vehicle model of `pdd synth` (same
//! substeps); the other actors replay their logged boxes frame by frame (non-reactive), or
//! vehicles behind the ego follow it with IDM ([`super::reactive`]). Each frame: collisions
//! of the ego's box with every actor's (the episode ends at the first), red lights and stop
//! signs passed, progress along the logged path, and the timeout. [`Runner`] is one episode
//! advanced a frame at a time, so many episodes can share one batched policy call.

use super::camera::Camera;
use super::criteria::Criteria;
use super::obb::Obb;
use super::params::{End, SimParams};
use super::scene::{Scene, Situation, WorldKind};
use super::score::{self, Infraction, InfractionKind};
use super::world::{ActorState, LoggedRoute};
use crate::geometry::to_local;
use crate::kinematics::{Pedals, VehicleParams, VehicleState};
use crate::record::ActorKind;
use crate::synth::scene::LightState;
use serde::Serialize;

/// What a driver sees at one frame.
#[derive(Clone, Copy)]
pub struct Observation<'a> {
    pub step: usize,
    pub t_s: f64,
    /// The frame interval (s).
    pub dt_s: f64,
    pub state: VehicleState,
    /// Position along and across the route's path.
    pub s_m: f64,
    pub d_m: f64,
    /// What the driver reads of the road here (speed limit, the expert's target, junction,
    /// route target points).
    pub situation: Situation,
    /// The nearest vehicle ahead: (actor id, centre distance m, speed m/s).
    pub front: Option<(i64, f64, f64)>,
    /// The world, for the camera and for drivers that run synth's models.
    pub scene: &'a Scene<'a>,
}

impl Observation<'_> {
    /// What the ego sees through the camera (None without one).
    pub fn image(&self) -> Option<Vec<u8>> {
        self.scene.image(self.t_s)
    }

    /// The camera frame the image is made from (None without a camera).
    pub fn shot(&self) -> Option<super::camera::Shot> {
        self.scene.shot(self.t_s)
    }

    /// The route target points in the ego's frame.
    pub fn targets(&self) -> ([f64; 2], [f64; 2]) {
        (self.situation.target_point, self.situation.target_point_next)
    }
}

pub trait Driver {
    fn act(&mut self, obs: &Observation<'_>) -> Pedals;
}

/// Replays the logged controls frame by frame (open loop): the sanity check of the loop
/// (log replay only; in the synthetic world it brakes).
pub struct ReplayDriver;

impl Driver for ReplayDriver {
    fn act(&mut self, obs: &Observation<'_>) -> Pedals {
        obs.scene.logged_pedals(obs.step).unwrap_or(Pedals { throttle: 0.0, brake: 1.0, steer: 0.0 })
    }
}

/// One simulated frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Row {
    pub t_s: f64,
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
    pub speed_mps: f64,
    pub accel_lon_mps2: f64,
    pub yaw_rate_rps: f64,
    pub pedals: [f64; 3],
    pub s_m: f64,
    /// The logged frame nearest along the path (log replay), the frame (synthetic world).
    pub log_frame: usize,
    pub front: Option<(i64, f64, f64)>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Episode {
    pub driver: String,
    pub route: String,
    /// The world it ran in.
    pub world: WorldKind,
    pub end: End,
    pub route_completion: f64,
    pub infractions: Vec<Infraction>,
    pub driving_score: f64,
    pub success: bool,
    pub sim_time_s: f64,
    /// The initial state (as a row at t = 0) followed by every simulated frame.
    pub trace: Vec<Row>,
    /// The reactive vehicles' states at each row of `trace` (reactive mode only; the other
    /// actors are the log's at that time).
    #[serde(skip)]
    pub reactive_actors: Option<Vec<Vec<ActorState>>>,
    /// Every simulated frame as the synthetic world logs it (synthetic world only).
    #[serde(skip)]
    pub frames: Option<Vec<crate::raw::FrameAnno>>,
}

fn ego_box(v: &VehicleParams, s: &VehicleState) -> Obb {
    Obb { center: s.pos, yaw_rad: s.yaw_rad, half: [v.half_length_m, v.half_width_m] }
}

/// The nearest vehicle ahead in the ego's lane: ahead along the path and within `lateral`
/// of the ego across it (the front-vehicle rule of `pdd synth`'s logger), with its centre
/// distance.
pub fn front_of<'x>(
    actors: impl Iterator<Item = &'x ActorState>,
    st: &VehicleState,
    s: f64,
    d: f64,
    path: &crate::geometry::Path,
    lateral: f64,
) -> Option<(i64, f64, f64)> {
    actors
        .filter(|a| a.kind == ActorKind::Vehicle)
        .filter_map(|a| {
            let p = to_local(a.obb.center, st.pos, st.yaw_rad);
            let dist = (p[0] * p[0] + p[1] * p[1]).sqrt();
            if dist > FRONT_RANGE_M {
                return None;
            }
            let (sa, da) = path.project(a.obb.center, s + p[0], 10.0);
            (sa - s > 0.0 && (da - d).abs() < lateral).then_some((a.id, dist, a.speed_mps, sa - s))
        })
        .min_by(|a, b| a.3.total_cmp(&b.3))
        .map(|(id, dist, v, _)| (id, dist, v))
}

/// Vehicles farther than this are never the front vehicle (m; PDD's logging radius).
const FRONT_RANGE_M: f64 = 80.0;

/// One episode in progress.
pub struct Runner<'a> {
    scene: Scene<'a>,
    driver: String,
    p: &'a SimParams,
    vehicle: &'a VehicleParams,
    lights: Vec<(i64, f64, LightState)>,
    stop_signs: Vec<(i64, f64)>,
    best_s: f64,
    infractions: Vec<Infraction>,
    stopped_at: Vec<bool>,
    criteria: Criteria,
    trace: Vec<Row>,
    end: Option<End>,
    step: usize,
    timeout_s: f64,
    /// The front vehicle now.
    front: Option<(i64, f64, f64)>,
}

impl<'a> Runner<'a> {
    /// An episode of `driver`'s route in `scene` (the driver whose log or model the world
    /// stands for).
    pub fn new(scene: Scene<'a>, driver: &str, p: &'a SimParams, vehicle: &'a VehicleParams) -> Self {
        let (st, s, _) = scene.ego();
        let pedals = scene.logged_pedals(0).unwrap_or_default();
        let stop_signs = scene.stop_signs();
        let mut me = Runner {
            driver: driver.to_string(),
            p,
            vehicle,
            lights: scene.lights(),
            stopped_at: vec![false; stop_signs.len()],
            stop_signs,
            best_s: s.max(0.0),
            infractions: Vec::new(),
            criteria: Criteria::new(scene.path().length(), s),
            trace: Vec::new(),
            end: None,
            step: 0,
            timeout_s: scene.timeout_s(p),
            front: None,
            scene,
        };
        me.front = me.find_front();
        me.trace.push(Row {
            t_s: 0.0,
            x_m: st.pos[0],
            y_m: st.pos[1],
            yaw_rad: st.yaw_rad,
            speed_mps: st.speed_mps,
            accel_lon_mps2: 0.0,
            yaw_rate_rps: 0.0,
            pedals: [pedals.throttle, pedals.brake, pedals.steer],
            s_m: s,
            log_frame: 0,
            front: me.front,
        });
        me
    }

    /// A log-replay episode of `route` (reactive as `p` says).
    pub fn replay(route: &'a LoggedRoute, p: &'a SimParams, vehicle: &'a VehicleParams) -> Self {
        Runner::new(Scene::replay(route, None, p), &route.driver, p, vehicle)
    }

    fn find_front(&self) -> Option<(i64, f64, f64)> {
        let (st, s, d) = self.scene.ego();
        front_of(self.scene.actors().iter(), &st, s, d, self.scene.path(), self.p.front_lateral_m)
    }

    /// What the driver sees now; `None` once the episode has ended.
    pub fn observation(&self) -> Option<Observation<'_>> {
        let (state, s_m, d_m) = self.scene.ego();
        self.end.is_none().then(|| Observation {
            step: self.step,
            t_s: self.step as f64 * self.scene.dt_s(),
            dt_s: self.scene.dt_s(),
            state,
            s_m,
            d_m,
            situation: self.scene.situation(),
            front: self.front,
            scene: &self.scene,
        })
    }

    /// Applies `pedals` for one frame and checks what happened.
    pub fn advance(&mut self, pedals: Pedals) {
        if self.end.is_some() {
            return;
        }
        let (p, vehicle) = (self.p, self.vehicle);
        let dt = self.scene.dt_s();
        let pedals = Pedals { throttle: pedals.throttle.clamp(0.0, 1.0), brake: pedals.brake.clamp(0.0, 1.0), steer: pedals.steer.clamp(-1.0, 1.0) };
        let (before, s_before, _) = self.scene.ego();
        self.scene.advance(pedals, vehicle, p);
        let (st, s, d) = self.scene.ego();
        let best_before = self.best_s;
        self.best_s = self.best_s.max(s);
        self.step += 1;
        let now = self.step as f64 * dt;
        self.front = self.find_front();
        self.lights = self.scene.lights();
        self.trace.push(Row {
            t_s: now,
            x_m: st.pos[0],
            y_m: st.pos[1],
            yaw_rad: st.yaw_rad,
            speed_mps: st.speed_mps,
            accel_lon_mps2: (st.speed_mps - before.speed_mps) / dt,
            yaw_rate_rps: (st.yaw_rad - before.yaw_rad) / dt,
            pedals: [pedals.throttle, pedals.brake, pedals.steer],
            s_m: s,
            log_frame: self.scene.frame_index(),
            front: self.front,
        });
        let (front_before, front_now) = (s_before + vehicle.half_length_m, s + vehicle.half_length_m);
        self.signals(front_before, front_now, st.speed_mps, now);
        let outside = self.scene.outside_lanes();
        let ended = self.criteria.update(p, now, dt, &st, d, best_before, self.best_s, outside, self.scene.actors(), &mut self.infractions);
        // Collisions with the actors at this time.
        let ego = ego_box(vehicle, &st);
        let length = self.scene.path().length();
        if let Some(a) = self.scene.actors().iter().find(|a| ego.overlaps(&a.obb)) {
            let kind = match a.kind {
                ActorKind::Walker => InfractionKind::CollisionPedestrian,
                ActorKind::Vehicle => InfractionKind::CollisionVehicle,
                ActorKind::Static => InfractionKind::CollisionStatic,
            };
            self.infractions.push(Infraction::new(kind, now, Some(a.id)));
            self.end = Some(End::Collision);
        } else if s >= length - p.completion_tolerance_m.max(if self.scene.exhausted() { 1.0 } else { 0.0 }) {
            self.end = Some(End::Completed);
        } else if let Some(e) = ended {
            self.end = Some(e);
        } else if now >= self.timeout_s || self.scene.exhausted() {
            self.infractions.push(Infraction::new(InfractionKind::Timeout, now, None));
            self.end = Some(End::Timeout);
        }
    }

    /// Red lights and stop signs: the ego's front crossing a red light's line, or a stop
    /// sign's line without having stopped within the zone before it.
    fn signals(&mut self, front_before: f64, front_now: f64, speed: f64, now: f64) {
        let p = self.p;
        for &(id, s_stop, state) in &self.lights {
            if front_before < s_stop && front_now >= s_stop && state == LightState::Red && !self.infractions.iter().any(|i| i.with_id == Some(id)) {
                self.infractions.push(Infraction::new(InfractionKind::RedLight, now, Some(id)));
            }
        }
        for (j, &(id, s_stop)) in self.stop_signs.iter().enumerate() {
            if front_now <= s_stop && front_now >= s_stop - p.stop_zone_m && speed <= p.stop_speed_mps {
                self.stopped_at[j] = true;
            }
            if front_before < s_stop && front_now >= s_stop && !self.stopped_at[j] {
                self.infractions.push(Infraction::new(InfractionKind::StopSign, now, Some(id)));
            }
        }
    }

    pub fn is_done(&self) -> bool {
        self.end.is_some()
    }

    /// The episode (call once the runner is done; an unfinished one reads as a timeout).
    pub fn finish(mut self) -> Episode {
        let end = self.end.unwrap_or(End::Timeout);
        let length = self.scene.path().length();
        let t = self.step as f64 * self.scene.dt_s();
        self.criteria.finish(self.p, t, self.best_s, &mut self.infractions);
        let route_completion = if end == End::Completed { 1.0 } else { (self.best_s / length.max(1e-9)).clamp(0.0, 1.0) };
        let world = self.scene.kind();
        let route = self.scene.route_id().to_string();
        let (reactive_actors, frames) = self.scene.finish();
        Episode {
            driver: self.driver,
            route,
            world,
            end,
            route_completion,
            driving_score: score::driving_score(route_completion, &self.infractions),
            success: score::success(route_completion, &self.infractions, 0.0),
            infractions: self.infractions,
            sim_time_s: t,
            trace: self.trace,
            reactive_actors,
            frames,
        }
    }
}

/// Runs one episode of `driver` in `scene` (for `driver_id`'s route).
pub fn run_episode(scene: Scene<'_>, driver_id: &str, driver: &mut dyn Driver, p: &SimParams, vehicle: &VehicleParams) -> Episode {
    let mut r = Runner::new(scene, driver_id, p, vehicle);
    while let Some(o) = r.observation() {
        let a = driver.act(&o);
        r.advance(a);
    }
    r.finish()
}

/// Runs one log-replay episode of `driver` on `route`.
pub fn simulate(route: &LoggedRoute, driver: &mut dyn Driver, p: &SimParams, vehicle: &VehicleParams) -> Episode {
    simulate_with_camera(route, None, driver, p, vehicle)
}

/// Runs one log-replay episode of `driver` on `route`, the driver seeing through `camera`.
pub fn simulate_with_camera(
    route: &LoggedRoute,
    camera: Option<&Camera>,
    driver: &mut dyn Driver,
    p: &SimParams,
    vehicle: &VehicleParams,
) -> Episode {
    run_episode(Scene::replay(route, camera, p), &route.driver, driver, p, vehicle)
}
