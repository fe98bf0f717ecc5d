//! The closed loop: the ego starts at the logged initial state and is driven by a
//! [`Driver`] at the log's frame rate through the vehicle model of `pdd synth` (same
//! substeps); the other actors replay their logged boxes frame by frame (non-reactive), or
//! vehicles behind the ego follow it with IDM ([`super::reactive`]). Each frame: collisions
//! of the ego's box with every actor's (the episode ends at the first), red lights and stop
//! signs passed, progress along the logged path, and the timeout. [`Runner`] is one episode
//! advanced a frame at a time, so many episodes can share one batched policy call.

use super::camera::Camera;
use super::obb::Obb;
use super::reactive::{IdmParams, ReactiveActors};
use super::score::{self, Infraction, InfractionKind};
use super::world::{ActorState, LoggedRoute};
use crate::geometry::to_local;
use crate::kinematics::{Pedals, VehicleParams, VehicleState, SUBSTEPS_PER_FRAME};
use crate::record::ActorKind;
use serde::{Deserialize, Serialize};

/// How the closed loop runs: the timeout, completion, stop-sign and front-vehicle rules,
/// and whether the replayed vehicles react to the ego.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct SimParams {
    /// The episode times out after this factor times the logged duration, plus
    /// `timeout_margin_s`.
    pub timeout_factor: f64,
    /// Added to the timeout (s).
    pub timeout_margin_s: f64,
    /// The route counts as completed within this distance of the path's end (m).
    pub completion_tolerance_m: f64,
    /// A stop at a stop sign: speed at or below this (m/s; pdd stats' stop speed) within
    /// `stop_zone_m` before its line.
    pub stop_speed_mps: f64,
    /// The zone before a stop sign's line where the ego must stop (m).
    pub stop_zone_m: f64,
    /// A front vehicle: ahead along the logged path and within this offset across it of the
    /// ego (m; `pdd synth`'s rule).
    pub front_lateral_m: f64,
    /// Vehicles that find the ego ahead of them slow down for it (IDM) instead of replaying
    /// their log through it; off: nuPlan's non-reactive closed loop.
    pub reactive: bool,
    /// The car-following model of the reactive mode.
    pub idm: IdmParams,
}

impl Default for SimParams {
    fn default() -> Self {
        SimParams {
            timeout_factor: 2.0,
            timeout_margin_s: 20.0,
            completion_tolerance_m: 1.0,
            stop_speed_mps: 0.3,
            stop_zone_m: 10.0,
            front_lateral_m: 1.75,
            reactive: false,
            idm: IdmParams::default(),
        }
    }
}

/// What a driver sees at one frame.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    pub step: usize,
    pub t_s: f64,
    pub state: VehicleState,
    /// Position along and across the logged path.
    pub s_m: f64,
    pub d_m: f64,
    /// The logged frame nearest along the path (for its speed limit, expert target, image...).
    pub log_frame: usize,
    pub route: &'a LoggedRoute,
    /// The route's camera, for drivers that see images.
    pub camera: Option<&'a Camera>,
    /// The nearest vehicle ahead: (actor id, centre distance m, speed m/s).
    pub front: Option<(i64, f64, f64)>,
}

impl Observation<'_> {
    /// What the ego sees through the route's camera (None without one).
    pub fn image(&self) -> Option<Vec<u8>> {
        self.camera.map(|c| c.image(self.route, &self.state, self.s_m, self.step, self.log_frame, self.t_s))
    }

    /// The route target points in the ego's frame ([`LoggedRoute::targets_at`]).
    pub fn targets(&self) -> ([f64; 2], [f64; 2]) {
        self.route.targets_at(self.s_m, self.state.pos, self.state.yaw_rad)
    }
}

pub trait Driver {
    fn act(&mut self, obs: &Observation<'_>) -> Pedals;
}

/// Replays the logged controls frame by frame (open loop): the sanity check of the loop.
pub struct ReplayDriver;

impl Driver for ReplayDriver {
    fn act(&mut self, obs: &Observation<'_>) -> Pedals {
        let f = &obs.route.frames;
        f[obs.step.min(f.len() - 1)].pedals
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum End {
    Completed,
    Collision,
    Timeout,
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
    pub log_frame: usize,
    pub front: Option<(i64, f64, f64)>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Episode {
    pub driver: String,
    pub route: String,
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
}

fn ego_box(v: &VehicleParams, s: &VehicleState) -> Obb {
    Obb { center: s.pos, yaw_rad: s.yaw_rad, half: [v.half_length_m, v.half_width_m] }
}

/// The nearest vehicle ahead in the ego's lane: ahead along the logged path and within
/// `lateral` of the ego across it (the front-vehicle rule of `pdd synth`'s logger), with
/// its centre distance.
fn front_of<'x>(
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
    route: &'a LoggedRoute,
    camera: Option<&'a Camera>,
    p: &'a SimParams,
    vehicle: &'a VehicleParams,
    st: VehicleState,
    s: f64,
    d: f64,
    log_frame: usize,
    best_s: f64,
    infractions: Vec<Infraction>,
    stopped_at: Vec<bool>,
    trace: Vec<Row>,
    end: Option<End>,
    step: usize,
    timeout_s: f64,
    reactive: Option<(ReactiveActors, Vec<Vec<ActorState>>)>,
    /// The front vehicle now.
    front: Option<(i64, f64, f64)>,
}

impl<'a> Runner<'a> {
    pub fn new(route: &'a LoggedRoute, p: &'a SimParams, vehicle: &'a VehicleParams) -> Self {
        let f0 = route.frames[0];
        let st = VehicleState { pos: f0.pos, yaw_rad: f0.yaw_rad, speed_mps: f0.speed_mps.max(0.0) };
        let logged = route.frames.last().map_or(0.0, |l| l.t_s) - f0.t_s;
        let (s, d) = route.path.project(st.pos, f0.s_m, 20.0);
        let reactive = p.reactive.then(|| {
            let r = ReactiveActors::new(route);
            let first = r.now.clone();
            (r, vec![first])
        });
        let mut me = Runner {
            route,
            camera: None,
            p,
            vehicle,
            st,
            s,
            d,
            log_frame: 0,
            best_s: s.max(0.0),
            infractions: Vec::new(),
            stopped_at: vec![false; route.stop_signs.len()],
            trace: Vec::new(),
            end: None,
            step: 0,
            timeout_s: p.timeout_factor * logged.max(0.0) + p.timeout_margin_s,
            reactive,
            front: None,
        };
        me.front = me.find_front();
        let front = me.front;
        me.trace.push(Row {
            t_s: 0.0,
            x_m: st.pos[0],
            y_m: st.pos[1],
            yaw_rad: st.yaw_rad,
            speed_mps: st.speed_mps,
            accel_lon_mps2: 0.0,
            yaw_rate_rps: 0.0,
            pedals: [f0.pedals.throttle, f0.pedals.brake, f0.pedals.steer],
            s_m: s,
            log_frame: 0,
            front,
        });
        me
    }

    /// Gives the driver the route's camera.
    pub fn with_camera(mut self, camera: Option<&'a Camera>) -> Self {
        self.camera = camera;
        self
    }

    /// The log's frame index at the current time.
    fn k(&self) -> usize {
        self.step.min(self.route.frames.len() - 1)
    }

    /// The other actors now.
    fn actors(&self) -> &[ActorState] {
        match &self.reactive {
            Some((r, _)) => &r.now,
            None => &self.route.actors[self.k()],
        }
    }

    fn find_front(&self) -> Option<(i64, f64, f64)> {
        front_of(self.actors().iter(), &self.st, self.s, self.d, &self.route.path, self.p.front_lateral_m)
    }

    /// What the driver sees now; `None` once the episode has ended.
    pub fn observation(&self) -> Option<Observation<'a>> {
        self.end.is_none().then(|| Observation {
            step: self.step,
            t_s: self.step as f64 * self.route.dt_s,
            state: self.st,
            s_m: self.s,
            d_m: self.d,
            log_frame: self.log_frame,
            route: self.route,
            camera: self.camera,
            front: self.front,
        })
    }

    /// Applies `pedals` for one frame and checks what happened.
    pub fn advance(&mut self, pedals: Pedals) {
        if self.end.is_some() {
            return;
        }
        let (route, p, vehicle) = (self.route, self.p, self.vehicle);
        let dt = route.dt_s;
        let pedals = Pedals { throttle: pedals.throttle.clamp(0.0, 1.0), brake: pedals.brake.clamp(0.0, 1.0), steer: pedals.steer.clamp(-1.0, 1.0) };
        let before = self.st;
        for _ in 0..SUBSTEPS_PER_FRAME {
            self.st = vehicle.step(self.st, pedals, 0.0, dt / SUBSTEPS_PER_FRAME as f64);
        }
        let st = self.st;
        let front_before = self.s + vehicle.half_length_m;
        (self.s, self.d) = route.path.project(st.pos, self.s, 10.0);
        self.best_s = self.best_s.max(self.s);
        self.step += 1;
        let now = self.step as f64 * dt;
        self.log_frame = route.frame_near(self.s, now, self.log_frame, 1.0);
        let k = self.k();
        if let Some((r, trace)) = &mut self.reactive {
            r.update(route, k, &st, vehicle.half_length_m, dt, &p.idm);
            trace.push(r.now.clone());
        }
        let front_now = self.s + vehicle.half_length_m;
        self.front = self.find_front();
        let front = self.front;
        self.trace.push(Row {
            t_s: now,
            x_m: st.pos[0],
            y_m: st.pos[1],
            yaw_rad: st.yaw_rad,
            speed_mps: st.speed_mps,
            accel_lon_mps2: (st.speed_mps - before.speed_mps) / dt,
            yaw_rate_rps: (st.yaw_rad - before.yaw_rad) / dt,
            pedals: [pedals.throttle, pedals.brake, pedals.steer],
            s_m: self.s,
            log_frame: self.log_frame,
            front,
        });
        // Lights: crossing the stop line while red at this time of the log.
        for l in &route.lights {
            if front_before < l.s_stop_m && front_now >= l.s_stop_m && l.red[k] && !self.infractions.iter().any(|i| i.with_id == Some(l.id)) {
                self.infractions.push(Infraction { kind: InfractionKind::RedLight, time_s: now, with_id: Some(l.id) });
            }
        }
        // Stop signs: a stop within the zone before the line, else an infraction on crossing.
        for (j, sg) in route.stop_signs.iter().enumerate() {
            if front_now <= sg.s_stop_m && front_now >= sg.s_stop_m - p.stop_zone_m && st.speed_mps <= p.stop_speed_mps {
                self.stopped_at[j] = true;
            }
            if front_before < sg.s_stop_m && front_now >= sg.s_stop_m && !self.stopped_at[j] {
                self.infractions.push(Infraction { kind: InfractionKind::StopSign, time_s: now, with_id: Some(sg.id) });
            }
        }
        // Collisions with the actors at this time.
        let ego = ego_box(vehicle, &st);
        if let Some(a) = self.actors().iter().find(|a| ego.overlaps(&a.obb)) {
            let kind = match a.kind {
                ActorKind::Walker => InfractionKind::CollisionPedestrian,
                ActorKind::Vehicle => InfractionKind::CollisionVehicle,
                ActorKind::Static => InfractionKind::CollisionStatic,
            };
            self.infractions.push(Infraction { kind, time_s: now, with_id: Some(a.id) });
            self.end = Some(End::Collision);
        } else if self.s >= route.path.length() - p.completion_tolerance_m {
            self.end = Some(End::Completed);
        } else if now >= self.timeout_s {
            self.infractions.push(Infraction { kind: InfractionKind::Timeout, time_s: now, with_id: None });
            self.end = Some(End::Timeout);
        }
    }

    pub fn is_done(&self) -> bool {
        self.end.is_some()
    }

    /// The episode (call once the runner is done; an unfinished one reads as a timeout).
    pub fn finish(self) -> Episode {
        let end = self.end.unwrap_or(End::Timeout);
        let length = self.route.path.length();
        let route_completion = if end == End::Completed { 1.0 } else { (self.best_s / length.max(1e-9)).clamp(0.0, 1.0) };
        Episode {
            driver: self.route.driver.clone(),
            route: self.route.route.clone(),
            end,
            route_completion,
            driving_score: score::driving_score(route_completion, &self.infractions),
            success: score::success(route_completion, &self.infractions, 0.0),
            infractions: self.infractions,
            sim_time_s: self.step as f64 * self.route.dt_s,
            trace: self.trace,
            reactive_actors: self.reactive.map(|(_, t)| t),
        }
    }
}

/// Runs one episode of `driver` on `route`.
pub fn simulate(route: &LoggedRoute, driver: &mut dyn Driver, p: &SimParams, vehicle: &VehicleParams) -> Episode {
    simulate_with_camera(route, None, driver, p, vehicle)
}

/// Runs one episode of `driver` on `route`, the driver seeing through `camera`.
pub fn simulate_with_camera(
    route: &LoggedRoute,
    camera: Option<&Camera>,
    driver: &mut dyn Driver,
    p: &SimParams,
    vehicle: &VehicleParams,
) -> Episode {
    let mut r = Runner::new(route, p, vehicle).with_camera(camera);
    while let Some(o) = r.observation() {
        let a = driver.act(&o);
        r.advance(a);
    }
    r.finish()
}
