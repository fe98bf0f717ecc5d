//! The closed loop: the ego starts at the logged initial state and is driven by a
//! [`Driver`] at the log's frame rate through the vehicle model of `pdd synth` (same
//! substeps); the other actors replay their logged boxes frame by frame (non-reactive). Each
//! frame: collisions of the ego's box with every actor's (the episode ends at the first),
//! red lights and stop signs passed, progress along the logged path, and the timeout.

use super::obb::Obb;
use super::score::{self, Infraction, InfractionKind};
use super::world::{Category, LoggedRoute};
use crate::geometry::to_local;
use crate::kinematics::{Pedals, VehicleParams, VehicleState, SUBSTEPS_PER_FRAME};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimParams {
    /// The episode times out after factor x the logged duration + margin. Defaults 2.0, 20 s.
    pub timeout_factor: f64,
    pub timeout_margin_s: f64,
    /// The route counts as completed within this distance of the path's end (m). Default 1.0.
    pub completion_tolerance_m: f64,
    /// A stop at a stop sign: speed at or below this (m/s) ... Default 0.3 (pdd stats' stop speed).
    pub stop_speed_mps: f64,
    /// ... within this distance before its line (m). Default 10.
    pub stop_zone_m: f64,
    /// A front vehicle: ahead and within this lateral offset in the ego frame (m). Default 2.0.
    pub front_lateral_m: f64,
}

impl Default for SimParams {
    fn default() -> Self {
        SimParams { timeout_factor: 2.0, timeout_margin_s: 20.0, completion_tolerance_m: 1.0, stop_speed_mps: 0.3, stop_zone_m: 10.0, front_lateral_m: 2.0 }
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
    /// The nearest vehicle ahead: (actor id, centre distance m, speed m/s).
    pub front: Option<(i64, f64, f64)>,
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
    pub trace: Vec<Row>,
}

fn ego_box(v: &VehicleParams, s: &VehicleState) -> Obb {
    Obb { center: s.pos, yaw_rad: s.yaw_rad, half: [v.half_length_m, v.half_width_m] }
}

fn front_of(route: &LoggedRoute, k: usize, s: &VehicleState, lateral: f64) -> Option<(i64, f64, f64)> {
    route.actors[k.min(route.actors.len() - 1)]
        .iter()
        .filter(|a| a.category == Category::Vehicle)
        .filter_map(|a| {
            let p = to_local(a.obb.center, s.pos, s.yaw_rad);
            (p[0] > 0.0 && p[1].abs() < lateral).then_some((a.id, (p[0] * p[0] + p[1] * p[1]).sqrt(), a.speed_mps))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// Runs one episode of `driver` on `route`.
pub fn simulate(route: &LoggedRoute, driver: &mut dyn Driver, p: &SimParams, vehicle: &VehicleParams) -> Episode {
    let f0 = route.frames[0];
    let mut st = VehicleState { pos: f0.pos, yaw_rad: f0.yaw_rad, speed_mps: f0.speed_mps.max(0.0) };
    let (length, dt) = (route.path.length(), route.dt_s);
    let logged = route.frames.last().map_or(0.0, |l| l.t_s) - f0.t_s;
    let timeout = p.timeout_factor * logged.max(0.0) + p.timeout_margin_s;
    let (mut s, mut d) = route.path.project(st.pos, f0.s_m, 20.0);
    let mut log_frame = 0;
    let mut best_s = s.max(0.0);
    let mut infractions: Vec<Infraction> = Vec::new();
    let mut stopped_at: Vec<bool> = vec![false; route.stop_signs.len()];
    let mut trace = Vec::new();
    let mut end = End::Timeout;
    let mut step = 0usize;
    loop {
        let t = step as f64 * dt;
        let k = step.min(route.frames.len() - 1);
        let front = front_of(route, k, &st, p.front_lateral_m);
        let obs = Observation { step, t_s: t, state: st, s_m: s, d_m: d, log_frame, route, front };
        let pedals = driver.act(&obs);
        let pedals = Pedals { throttle: pedals.throttle.clamp(0.0, 1.0), brake: pedals.brake.clamp(0.0, 1.0), steer: pedals.steer.clamp(-1.0, 1.0) };
        let before = st;
        for _ in 0..SUBSTEPS_PER_FRAME {
            st = vehicle.step(st, pedals, 0.0, dt / SUBSTEPS_PER_FRAME as f64);
        }
        let front_before = s + vehicle.half_length_m;
        (s, d) = route.path.project(st.pos, s, 10.0);
        best_s = best_s.max(s);
        log_frame = route.frame_near(s, t + dt, log_frame, 1.0);
        let front_now = s + vehicle.half_length_m;
        trace.push(Row {
            t_s: t + dt,
            x_m: st.pos[0],
            y_m: st.pos[1],
            yaw_rad: st.yaw_rad,
            speed_mps: st.speed_mps,
            accel_lon_mps2: (st.speed_mps - before.speed_mps) / dt,
            yaw_rate_rps: (st.yaw_rad - before.yaw_rad) / dt,
            pedals: [pedals.throttle, pedals.brake, pedals.steer],
            s_m: s,
            log_frame,
            front,
        });
        step += 1;
        let now = step as f64 * dt;
        let k = step.min(route.frames.len() - 1);
        // Lights: crossing the stop line while red at this time of the log.
        for l in &route.lights {
            if front_before < l.s_stop_m && front_now >= l.s_stop_m && l.red[k] && !infractions.iter().any(|i| i.with_id == Some(l.id)) {
                infractions.push(Infraction { kind: InfractionKind::RedLight, time_s: now, with_id: Some(l.id) });
            }
        }
        // Stop signs: a stop within the zone before the line, else an infraction on crossing.
        for (j, sg) in route.stop_signs.iter().enumerate() {
            if front_now <= sg.s_stop_m && front_now >= sg.s_stop_m - p.stop_zone_m && st.speed_mps <= p.stop_speed_mps {
                stopped_at[j] = true;
            }
            if front_before < sg.s_stop_m && front_now >= sg.s_stop_m && !stopped_at[j] {
                infractions.push(Infraction { kind: InfractionKind::StopSign, time_s: now, with_id: Some(sg.id) });
            }
        }
        // Collisions with the actors at this time of the log.
        let ego = ego_box(vehicle, &st);
        if let Some(a) = route.actors[k].iter().find(|a| ego.overlaps(&a.obb)) {
            let kind = match a.category {
                Category::Pedestrian => InfractionKind::CollisionPedestrian,
                Category::Vehicle => InfractionKind::CollisionVehicle,
                Category::Static => InfractionKind::CollisionStatic,
            };
            infractions.push(Infraction { kind, time_s: now, with_id: Some(a.id) });
            end = End::Collision;
            break;
        }
        if s >= length - p.completion_tolerance_m {
            end = End::Completed;
            break;
        }
        if now >= timeout {
            infractions.push(Infraction { kind: InfractionKind::Timeout, time_s: now, with_id: None });
            break;
        }
    }
    let route_completion = if end == End::Completed { 1.0 } else { (best_s / length.max(1e-9)).clamp(0.0, 1.0) };
    Episode {
        driver: route.driver.clone(),
        route: route.route.clone(),
        end,
        route_completion,
        driving_score: score::driving_score(route_completion, &infractions),
        success: score::success(route_completion, &infractions, 0.0),
        infractions,
        sim_time_s: step as f64 * dt,
        trace,
    }
}
