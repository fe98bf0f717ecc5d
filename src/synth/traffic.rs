//! The actors of a synthetic route over an episode: when their scripted motions start
//! (triggers: always, at a time, or when the ego comes near), where they are at each frame
//! (scripted in closed form, or moved by the reactive traffic model), and the history of
//! their states for a driver's delayed perception. Lane-following vehicles follow the
//! nearest vehicle ahead in their lane, the ego included, with IDM; crossing actors wait
//! while the ego stands in their way. Whoever drives the ego, the actors react to it.

use super::actors::{ActorState, Motion, Trigger};
use super::scene::World;
use crate::kinematics::{Idm, VehicleParams};

/// The actors' state over an episode.
pub struct Traffic<'w> {
    world: &'w World,
    /// When each actor's scripted motion starts (None: not yet triggered).
    triggers: Vec<Option<f64>>,
    /// Lane-following and crossing actors: (position, speed) along their motion.
    traffic: Vec<Option<(f64, f64)>>,
    /// Every frame's states so far.
    pub history: Vec<Vec<ActorState>>,
}

impl<'w> Traffic<'w> {
    /// The actors at the start: triggers that fire at a time set, the others waiting; every
    /// reactive actor at its start.
    pub fn new(world: &'w World) -> Self {
        let triggers = world
            .actors
            .iter()
            .map(|a| match a.trigger {
                Trigger::Always => Some(0.0),
                Trigger::Time(t) => Some(t),
                Trigger::EgoWithin { .. } => None,
            })
            .collect();
        // Lane-following traffic (IDM) and crossing actors react to the ego; parked cars and
        // cut-ins are scripted in closed form.
        let traffic = world
            .actors
            .iter()
            .map(|a| match a.motion {
                Motion::Lane { s0, .. } => Some((s0, 0.0)),
                Motion::Cross { .. } => Some((0.0, 0.0)),
                _ => None,
            })
            .collect();
        Traffic { world, triggers, traffic, history: Vec::new() }
    }

    /// Fires the triggers of the actors the ego (its front at `s_front`, at `ego_speed_mps`)
    /// comes near at time `t`: within their distance, or within 2.6 s at the ego's speed, so
    /// that scenarios stay urgent but avoidable for fast drivers too.
    pub fn trigger(&mut self, t: f64, s_front: f64, ego_speed_mps: f64) {
        for (a, trig) in self.world.actors.iter().zip(self.triggers.iter_mut()) {
            if let (None, Trigger::EgoWithin { gap_m, delay_s }) = (*trig, a.trigger) {
                if a.anchor_s() - s_front < gap_m.max(2.6 * ego_speed_mps) {
                    *trig = Some(t + delay_s);
                }
            }
        }
    }

    /// Every actor's state at time `t`, also kept in [`Traffic::history`].
    pub fn states(&mut self, t: f64) -> Vec<ActorState> {
        let path = &self.world.path;
        let now: Vec<ActorState> = self
            .world
            .actors
            .iter()
            .zip(&self.triggers)
            .zip(&self.traffic)
            .map(|((a, trig), tr)| match tr {
                Some((x, v)) if matches!(a.motion, Motion::Cross { .. }) => a.cross_state(path, *x, *v, trig.is_some_and(|tt| t >= tt)),
                Some((s_a, v_a)) => a.lane_state(path, *s_a, *v_a, trig.is_some_and(|tt| t >= tt)),
                None => a.state(path, t, *trig),
            })
            .collect();
        self.history.push(now.clone());
        now
    }

    /// Advances the reactive actors by `dt` from their states `now` at time `t`, the ego at
    /// `(ego_s, ego_d)` with speed `ego_v`: each triggered vehicle follows the nearest vehicle
    /// ahead in its lane, the ego included, with IDM; a crossing actor waits while the ego
    /// stands in its way.
    pub fn step(&mut self, vp: &VehicleParams, now: &[ActorState], ego_s: f64, ego_d: f64, ego_v: f64, t: f64, dt: f64) {
        for i in 0..self.traffic.len() {
            if !self.triggers[i].is_some_and(|tt| t >= tt) {
                continue;
            }
            if let (Some((moved, _)), Motion::Cross { s, d0, d1, speed }) = (self.traffic[i], self.world.actors[i].motion) {
                // Crossing actors wait while the ego stands in their way.
                let dir = (d1 - d0).signum();
                let (half_len, half_wid) = (self.world.actors[i].extent[0], self.world.actors[i].extent[1]);
                let d_now = d0 + dir * moved;
                let ahead = (ego_d - d_now) * dir - half_len - vp.half_width_m;
                let in_strip = (ego_s - s).abs() < vp.half_length_m + half_wid + 0.5;
                let blocked = in_strip && ahead > -1.0 && ahead < speed.abs() * 1.2 + 1.5;
                let v = if blocked || moved >= (d1 - d0).abs() { 0.0 } else { speed.abs() };
                self.traffic[i] = Some((moved + v * dt, v));
                continue;
            }
            let (Some((s_a, v_a)), Motion::Lane { d, speed, .. }) = (self.traffic[i], self.world.actors[i].motion) else { continue };
            let dir = speed.signum();
            let half = self.world.actors[i].extent[0];
            let hw = self.world.actors[i].extent[1];
            let mut leader: Option<(f64, f64)> = None;
            let mut consider = |s_b: f64, d_b: f64, v_b: f64, half_b: f64, hw_b: f64| {
                let ahead = (s_b - s_a) * dir;
                if ahead > 0.0 && (d_b - d).abs() < hw + hw_b + 0.2 {
                    let gap = ahead - half - half_b;
                    if leader.is_none_or(|(g, _)| gap < g) {
                        leader = Some((gap, v_a.abs() - v_b * dir));
                    }
                }
            };
            consider(ego_s, ego_d, ego_v, vp.half_length_m, vp.half_width_m);
            for (j, (st, spec)) in now.iter().zip(&self.world.actors).enumerate() {
                if j != i {
                    let (hs, hd) = spec.footprint(st.yaw_rad - self.world.path.heading_at(st.s));
                    consider(st.s, st.d, st.vs, hs, hd);
                }
            }
            let idm = Idm { desired_speed_mps: speed.abs(), time_headway_s: 1.2, max_accel_mps2: 2.0, comfort_decel_mps2: 3.0, min_gap_m: 2.0 };
            let a = idm.accel(v_a.abs(), leader.map(|(g, c)| (g.max(0.1), c))).clamp(-7.0, 2.0);
            let v = (v_a.abs() + a * dt).max(0.0);
            self.traffic[i] = Some((s_a + dir * 0.5 * (v_a.abs() + v) * dt, dir * v));
        }
    }
}
