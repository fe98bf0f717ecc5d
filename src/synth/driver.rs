//! The driver model: decides pedals and steering from what a driver perceives. The same
//! model, with different [`Style`] parameters, drives every synthetic human and the expert
//! (the PDM-Lite stand-in), so their controls are comparable frame by frame.
//!
//! Longitudinal control takes the most restrictive IDM acceleration over all "leaders":
//! vehicles in the corridor ahead, predicted conflicts with crossing traffic, red lights,
//! stop lines and the end of a lane that must be left. Lateral control is pure pursuit on
//! a preview point in the target lane; lane changes wait for an accepted gap.

use super::actors::{ActorState, Motion};
use super::scene::{LightState, World};
use super::style::Style;
use crate::geometry::wrap_pi;
use crate::kinematics::{time_to_cover, Idm, Pedals, VehicleParams, VehicleState};
use crate::record::ActorKind;
use crate::rng::Rng;

/// What a driver perceives of one actor.
#[derive(Debug, Clone, Copy)]
pub struct ActorView {
    pub state: ActorState,
    pub category: ActorKind,
    /// Footprint half sizes along and across the route (m).
    pub half_s: f64,
    pub half_d: f64,
    /// Never moves (parked cars, props).
    pub fixed: bool,
    /// Crosses the route (walkers stepping out, crossing flows).
    pub crossing: bool,
}

impl ActorView {
    pub fn new(spec: &super::actors::ActorSpec, state: ActorState, route_heading: f64) -> Self {
        let (half_s, half_d) = spec.footprint(state.yaw_rad - route_heading);
        ActorView {
            state,
            category: spec.category,
            half_s,
            half_d,
            fixed: matches!(spec.motion, Motion::Fixed { .. }),
            crossing: matches!(spec.motion, Motion::Cross { .. }),
        }
    }
}

/// The ego as the driver model sees it.
#[derive(Debug, Clone, Copy)]
pub struct Ego {
    pub state: VehicleState,
    pub s: f64,
    pub d: f64,
}

/// A decision for one control interval.
#[derive(Debug, Clone, Copy)]
pub struct Decision {
    pub pedals: Pedals,
    /// The speed the driver is aiming for (m/s), after every constraint.
    pub target_speed: f64,
}

/// A driver's memory between frames.
#[derive(Debug, Clone)]
pub struct Driver {
    pub style: Style,
    home_d: f64,
    target_d: f64,
    /// Index of the actor being passed, while bypassing it.
    passing: Option<usize>,
    /// Each actor's speed along the route at the previous decision (empty before the
    /// first), to tell traffic that keeps a slow speed from traffic still pulling away.
    seen_vs: Vec<f64>,
    mandatory_done: bool,
    stops_done: Vec<bool>,
    stop_wait_s: f64,
    stuck_s: f64,
    steer: f64,
    noise_a: f64,
    noise_s: f64,
    rng: Rng,
    /// Predict the own arrival at a crossing path accelerating at the style's maximum
    /// (the expert) instead of at the current speed, at least 1 m/s (the humans).
    anticipates_acceleration: bool,
}

/// Something a driver yields to, as the longitudinal laws see it.
#[derive(Debug, Clone, Copy)]
pub struct Hazard {
    /// Distance from the ego's front: to the actor's near end (less a stand-off behind an
    /// obstacle to pass), to a light's or stop sign's line, to a lane's end, or to where a
    /// crossing actor's path begins (m).
    pub gap: f64,
    /// Ego speed minus the hazard's speed along the route (m/s).
    pub closing: f64,
    /// The hazard's speed along the route (m/s; a stop sign's: the driver's stop speed).
    pub lead_speed: f64,
    pub kind: HazardKind,
}

/// What a hazard is (the expert keeps a different distance to each).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HazardKind {
    /// An actor in the corridor ahead.
    Actor(ActorHazard),
    /// A predicted conflict with an actor crossing the route.
    Crossing {
        walker: bool,
    },
    /// A light the driver stops for (red, or yellow too late to pass).
    Light,
    StopSign,
    /// The end of a lane the route requires to leave.
    LaneEnd,
}

/// The kind of an actor in the corridor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActorHazard {
    Vehicle,
    Walker,
    /// Parked cars and props.
    Obstacle,
}

impl ActorHazard {
    fn of(a: &ActorView) -> Self {
        match a.category {
            ActorKind::Walker => ActorHazard::Walker,
            _ if a.fixed => ActorHazard::Obstacle,
            ActorKind::Static => ActorHazard::Obstacle,
            ActorKind::Vehicle => ActorHazard::Vehicle,
        }
    }
}

impl Driver {
    pub fn new(style: Style, world: &World, rng: Rng) -> Self {
        Driver {
            style,
            home_d: 0.0,
            target_d: 0.0,
            passing: None,
            seen_vs: Vec::new(),
            mandatory_done: world.mandatory.is_none(),
            stops_done: vec![false; world.stops.len()],
            stop_wait_s: 0.0,
            stuck_s: 0.0,
            steer: 0.0,
            noise_a: 0.0,
            noise_s: 0.0,
            rng,
            anticipates_acceleration: false,
        }
    }

    /// This driver predicting its arrival at crossing paths with its own acceleration.
    pub fn anticipating_acceleration(mut self) -> Self {
        self.anticipates_acceleration = true;
        self
    }

    fn gap_acceptance(&self) -> f64 {
        // Patience wears off: after waiting, smaller gaps get accepted.
        self.style.gap_acceptance_s / (1.0 + self.stuck_s / 6.0)
    }

    /// Whether lane `d_t` has room for the ego now.
    fn lane_free(&self, views: &[ActorView], ego: &Ego, vp: &VehicleParams, d_t: f64) -> bool {
        let gap_s = self.gap_acceptance();
        let v = ego.state.speed_mps;
        views.iter().all(|a| {
            if (a.state.d - d_t).abs() > a.half_d + vp.half_width_m + 0.4 {
                return true;
            }
            let rel = a.state.s - ego.s;
            let dist = rel.abs() - a.half_s - vp.half_length_m;
            let vs = a.state.vs;
            if vs < -0.5 {
                // Oncoming: need time to pass before it arrives; impatience does not shorten this.
                return rel < -3.0 || rel / (v + vs.abs()).max(0.1) > self.style.gap_acceptance_s + 3.5;
            }
            if rel >= 0.0 {
                dist > self.style.min_gap_m + (v - vs).max(0.0) * gap_s * 0.5 + 1.0
            } else {
                // Behind: room now, and time before it closes in.
                let closing = vs - v;
                dist > (0.8 * vs).max(4.0) && (closing <= 0.0 || dist / closing > gap_s)
            }
        })
    }

    /// Updates lane-change intentions: overtaking obstacles, and moving traffic the ego has
    /// caught up with that keeps a speed below the style's share of its cruising speed
    /// `cruise_mps` (before curves), where the route leaves room to finish the pass;
    /// required lane changes, started as early or late as the style does them; returning.
    pub fn plan_lanes(&mut self, world: &World, views: &[ActorView], ego: &Ego, vp: &VehicleParams, cruise_mps: f64, dt: f64) {
        if let Some(m) = world.mandatory {
            let start_s = m.from_s + self.style.merge_lateness * 0.5 * (m.deadline_s - m.from_s);
            if !self.mandatory_done && ego.s >= start_s && self.lane_free(views, ego, vp, m.target_d) {
                self.home_d = m.target_d;
                self.target_d = m.target_d;
                self.mandatory_done = true;
            }
        }
        let before = std::mem::replace(&mut self.seen_vs, views.iter().map(|a| a.state.vs).collect());
        let settled = |i: usize, vs: f64| before.get(i).is_some_and(|&p| (vs - p).abs() <= 0.3 * dt);
        match self.passing {
            None => {
                let Some(bypass) = world.bypass_d else { return };
                if self.target_d != self.home_d {
                    return;
                }
                let slow = self.style.overtake_speed_ratio * cruise_mps;
                let room = world.path.length() - ego.s;
                let blocker = views.iter().enumerate().filter(|&(i, a)| {
                    let rel = a.state.s - ego.s;
                    let (vs, caught_up) = (a.state.vs, a.state.vs <= ego.state.speed_mps + 0.5);
                    (a.state.d - self.home_d).abs() < a.half_d + vp.half_width_m + 0.2
                        && rel > 0.0
                        && rel < 45.0
                        && (a.fixed || (self.pass_distance_m(a, ego, vp, cruise_mps) < room && vs >= 0.5 && vs < slow && settled(i, vs) && caught_up))
                        && !a.crossing
                });
                if let Some((i, _)) = blocker.min_by(|x, y| x.1.state.s.total_cmp(&y.1.state.s)) {
                    if self.lane_free(views, ego, vp, bypass) {
                        self.target_d = bypass;
                        self.passing = Some(i);
                    }
                }
            }
            Some(i) => {
                // Return once every obstacle in the home lane is behind by the margin.
                let clear = views.iter().all(|a| {
                    (a.state.d - self.home_d).abs() > a.half_d + vp.half_width_m + 0.2
                        || a.state.s + a.half_s + self.style.overtake_margin_m + vp.half_length_m < ego.s
                        || a.state.s - a.half_s > ego.s + 40.0
                        || a.crossing
                });
                let passed = views[i].state.s + views[i].half_s + self.style.overtake_margin_m + vp.half_length_m < ego.s;
                if passed && clear && self.lane_free(views, ego, vp, self.home_d) {
                    self.target_d = self.home_d;
                    self.passing = None;
                }
            }
        }
    }

    /// Road the ego covers to overtake moving `a` at cruising speed `cruise_mps` and return
    /// to its lane, with a margin for pulling out and speeding up: drivers do not start a
    /// pass the road ahead leaves no room to finish.
    fn pass_distance_m(&self, a: &ActorView, ego: &Ego, vp: &VehicleParams, cruise_mps: f64) -> f64 {
        let gain = a.state.s - ego.s + a.half_s + vp.half_length_m + self.style.overtake_margin_m;
        1.3 * gain * cruise_mps / (cruise_mps - a.state.vs).max(0.5) + 3.0 * cruise_mps
    }

    /// Decides the controls for the next interval of `dt` seconds: the driver's desired
    /// speed, its lane plan, what it yields to ([`Driver::hazards`]), then the human
    /// longitudinal law (IDM over every hazard, with the driver's pedal noise) and steering.
    pub fn decide(&mut self, world: &World, vp: &VehicleParams, dt: f64, ego: &Ego, views: &[ActorView], lights: &[LightState]) -> Decision {
        let st = &self.style;
        let v = ego.state.speed_mps;
        let limit = world.speed_limit_kmh / 3.6;
        let v_free = self.curve_speed(world, ego, limit * st.speed_factor);
        self.plan_lanes(world, views, ego, vp, limit * st.speed_factor, dt);
        let leaders = self.hazards(world, vp, dt, ego, views, lights);
        let st = &self.style;
        let idm = Idm {
            desired_speed_mps: v_free,
            time_headway_s: st.time_headway_s,
            max_accel_mps2: st.max_accel_mps2,
            comfort_decel_mps2: st.comfort_decel_mps2,
            min_gap_m: st.min_gap_m,
        };
        let mut a = idm.accel(v, None);
        let mut target = v_free;
        for l in &leaders {
            let gap = self.standstill_gap(l);
            a = a.min(idm.accel(v, Some((gap, l.closing))));
            let safe = l.lead_speed + (2.0 * st.comfort_decel_mps2 * (gap - st.min_gap_m - l.lead_speed * st.time_headway_s).max(0.0)).sqrt();
            target = target.min(safe);
        }
        let waiting = v < 1.0 && (self.passing.is_none() && world.bypass_d.is_some() || !self.mandatory_done || !leaders.is_empty());
        self.stuck_s = if waiting { self.stuck_s + dt } else { (self.stuck_s - dt).max(0.0) };

        self.noise_a = 0.7 * self.noise_a + st.pedal_noise_mps2 * self.rng.normal();
        self.noise_s = 0.6 * self.noise_s + st.steer_noise * self.rng.normal();
        let a = (a + self.noise_a).clamp(-vp.max_decel_mps2, st.max_accel_mps2.max(0.5));
        let (throttle, brake) = if v < 0.05 && a < 0.05 { (0.0, 0.3_f64.max(-a / vp.max_decel_mps2)) } else { vp.pedals_for_accel(a, v) };
        let steer = self.steer(world, vp, dt, ego);
        Decision { pedals: Pedals { throttle, brake, steer }, target_speed: target.max(0.0) }
    }

    /// `v_wanted` (m/s), lowered to what the road's curvature ahead allows at the driver's
    /// accepted lateral acceleration.
    pub fn curve_speed(&self, world: &World, ego: &Ego, v_wanted: f64) -> f64 {
        let v = ego.state.speed_mps;
        let kmax = world.path.max_curvature(ego.s, ego.s + 10.0 + 3.0 * v);
        if kmax > 1e-4 {
            v_wanted.min((self.style.lat_accel_mps2 / kmax).sqrt())
        } else {
            v_wanted
        }
    }

    /// The gap at which the human law aims to stand still behind hazard `l`: lines (lights,
    /// stop signs, a lane's end, a crossing's conflict point) add the driver's standstill gap
    /// so that it stops at them.
    fn standstill_gap(&self, l: &Hazard) -> f64 {
        let m = self.style.min_gap_m;
        match l.kind {
            HazardKind::Light => (l.gap + m - 0.5).max(0.1),
            HazardKind::Crossing { .. } => (l.gap - 1.5 + m).max(0.1),
            HazardKind::StopSign | HazardKind::LaneEnd => (l.gap + m).max(0.1),
            HazardKind::Actor(_) => l.gap.max(0.1),
        }
    }

    /// What the driver yields to now: vehicles, walkers and props in the corridor it will
    /// sweep, predicted conflicts with crossing traffic, lights it stops for, stop signs it
    /// has not yet served (keeping the stop-sign memory) and the end of a lane it must leave.
    pub fn hazards(&mut self, world: &World, vp: &VehicleParams, dt: f64, ego: &Ego, views: &[ActorView], lights: &[LightState]) -> Vec<Hazard> {
        let st = &self.style;
        let v = ego.state.speed_mps;
        let front = ego.s + vp.half_length_m;
        let mut leaders: Vec<Hazard> = Vec::new();

        // Vehicles, walkers and props in the corridor the ego will sweep: its lateral
        // position moves from the current towards the target lane over the steering preview.
        let preview = (v * st.preview_s + 4.0).max(6.0);
        for a in views {
            let rel = a.state.s - ego.s;
            let gap = rel - a.half_s - vp.half_length_m;
            if rel <= 0.0 || gap > 80.0 {
                continue;
            }
            let d_there = ego.d + (self.target_d - ego.d) * (gap.max(0.0) / preview).clamp(0.0, 1.0);
            // Passing an obstacle, drivers accept a tight lateral clearance.
            let margin = if self.passing.is_some() && a.fixed { -0.1 } else { 0.3 };
            let (lo, hi) = (d_there - vp.half_width_m - margin, d_there + vp.half_width_m + margin);
            if a.state.d + a.half_d < lo || a.state.d - a.half_d > hi {
                // Outside the corridor: predict crossing traffic into it.
                if a.crossing && a.state.vd.abs() > 0.1 {
                    self.crossing_conflict(a, ego, vp, gap, &mut leaders);
                }
                continue;
            }
            // Waiting to pass an obstacle: stay back far enough to pull out around it later.
            let standoff = if a.fixed && world.bypass_d.is_some() && self.target_d == self.home_d { 5.0 } else { 0.0 };
            let kind = HazardKind::Actor(ActorHazard::of(a));
            leaders.push(Hazard { gap: gap - standoff, closing: v - a.state.vs, lead_speed: a.state.vs.max(0.0), kind });
        }

        // Traffic lights governing the ego.
        for (l, state) in world.lights.iter().zip(lights) {
            let gap = l.stop_s - front;
            if !l.governs_ego || gap < -0.5 || gap > 80.0 {
                continue;
            }
            let stop = match state {
                LightState::Red => true,
                LightState::Yellow => {
                    let t_line = gap / v.max(0.1);
                    t_line > st.yellow_go_s && v * v / (2.0 * gap.max(0.1)) < 1.5 * st.comfort_decel_mps2
                }
                LightState::Green => false,
            };
            if stop {
                leaders.push(Hazard { gap, closing: v, lead_speed: 0.0, kind: HazardKind::Light });
            }
        }

        // Stop signs: slow to the driver's stop speed at the line, wait, then go.
        for (i, s) in world.stops.iter().enumerate() {
            let gap = s.stop_s - front;
            if self.stops_done[i] || gap > 60.0 {
                continue;
            }
            if gap < -1.0 {
                self.stops_done[i] = true; // drove through without stopping
                continue;
            }
            if gap < 2.5 && v <= st.stop_speed_mps + 0.25 {
                self.stop_wait_s += dt;
                if self.stop_wait_s >= st.stop_dwell_s * (1.0 - (st.stop_speed_mps / 2.5).min(0.9)) {
                    self.stops_done[i] = true;
                    self.stop_wait_s = 0.0;
                    continue;
                }
            }
            let lead = st.stop_speed_mps;
            leaders.push(Hazard { gap, closing: v - lead, lead_speed: lead, kind: HazardKind::StopSign });
        }

        // The end of a lane that must be left.
        if let (Some(m), false) = (world.mandatory, self.mandatory_done) {
            leaders.push(Hazard { gap: m.deadline_s - front, closing: v, lead_speed: 0.0, kind: HazardKind::LaneEnd });
        }
        leaders
    }

    /// Steering: feedforward of the road curvature a little ahead (drivers anticipate their
    /// own lag), plus linearized pure pursuit on the lateral and heading errors towards the
    /// target lane over the preview distance; the hands follow with a lag and the driver's
    /// steering noise rides on top without feeding back.
    pub fn steer(&mut self, world: &World, vp: &VehicleParams, dt: f64, ego: &Ego) -> f64 {
        let st = &self.style;
        let v = ego.state.speed_mps;
        let preview = (v * st.preview_s + 4.0).max(6.0);
        let lag_s = dt * (1.0 / st.steer_smoothing - 1.0);
        let k_ff = world.path.curvature_at(ego.s + v * (lag_s + 0.2));
        let e_d = self.target_d - ego.d;
        let e_h = wrap_pi(world.path.heading_at(ego.s) - ego.state.yaw_rad);
        let want = vp.steer_for_curvature(k_ff + 2.0 * (e_d + preview * e_h) / (preview * preview));
        self.steer = (self.steer + st.steer_smoothing * (want - self.steer)).clamp(-1.0, 1.0);
        (self.steer + self.noise_s).clamp(-1.0, 1.0)
    }

    /// Adds a stop before the crossing path of `a` when the ego would meet it inside the accepted gap.
    fn crossing_conflict(&self, a: &ActorView, ego: &Ego, vp: &VehicleParams, gap: f64, leaders: &mut Vec<Hazard>) {
        let v = ego.state.speed_mps.max(1.0);
        let (lo, hi) = (ego.d - vp.half_width_m - 0.5, ego.d + vp.half_width_m + 0.5);
        let (near, far) = if a.state.vd > 0.0 {
            (lo - a.state.d - a.half_d, hi - a.state.d + a.half_d)
        } else {
            (a.state.d - a.half_d - hi, a.state.d + a.half_d - lo)
        };
        let speed = a.state.vd.abs();
        let (t_in, t_out) = (near / speed, far / speed);
        if t_out < 0.0 {
            return; // already past the ego's path
        }
        let margin = if a.category == ActorKind::Walker { 0.8 * self.gap_acceptance() } else { 0.5 * self.gap_acceptance() };
        let clear = gap.max(0.0) + 2.0 * (vp.half_length_m + a.half_s);
        let (t_arr, t_clear) = if self.anticipates_acceleration {
            let t = |x: f64| time_to_cover(ego.state.speed_mps, self.style.max_accel_mps2, x);
            (t(gap), t(clear))
        } else {
            (gap.max(0.0) / v, clear / v)
        };
        if t_in - margin < t_clear && t_out + 0.3 * margin > t_arr {
            let kind = HazardKind::Crossing { walker: a.category == ActorKind::Walker };
            leaders.push(Hazard { gap, closing: ego.state.speed_mps, lead_speed: 0.0, kind });
        }
    }
}
