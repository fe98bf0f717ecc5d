//! The actors of a synthetic route over an episode: when their scripted motions start
//! (triggers: always, at a time, or when the ego comes near), where they are at each frame
//! (scripted in closed form, or moved by the reactive traffic model), and the history of
//! their states for a driver's delayed perception. Lane-following vehicles follow the
//! nearest vehicle ahead in their lane, the ego included, with IDM; crossing actors wait
//! while the ego stands in their way. Whoever drives the ego, the actors react to it.

use super::actors::{turned_footprint, ActorState, Motion, Trigger};
use super::scene::World;
use crate::kinematics::{Idm, VehicleParams};

/// The ego as the traffic sees it: its place on the route (m along, m across), its speed
/// (m/s) and its body's yaw against the route's heading there (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EgoOnRoute {
    pub s: f64,
    pub d: f64,
    pub speed_mps: f64,
    pub yaw_rel_rad: f64,
}

impl EgoOnRoute {
    /// Half length and half width of the ego's footprint in the route frame (its box turned
    /// by `yaw_rel_rad`, as an actor's is).
    pub fn footprint(&self, vp: &VehicleParams) -> (f64, f64) {
        turned_footprint(vp.half_length_m, vp.half_width_m, self.yaw_rel_rad)
    }
}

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

    /// Advances the reactive actors by `dt` from their states `now` at time `t`, the ego as
    /// `ego` says: each triggered vehicle follows the nearest vehicle ahead in its lane, the
    /// ego included, with IDM; a crossing actor waits while the ego stands in its way. The
    /// ego's box is turned by its yaw against the route, as every other actor's is: an ego
    /// standing angled into the next lane is in that lane's way.
    pub fn step(&mut self, vp: &VehicleParams, now: &[ActorState], ego: &EgoOnRoute, t: f64, dt: f64) {
        let (ego_s, ego_d) = (ego.s, ego.d);
        let (ego_half_len, ego_half_wid) = ego.footprint(vp);
        let ego_v = ego.speed_mps * ego.yaw_rel_rad.cos();
        for i in 0..self.traffic.len() {
            if !self.triggers[i].is_some_and(|tt| t >= tt) {
                continue;
            }
            if let (Some((moved, _)), Motion::Cross { s, d0, d1, speed }) = (self.traffic[i], self.world.actors[i].motion) {
                // Crossing actors wait while the ego stands in their way.
                let dir = (d1 - d0).signum();
                let (half_len, half_wid) = (self.world.actors[i].extent[0], self.world.actors[i].extent[1]);
                let d_now = d0 + dir * moved;
                let ahead = (ego_d - d_now) * dir - half_len - ego_half_wid;
                let in_strip = (ego_s - s).abs() < ego_half_len + half_wid + 0.5;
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
            consider(ego_s, ego_d, ego_v, ego_half_len, ego_half_wid);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::actors::{kinds, ActorSpec};
    use crate::synth::scene::build;

    /// A car of the next lane coming from behind an ego that stands with its centre 2.6 m
    /// across from that lane's centre, turned by `yaw_rel` against the road (R03's road,
    /// its actors replaced by the car). Returns the ego's rear minus the car's front along
    /// the route after 20 s (negative: the car drove into or past the ego's place).
    fn car_behind_an_ego_turned_by(yaw_rel: f64) -> f64 {
        let route = crate::scenarios::ROUTES.iter().position(|r| r.route_id == "R03").expect("R03 is a route");
        let mut world = build(&crate::scenarios::ROUTES[route], route, 1, 1.0);
        let car = kinds::SEDAN;
        let lane_d = -3.5;
        world.actors = vec![ActorSpec {
            id: 1,
            blueprint: car.blueprint,
            category: car.category,
            extent: car.extent,
            color: [0, 0, 0],
            motion: Motion::Lane { s0: 20.0, d: lane_d, speed: 9.0 },
            trigger: Trigger::Always,
        }];
        let vp = VehicleParams::default();
        let ego = EgoOnRoute { s: 80.0, d: lane_d + 2.6, speed_mps: 0.0, yaw_rel_rad: yaw_rel };
        let mut traffic = Traffic::new(&world);
        let mut t = 0.0;
        let mut now = traffic.states(t);
        for _ in 0..100 {
            traffic.step(&vp, &now, &ego, t, 0.2);
            t += 0.2;
            now = traffic.states(t);
        }
        let (ego_half_len, _) = ego.footprint(&vp);
        (ego.s - ego_half_len) - (now[0].s + car.extent[0])
    }

    #[test]
    fn the_next_lane_brakes_for_an_ego_standing_angled_into_it() {
        // Straight, the ego's half width and the car's (1.05 m each) leave 0.5 m between
        // them: the car drives past.
        assert!(car_behind_an_ego_turned_by(0.0) < -10.0);
        // Turned 24° (as the policy stood steering round R03's cones), its corner reaches
        // 1.9 m across: the car stops behind it, as IDM's 2 m minimum gap says.
        let gap = car_behind_an_ego_turned_by(0.41);
        assert!((0.5..4.0).contains(&gap), "gap {gap}");
        assert_eq!(car_behind_an_ego_turned_by(-0.41), gap, "either way round");
    }
}
