//! The expert logged beside every driver: a stand-in for PDM-Lite, the rule-based planner
//! of carla_garage that the real PDD logs (its controls and its target speed).
//!
//! Its target speed is planned the way PDM-Lite plans it (carla_garage, `team_code/config.py`
//! and the expert's IDM): free flow at `ratio_target_speed_limit` × the speed limit, at most
//! `max_speed_mps`, lower near junctions (`max_speed_in_junction_mps` when a junction is
//! within `junction_lookahead_m`) and where the road's curvature asks for it; under a hazard
//! within PDM-Lite's detection radii (a leader, a crossing conflict, a light to stop for, a
//! stop sign, a walker, a lane's end) it is the speed one short IDM step of `idm.t_bound_s`
//! from the ego's current state reaches, with PDM-Lite's standstill distance and time
//! headway for that kind of hazard.
//! The target thus follows what can be driven now instead of the speed limit.
//!
//! Its controls reach that plan: the same IDM integrated over the control interval gives the
//! speed at the interval's end, and the pedals are those that reach it; lanes and stop signs
//! are handled by the same perception and lane planning as the drivers ([`Driver`]), with the
//! expert's fixed [`Style`].

use super::driver::{ActorHazard, ActorView, Decision, Driver, Ego, Hazard, HazardKind};
use super::scene::{LightState, World};
use super::style::Style;
use crate::error::{ensure, ParamError};
use crate::kinematics::{Idm, Pedals, VehicleParams};
use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// PDM-Lite's speed planning, with carla_garage's values (`team_code/config.py`) as the
/// defaults; the curvature rule is ours (PDM-Lite reads curvature-dependent limits from
/// CARLA's map).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ExpertConfig {
    /// Free-flow target as a fraction of the speed limit (carla_garage's
    /// `ratio_target_speed_limit`: other traffic drives at 70 % of the limit).
    pub ratio_target_speed_limit: f64,
    /// Highest free-flow target (m/s; carla_garage caps at 72 km/h).
    pub max_speed_mps: f64,
    /// Highest target near a junction (m/s; carla_garage's `max_speed_in_junction`, 64 km/h).
    pub max_speed_in_junction_mps: f64,
    /// A junction this close ahead, or under the ego, caps the target (m; carla_garage's
    /// `max_lookahead_to_check_for_junction`, 30 m).
    pub junction_lookahead_m: f64,
    /// Leaders (and every other hazard but lights) count this far ahead (m; carla_garage's
    /// `leading_vehicles_maximum_detection_radius`, 80 m).
    pub detection_radius_m: f64,
    /// Lights count this far ahead (m; carla_garage's `light_radius`, 64 m).
    pub light_radius_m: f64,
    /// The IDM of the hazard step.
    pub idm: ExpertIdm,
}

/// PDM-Lite's IDM (carla_garage's `idm_*` values) and its standstill distance (m) and time
/// headway (s) for each kind of hazard.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ExpertIdm {
    /// Maximum acceleration parameter (m/s²; `idm_maximum_acceleration`).
    pub max_accel_mps2: f64,
    /// Comfortable deceleration above `braking_threshold_mps` (m/s²).
    pub comfort_decel_high_mps2: f64,
    /// Comfortable deceleration at or below `braking_threshold_mps` (m/s²).
    pub comfort_decel_low_mps2: f64,
    /// Speed separating the two decelerations (m/s).
    pub braking_threshold_mps: f64,
    /// Length of the target's IDM step (s; `idm_t_bound`, one CARLA tick at 20 Hz).
    pub t_bound_s: f64,
    /// Leading vehicles: standstill distance (m) and time headway (s).
    pub vehicle: [f64; 2],
    /// Walkers, in the corridor or crossing.
    pub walker: [f64; 2],
    /// Bicycles and other vehicles crossing the route.
    pub crossing_vehicle: [f64; 2],
    /// Lights to stop for.
    pub light: [f64; 2],
    /// Stop signs.
    pub stop_sign: [f64; 2],
    /// Parked cars and props, and a lane's end (PDM-Lite's two-way scenarios).
    pub obstacle: [f64; 2],
}

impl Default for ExpertConfig {
    fn default() -> Self {
        ExpertConfig {
            ratio_target_speed_limit: 0.72,
            max_speed_mps: 72.0 / 3.6,
            max_speed_in_junction_mps: 64.0 / 3.6,
            junction_lookahead_m: 30.0,
            detection_radius_m: 80.0,
            light_radius_m: 64.0,
            idm: ExpertIdm::default(),
        }
    }
}

impl Default for ExpertIdm {
    fn default() -> Self {
        ExpertIdm {
            max_accel_mps2: 24.0,
            comfort_decel_high_mps2: 3.72,
            comfort_decel_low_mps2: 8.7,
            braking_threshold_mps: 6.02,
            t_bound_s: 0.05,
            vehicle: [4.0, 0.25],
            walker: [4.0, 0.1],
            crossing_vehicle: [4.0, 0.25],
            light: [6.0, 0.1],
            stop_sign: [2.0, 0.1],
            obstacle: [2.0, 0.1],
        }
    }
}

impl ExpertConfig {
    /// Checks every parameter, naming the first one out of range.
    pub fn check(&self) -> Result<(), ParamError> {
        let positive = |x: f64| x.is_finite() && x > 0.0;
        ensure(positive(self.ratio_target_speed_limit) && self.ratio_target_speed_limit <= 1.5, "expert.ratio_target_speed_limit", || {
            "must be in (0, 1.5]".into()
        })?;
        ensure(positive(self.max_speed_mps), "expert.max_speed_mps", || format!("must be positive, got {:?}", self.max_speed_mps))?;
        ensure(positive(self.max_speed_in_junction_mps), "expert.max_speed_in_junction_mps", || {
            format!("must be positive, got {:?}", self.max_speed_in_junction_mps)
        })?;
        ensure(self.junction_lookahead_m.is_finite() && self.junction_lookahead_m >= 0.0, "expert.junction_lookahead_m", || {
            "must be 0 or more".into()
        })?;
        ensure(self.detection_radius_m.is_finite() && self.detection_radius_m >= 0.0, "expert.detection_radius_m", || {
            format!("must be 0 or more, got {:?}", self.detection_radius_m)
        })?;
        ensure(self.light_radius_m.is_finite() && self.light_radius_m >= 0.0, "expert.light_radius_m", || {
            format!("must be 0 or more, got {:?}", self.light_radius_m)
        })?;
        let i = &self.idm;
        ensure(positive(i.max_accel_mps2), "expert.idm.max_accel_mps2", || format!("must be positive, got {}", i.max_accel_mps2))?;
        ensure(positive(i.comfort_decel_high_mps2), "expert.idm.comfort_decel_high_mps2", || {
            format!("must be positive, got {}", i.comfort_decel_high_mps2)
        })?;
        ensure(positive(i.comfort_decel_low_mps2), "expert.idm.comfort_decel_low_mps2", || {
            format!("must be positive, got {}", i.comfort_decel_low_mps2)
        })?;
        ensure(i.braking_threshold_mps.is_finite() && i.braking_threshold_mps >= 0.0, "expert.idm.braking_threshold_mps", || {
            "must be 0 or more".into()
        })?;
        ensure(positive(i.t_bound_s) && i.t_bound_s <= 1.0, "expert.idm.t_bound_s", || format!("must be in (0, 1], got {:?}", i.t_bound_s))?;
        for (name, [s0, t]) in [
            ("vehicle", i.vehicle),
            ("walker", i.walker),
            ("crossing_vehicle", i.crossing_vehicle),
            ("light", i.light),
            ("stop_sign", i.stop_sign),
            ("obstacle", i.obstacle),
        ] {
            ensure(s0.is_finite() && s0 >= 0.0 && t.is_finite() && t >= 0.0, &format!("expert.idm.{name}"), || {
                "standstill distance and time headway must be 0 or more".into()
            })?;
        }
        Ok(())
    }

    /// The free-flow target at `s` (m/s) for a road of `limit_mps`, before curvature.
    fn free_target(&self, world: &World, s_front: f64, limit_mps: f64) -> f64 {
        let mut v = (self.ratio_target_speed_limit * limit_mps).min(self.max_speed_mps);
        if let Some((a, b)) = world.junction {
            if s_front + self.junction_lookahead_m >= a && s_front <= b {
                v = v.min(self.max_speed_in_junction_mps);
            }
        }
        v
    }

    /// The IDM at speed `v` wanting `v0`, with the standstill distance and headway of hazard
    /// kind `kind` (free road: none matters).
    fn idm_for(&self, v: f64, v0: f64, kind: Option<HazardKind>) -> Idm {
        let i = &self.idm;
        let [s0, t] = match kind {
            Some(HazardKind::Actor(ActorHazard::Vehicle)) | None => i.vehicle,
            Some(HazardKind::Actor(ActorHazard::Walker) | HazardKind::Crossing { walker: true }) => i.walker,
            Some(HazardKind::Crossing { walker: false }) => i.crossing_vehicle,
            Some(HazardKind::Light) => i.light,
            Some(HazardKind::StopSign) => i.stop_sign,
            Some(HazardKind::Actor(ActorHazard::Obstacle) | HazardKind::LaneEnd) => i.obstacle,
        };
        let b = if v > i.braking_threshold_mps { i.comfort_decel_high_mps2 } else { i.comfort_decel_low_mps2 };
        Idm { desired_speed_mps: v0, time_headway_s: t, max_accel_mps2: i.max_accel_mps2, comfort_decel_mps2: b, min_gap_m: s0 }
    }

    /// Whether hazard `h` is near enough to plan for.
    fn relevant(&self, h: &Hazard) -> bool {
        h.gap <= if h.kind == HazardKind::Light { self.light_radius_m } else { self.detection_radius_m }
    }
}

/// The expert of one episode: its memory of lanes and stop signs, and its planner.
#[derive(Debug, Clone)]
pub struct Expert {
    driver: Driver,
    config: ExpertConfig,
}

impl Expert {
    pub fn new(config: &ExpertConfig, world: &World) -> Self {
        Expert { driver: Driver::new(Style::expert(), world, Rng::stream(0, &[2])).anticipating_acceleration(), config: config.clone() }
    }

    /// Plans the target speed at the ego's state `ego` and the controls that reach it over
    /// the next `dt` seconds.
    #[allow(clippy::too_many_arguments)]
    pub fn decide(&mut self, world: &World, vp: &VehicleParams, dt: f64, ego: &Ego, views: &[ActorView], lights: &[LightState]) -> Decision {
        let c = &self.config;
        let v = ego.state.speed_mps.max(0.0);
        let cruise = c.free_target(world, ego.s + vp.half_length_m, world.speed_limit_kmh / 3.6);
        let v0 = self.driver.curve_speed(world, ego, cruise);
        self.driver.plan_lanes(world, views, ego, vp, cruise, dt);
        let hazards = self.driver.hazards(world, vp, dt, ego, views, lights);
        let relevant: Vec<&Hazard> = hazards.iter().filter(|h| c.relevant(h)).collect();
        let step = |horizon: f64, h: Option<&Hazard>| c.idm_for(v, v0, h.map(|h| h.kind)).speed_after(v, h.map(|h| (h.gap, h.lead_speed)), horizon);
        let target = relevant.iter().map(|h| step(c.idm.t_bound_s, Some(h))).fold(v0, f64::min);
        // The plan over the interval: the free-road IDM towards v0, or the most restrictive hazard's.
        let plan = relevant.iter().map(|h| step(dt, Some(h))).fold(step(dt, None), f64::min);
        let a = ((plan - v) / dt).clamp(-vp.max_decel_mps2, vp.max_accel_mps2);
        let (throttle, brake) = if v < 0.05 && plan < 0.05 { (0.0, 1.0) } else { vp.pedals_for_accel(a, v) };
        let steer = self.driver.steer(world, vp, dt, ego);
        Decision { pedals: Pedals { throttle, brake, steer }, target_speed: target.max(0.0) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_pass_their_check_and_a_bad_value_is_named() {
        ExpertConfig::default().check().unwrap();
        let mut c = ExpertConfig::default();
        c.idm.light = [-1.0, 0.1];
        assert_eq!(c.check().unwrap_err().field, "expert.idm.light");
    }

    #[test]
    fn hazards_count_within_pdm_lites_detection_radii() {
        let c = ExpertConfig::default();
        let h = |gap, kind| Hazard { gap, closing: 0.0, lead_speed: 0.0, kind };
        assert!(c.relevant(&h(64.0, HazardKind::Light)) && !c.relevant(&h(65.0, HazardKind::Light)));
        let car = HazardKind::Actor(ActorHazard::Vehicle);
        assert!(c.relevant(&h(80.0, car)) && !c.relevant(&h(81.0, car)));
    }
}
