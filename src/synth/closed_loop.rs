//! A synthetic route's world stepped around whoever drives the ego: the scripted and
//! reactive actors ([`Traffic`]), the lights on their schedules, the road's grip, the ego
//! through the vehicle model, and the expert planning at the ego's state every frame. The
//! episode of `pdd synth` puts the human driver model at the wheel; `pdd sim`'s synthetic
//! world puts any driver there. Each frame: [`ClosedLoop::frame`] says where everything is,
//! the driver decides, [`ClosedLoop::advance`] applies its pedals for the frame.

use super::actors::ActorState;
use super::driver::{ActorView, Decision, Ego};
use super::expert::{Expert, ExpertConfig};
use super::logger;
use super::render::Shape;
use super::scene::{Lane, LightState, World};
use super::traffic::{EgoOnRoute, Traffic};
use crate::kinematics::{Pedals, VehicleParams, VehicleState, SUBSTEPS_PER_FRAME};
use crate::raw::FrameAnno;

/// The world of one episode in progress.
pub struct ClosedLoop<'w> {
    pub world: &'w World,
    pub vehicle: VehicleParams,
    /// The frame interval (s).
    pub dt: f64,
    traffic: Traffic<'w>,
    expert: Expert,
    ego: VehicleState,
    s: f64,
    d: f64,
    lane: Lane,
    lane_changes: i64,
    frame: usize,
    actors: Vec<ActorState>,
    lights: Vec<LightState>,
    expert_now: Decision,
    done: bool,
}

impl<'w> ClosedLoop<'w> {
    /// The episode at its first frame: the ego at the route's start at the world's start
    /// speed, the expert planned with `expert`, frames at `fps`.
    pub fn new(world: &'w World, expert: &ExpertConfig, fps: f64) -> Self {
        let path = &world.path;
        let mut me = ClosedLoop {
            world,
            vehicle: VehicleParams::default(),
            dt: 1.0 / fps,
            traffic: Traffic::new(world),
            expert: Expert::new(expert, world),
            ego: VehicleState { pos: path.world(0.0, 0.0), yaw_rad: path.heading_at(0.0), speed_mps: world.start_speed_mps },
            s: 0.0,
            d: 0.0,
            lane: *world.lane_at(0.0),
            lane_changes: 0,
            frame: 0,
            actors: Vec::new(),
            lights: Vec::new(),
            expert_now: Decision { pedals: Pedals { throttle: 0.0, brake: 0.0, steer: 0.0 }, target_speed: 0.0 },
            done: false,
        };
        me.enter();
        me
    }

    /// Starts the current frame: the ego on the route; the episode ends at the route's end
    /// or the world's time limit; otherwise triggers fire, the actors and lights take this
    /// frame's states, the expert plans at the ego's state and lane changes are counted.
    fn enter(&mut self) {
        let (world, vp) = (self.world, &self.vehicle);
        let t = self.t_s();
        (self.s, self.d) = world.path.project(self.ego.pos, self.s, 8.0);
        // The actors and lights of the last frame too: the simulator checks the ego against
        // them there (left at the frame before, a vehicle the ego follows closely stood
        // still for it and was hit on the route's last frame).
        self.traffic.trigger(t, self.s + vp.half_length_m, self.ego.speed_mps);
        self.actors = self.traffic.states(t);
        self.lights = world.lights.iter().map(|l| l.state(t)).collect();
        if self.s >= world.path.length() - 1.0 || t > world.time_limit_s {
            self.done = true;
            return;
        }
        let views = self.views_of(&self.actors);
        let ego = self.ego_view();
        self.expert_now = self.expert.decide(world, vp, self.dt, &ego, &views, &self.lights);
        // Lane bookkeeping with hysteresis: a lane change counts once the ego is well inside the new lane.
        let nearest = *world.lane_at(self.d);
        if nearest.lane_id != self.lane.lane_id && (self.d - nearest.d).abs() < 1.2 {
            self.lane = nearest;
            self.lane_changes += 1;
        }
    }

    /// Whether the episode has ended (route end or time limit).
    pub fn done(&self) -> bool {
        self.done
    }

    /// The current frame's index.
    pub fn frame(&self) -> usize {
        self.frame
    }

    /// The current frame's time (s).
    pub fn t_s(&self) -> f64 {
        self.frame as f64 * self.dt
    }

    /// The ego now, on the route.
    pub fn ego_view(&self) -> Ego {
        Ego { state: self.ego, s: self.s, d: self.d }
    }

    /// Every actor's state now (in the world's actor order).
    pub fn actors(&self) -> &[ActorState] {
        &self.actors
    }

    /// Every light's state now (in the world's light order).
    pub fn lights(&self) -> &[LightState] {
        &self.lights
    }

    /// The lights' states at time `t_s`.
    pub fn lights_at(&self, t_s: f64) -> Vec<LightState> {
        self.world.lights.iter().map(|l| l.state(t_s)).collect()
    }

    /// The expert's plan at the ego's state now (its target speed and controls).
    pub fn expert(&self) -> &Decision {
        &self.expert_now
    }

    fn views_of(&self, states: &[ActorState]) -> Vec<ActorView> {
        let path = &self.world.path;
        self.world.actors.iter().zip(states).map(|(a, st)| ActorView::new(a, *st, path.heading_at(st.s))).collect()
    }

    /// What a driver with a perception delay of `frames` frames sees of the actors.
    pub fn views_delayed(&self, frames: usize) -> Vec<ActorView> {
        self.views_of(&self.traffic.history[self.frame.saturating_sub(frames)])
    }

    /// The yaw-rate disturbance of the road's grip at `s` (rad/s).
    fn grip(&self, s: f64) -> f64 {
        match self.world.control_loss {
            Some(c) if s >= c.from_s && s <= c.to_s => {
                let x = (s - c.from_s) / (c.to_s - c.from_s);
                c.peak_rad_s * (std::f64::consts::TAU * x).sin() * (std::f64::consts::PI * x).sin()
            }
            _ => 0.0,
        }
    }

    /// The current frame as the raw format logs it, the ego applying `pedals`.
    pub fn annotate(&self, pedals: &Pedals) -> FrameAnno {
        let (vp, ego) = (&self.vehicle, &self.ego);
        let a_lon = vp.accel_from_pedals(pedals.throttle, pedals.brake, ego.speed_mps);
        let a_lon = if ego.speed_mps <= 0.0 { a_lon.max(0.0) } else { a_lon };
        let yaw_rate = vp.yaw_rate(pedals.steer, ego.speed_mps) + self.grip(self.s) * (ego.speed_mps / (ego.speed_mps + 1.0));
        let (s, d, t) = (self.s, self.d, self.t_s());
        logger::annotate(
            self.world,
            vp,
            self.frame,
            t,
            ego,
            s,
            d,
            self.lane,
            self.lane_changes,
            pedals,
            &self.expert_now,
            a_lon,
            yaw_rate,
            &self.actors,
            &self.lights,
        )
    }

    /// The boxes the camera sees now.
    pub fn shapes(&self) -> impl Iterator<Item = Shape> + '_ {
        logger::shapes_of(self.world, &self.actors, &self.lights)
    }

    /// Applies `pedals` for one frame (pedals and road grip held over the interval, as the
    /// logged values say) while the actors react to the ego, then starts the next frame.
    pub fn advance(&mut self, pedals: Pedals) {
        if self.done {
            return;
        }
        let t = self.t_s();
        let ego =
            EgoOnRoute { s: self.s, d: self.d, speed_mps: self.ego.speed_mps, yaw_rel_rad: self.ego.yaw_rad - self.world.path.heading_at(self.s) };
        self.traffic.step(&self.vehicle, &self.actors, &ego, t, self.dt);
        let sub = self.dt / SUBSTEPS_PER_FRAME as f64;
        let grip = self.grip(self.s);
        for _ in 0..SUBSTEPS_PER_FRAME {
            self.ego = self.vehicle.step(self.ego, pedals, grip, sub);
        }
        self.frame += 1;
        self.enter();
    }
}
