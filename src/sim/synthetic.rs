//! The synthetic world: on a dataset converted from a synthetic PDD (its source root holds
//! `synth_truth.json`), a route's scene is rebuilt from synth's settings and simulated again
//! around whoever drives, with synth's own traffic model ([`ClosedLoop`]): flows that follow
//! the ego, crossing actors that wait for it, lights on their schedules, walkers; the expert
//! plans at the simulated ego's state; perception and logging happen around the simulated
//! ego (actors within the logger's radius of it). The drivers' own latent style models are
//! available to drive too ([`SyntheticRoute::driver_model`]).

use super::error::SimError;
use super::obb::Obb;
use super::world::ActorState;
use crate::dataset::Dataset;
use crate::geometry::to_local;
use crate::synth::actors::Motion;
use crate::synth::closed_loop::ClosedLoop;
use crate::synth::driver::Driver as ModelDriver;
use crate::synth::scene::{LightState, World};
use crate::synth::style::Style;
use crate::synth::{SynthConfig, Truth};
use std::path::PathBuf;
use std::sync::Arc;

/// What a synthetic dataset's ground truth says, read once per evaluation.
#[derive(Debug, Clone)]
pub struct SyntheticSource {
    pub truth_path: PathBuf,
    pub settings: SynthConfig,
    /// Each driver's id and latent style, in synth's driver order.
    pub drivers: Vec<(String, Style)>,
}

impl SyntheticSource {
    /// The ground truth of `ds`'s source, or None when the dataset was not converted from a
    /// synthetic PDD (recorded data).
    pub fn of(ds: &Dataset) -> Result<Option<Self>, SimError> {
        let Some(truth_path) = ds.synth_truth() else { return Ok(None) };
        let bytes = std::fs::read(&truth_path).map_err(|e| SimError::Data { path: truth_path.clone(), reason: e.to_string() })?;
        let truth: Truth = serde_json::from_slice(&bytes).map_err(|e| SimError::Data { path: truth_path.clone(), reason: e.to_string() })?;
        let drivers = truth.drivers.into_iter().map(|d| (d.driver_id, d.style)).collect();
        Ok(Some(SyntheticSource { truth_path, settings: truth.settings, drivers }))
    }

    /// Route `route_id`'s world, rebuilt as synth built it.
    pub fn route(&self, route_id: &str) -> Result<SyntheticRoute, SimError> {
        let index = crate::scenarios::ROUTES
            .iter()
            .position(|r| r.route_id == route_id)
            .ok_or_else(|| SimError::Data { path: self.truth_path.clone(), reason: format!("route {route_id} is not one of synth's routes") })?;
        let spec = &crate::scenarios::ROUTES[index];
        let st = &self.settings;
        let world = crate::synth::scene::build(spec, index, st.seed, st.duration_scale);
        Ok(SyntheticRoute {
            route: route_id.into(),
            route_index: index,
            scenario: spec.scenario.into(),
            weather: spec.weather,
            world: Arc::new(world),
            source: self.clone(),
        })
    }
}

/// One route of the synthetic world.
#[derive(Debug, Clone)]
pub struct SyntheticRoute {
    pub route: String,
    pub route_index: usize,
    pub scenario: String,
    pub weather: &'static str,
    pub world: Arc<World>,
    pub source: SyntheticSource,
}

impl SyntheticRoute {
    /// The latent style model of driver `driver_id` with its noise stream for `seed`: the
    /// dataset's own seed reproduces the driver's logged episode.
    pub fn driver_model(&self, driver_id: &str, seed: u64) -> Result<(ModelDriver, f64), SimError> {
        let (index, style) =
            self.source.drivers.iter().enumerate().find(|(_, (id, _))| id == driver_id).map(|(i, (_, s))| (i, s.clone())).ok_or_else(|| {
                SimError::Data { path: self.source.truth_path.clone(), reason: format!("no driver {driver_id} in the ground truth") }
            })?;
        let rng = crate::synth::episode::driver_rng(seed, index, self.route_index);
        let delay = style.reaction_delay_s;
        Ok((ModelDriver::new(style, &self.world, rng), delay))
    }

    /// The closed loop of one episode on this route.
    pub fn start(&self) -> ClosedLoop<'_> {
        ClosedLoop::new(&self.world, &self.source.settings.expert, self.source.settings.fps)
    }
}

/// The actors of the closed loop now as the simulator checks them (boxes, kinds, speeds).
pub fn actor_boxes(cl: &ClosedLoop<'_>) -> Vec<ActorState> {
    cl.world
        .actors
        .iter()
        .zip(cl.actors())
        .map(|(spec, st)| ActorState {
            id: spec.id,
            kind: spec.category,
            obb: Obb { center: st.pos, yaw_rad: st.yaw_rad, half: [spec.extent[0], spec.extent[1]] },
            speed_mps: (st.vel[0] * st.vel[0] + st.vel[1] * st.vel[1]).sqrt(),
            parked: matches!(spec.motion, Motion::Fixed { .. }),
        })
        .collect()
}

/// The lights that govern the ego (id and stop line along the route) and the state of each now.
pub fn governing_lights(world: &World, lights: &[LightState]) -> Vec<(i64, f64, LightState)> {
    world.lights.iter().zip(lights).filter(|(l, _)| l.governs_ego).map(|(l, st)| (l.id, l.stop_s, *st)).collect()
}

/// The route target points of the ego now, in its frame, as synth's logger gives them.
pub fn targets(cl: &ClosedLoop<'_>) -> ([f64; 2], [f64; 2]) {
    let e = cl.ego_view();
    let (a, b) = crate::synth::logger::target_points(cl.world, e.s);
    let local = |p| to_local(p, e.state.pos, e.state.yaw_rad);
    (local(a), local(b))
}

/// How far past its end (m) the lane that a required lane change leaves still counts as a lane:
/// its taper. Synth's drivers and its expert stop with their front at the end until they can
/// change lanes, and then take their centre 5 to 8 m past it before it is nearer the target
/// lane (default demo, R10: 1.3 to 2.2 % of the route).
pub const LANE_END_TAPER_M: f64 = 20.0;

/// From `s` along the route to the end of the lane the ego drives in at `d` across it (m,
/// negative past it), where a required lane change leaves that lane (the lane the route
/// starts in, [`crate::synth::scene::MandatoryLaneChange::deadline_s`]); NaN in every other
/// lane and on routes without one. What a map's lane graph tells a CARLA agent.
pub fn lane_end_m(world: &World, s: f64, d: f64) -> f64 {
    match world.mandatory {
        Some(m) if m.target_d != 0.0 && world.lane_at(d).d == 0.0 => m.deadline_s - s,
        _ => f64::NAN,
    }
}

/// Whether the ego at `d` across the route at `s` is outside the route's lanes: farther than
/// half a lane plus 0.5 m (`OutsideRouteLanesTest.ALLOWED_OUT_DISTANCE`) from every lane
/// centre, in an oncoming lane outside a junction where the scenario does not ask to
/// pass an obstacle through it (the leaderboard switches that check off in those scenarios),
/// or in the lane that a required lane change leaves (a merge, an exit) more than
/// [`LANE_END_TAPER_M`] past its end, where that lane no longer exists.
pub fn outside_lanes(world: &World, s: f64, d: f64) -> bool {
    let lane = world.lane_at(d);
    let half = crate::synth::scene::LANE_WIDTH_M / 2.0 + 0.5;
    let ended = lane_end_m(world, s, d) < -LANE_END_TAPER_M;
    (d - lane.d).abs() > half || (!lane.same_direction && !world.in_junction(s) && world.bypass_d.is_none()) || ended
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenarios::ROUTES;
    use crate::synth::scene::{build, LANE_WIDTH_M};

    #[test]
    fn the_lane_a_merge_leaves_counts_as_outside_past_its_end() {
        for scenario in ["MergerIntoSlowTraffic", "HighwayExit"] {
            let (i, r) = ROUTES.iter().enumerate().find(|(_, r)| r.scenario == scenario).unwrap();
            let w = build(r, i, 1, 1.0);
            let m = w.mandatory.expect("a required lane change");
            // Before the end of the taper, in either lane: inside. Past it: inside only in the
            // target lane, and within half a lane plus 0.5 m of its centre.
            for s in [m.from_s, m.deadline_s - 1.0, m.deadline_s + LANE_END_TAPER_M - 1.0] {
                assert!(!outside_lanes(&w, s, 0.3), "{scenario} at {s}");
                assert!(!outside_lanes(&w, s, m.target_d), "{scenario} at {s}");
            }
            let past = m.deadline_s + LANE_END_TAPER_M + 1.0;
            assert!(outside_lanes(&w, past, 0.0), "{scenario}: the ended lane");
            assert!(outside_lanes(&w, past, 0.4 * m.target_d.signum() * LANE_WIDTH_M), "{scenario}: nearer the ended lane");
            assert!(!outside_lanes(&w, past, m.target_d), "{scenario}: the target lane");
            assert!(!outside_lanes(&w, past, m.target_d - 0.3), "{scenario}: the target lane");
            // The lane end as the ego reads it: ahead in the ended lane, behind past it, none
            // once nearer the target lane.
            assert_eq!(lane_end_m(&w, m.deadline_s - 30.0, 0.4), 30.0);
            assert_eq!(lane_end_m(&w, past, 0.0), -LANE_END_TAPER_M - 1.0);
            assert!(lane_end_m(&w, m.from_s, 0.6 * m.target_d).is_nan());
        }
        // A route without a required lane change: its lane never ends.
        let (i, r) = ROUTES.iter().enumerate().find(|(_, r)| r.scenario == "DynamicObjectCrossing").unwrap();
        let w = build(r, i, 1, 1.0);
        assert!(w.mandatory.is_none());
        assert!(!outside_lanes(&w, w.path.length() - 1.0, 0.0));
        assert!(lane_end_m(&w, 10.0, 0.0).is_nan());
    }
}
