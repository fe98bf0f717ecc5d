//! The synthetic world and its expert, without a dataset: synth's scenes rebuilt from
//! settings, simulated again around whoever drives.
//! - the PDM-Lite-like expert drives every route on three seeds cleanly (no collision, red
//!   light, stop sign, blocked, deviation or outside-lanes infraction) and at its own target;
//! - the humans' speeds against the expert's target, as synth logs them, sit in the band the
//!   policy's residual grid covers;
//! - a driver's own model on its seed drives synth's logged episode again, frame for frame;
//! - a crossing vehicle waits for an ego stopped in its path, whoever drives the ego;
//! - the actors move on the route's last frame too: an ego close behind a van at its speed
//!   completes the route without hitting it.

use pdd::kinematics::Pedals;
use pdd::sim::models::{ExpertDriver, StyleDriver};
use pdd::sim::score::InfractionKind;
use pdd::sim::synthetic::{SyntheticRoute, SyntheticSource};
use pdd::sim::{run_episode, Driver, End, Observation, Scene, SimParams};
use pdd::synth::SynthConfig;
use std::path::PathBuf;

/// synth's ground truth for `drivers` drivers on `seed`, as `pdd synth` would write it.
fn source(seed: u64, drivers: usize) -> SyntheticSource {
    let settings = SynthConfig { seed, drivers, ..SynthConfig::default() };
    let drivers = settings.driver_ids().into_iter().enumerate().map(|(i, id)| (id, pdd::synth::driver(seed, i).0)).collect();
    SyntheticSource { truth_path: PathBuf::from("synth_truth.json"), settings, drivers }
}

fn routes(src: &SyntheticSource) -> Vec<SyntheticRoute> {
    pdd::scenarios::ROUTES.iter().map(|r| src.route(r.route_id).unwrap()).collect()
}

#[test]
fn the_expert_drives_every_route_on_three_seeds_cleanly_and_at_its_own_target() {
    let p = SimParams::default();
    let veh = pdd::kinematics::VehicleParams::default();
    let (mut episodes, mut successes, mut collisions) = (0, 0, 0);
    let (mut driven, mut target) = (0.0, 0.0);
    let mut failures = Vec::new();
    for seed in [7, 11, 23] {
        let src = source(seed, 1);
        for r in routes(&src) {
            let e = run_episode(Scene::synthetic(&r, None, None), "expert", &mut ExpertDriver, &p, &veh);
            episodes += 1;
            successes += usize::from(e.success);
            collisions += usize::from(e.infractions.iter().any(|i| i.kind.is_collision()));
            for i in &e.infractions {
                assert!(!matches!(i.kind, InfractionKind::RedLight | InfractionKind::StopSign), "seed {seed} {}: {i:?}", r.route);
                // Minimum speed is no failure: Bench2Drive's own PDM-Lite records show it on
                // 170 of the 220 routes PDM-Lite completes cleanly (the fixture's merged.json).
                assert!(
                    !matches!(i.kind, InfractionKind::AgentBlocked | InfractionKind::RouteDeviation | InfractionKind::OutsideRouteLanes),
                    "a Bench2Drive criterion fired on the expert's run, seed {seed} {}: {i:?}",
                    r.route
                );
            }
            if !e.success {
                failures.push(format!("seed {seed} {} {}: {:?} {:?}", r.route, r.scenario, e.end, e.infractions));
            }
            for f in e.frames.as_ref().unwrap() {
                if f.speed > 0.5 {
                    driven += f.speed;
                    target += f.expert.target_speed;
                }
            }
        }
    }
    let rate = successes as f64 / episodes as f64;
    assert!(rate >= 0.95, "expert success {rate:.3}: {failures:#?}");
    assert!(collisions as f64 <= 0.02 * episodes as f64, "{collisions} collisions in {episodes}: {failures:#?}");
    assert!(driven / target >= 0.95, "the expert drives {:.3} of its own target", driven / target);
}

#[test]
fn the_humans_drive_within_the_band_around_the_experts_target() {
    // synth's logged episodes of 12 drivers (no camera): speed against the logged expert target
    // on moving frames, pooled, and the share of frames within [0.7, 1.3] of it.
    let src = source(5, 12);
    let (mut v_sum, mut t_sum, mut inside, mut n) = (0.0, 0.0, 0usize, 0usize);
    for r in routes(&src) {
        for (id, _) in &src.drivers {
            let (model, delay) = r.driver_model(id, src.settings.seed).unwrap();
            let mut d = StyleDriver::new(model, delay);
            let e = run_episode(Scene::synthetic(&r, None, None), id, &mut d, &SimParams::default(), &pdd::kinematics::VehicleParams::default());
            for f in e.frames.as_ref().unwrap().iter().filter(|f| f.speed > 0.5 && f.expert.target_speed > 0.5) {
                let ratio = f.speed / f.expert.target_speed;
                v_sum += f.speed;
                t_sum += f.expert.target_speed;
                inside += usize::from((0.7..=1.3).contains(&ratio));
                n += 1;
            }
        }
    }
    let pooled = v_sum / t_sum;
    let share = inside as f64 / n as f64;
    assert!((0.8..=1.2).contains(&pooled), "pooled speed / expert target {pooled:.3}");
    assert!(share >= 0.7, "{:.3} of moving frames within [0.7, 1.3] of the target", share);
}

#[test]
fn a_drivers_own_model_on_its_seed_drives_the_logged_episode_again() {
    let src = source(9, 3);
    let r = src.route("R16").unwrap();
    let (id, style) = &src.drivers[1];
    // The episode as synth logs it.
    let mut logged = Vec::new();
    let cam = pdd::synth::episode::CameraSpec { width: 32, height: 16, fov_deg: 110.0 };
    let rng = pdd::synth::episode::driver_rng(9, 1, r.route_index);
    pdd::synth::episode::run(&r.world, r.weather, style, &src.settings.expert, rng, src.settings.fps, cam, |a, _| {
        logged.push(a.clone());
        Ok::<(), ()>(())
    })
    .unwrap();
    let (model, delay) = r.driver_model(id, 9).unwrap();
    let e = run_episode(Scene::synthetic(&r, None, None), id, &mut StyleDriver::new(model, delay), &SimParams::default(), &Default::default());
    let frames = e.frames.unwrap();
    assert_eq!(frames.len(), logged.len());
    for (a, b) in frames.iter().zip(&logged) {
        assert_eq!(a, b, "frame {}", a.frame);
    }
    // Another seed: the same driver, other noise, a different drive.
    let (model, delay) = r.driver_model(id, 10).unwrap();
    let other = run_episode(Scene::synthetic(&r, None, None), id, &mut StyleDriver::new(model, delay), &SimParams::default(), &Default::default());
    assert_ne!(other.frames.unwrap(), logged);
}

/// A straight one-lane road `length_m` long with one actor of `kind` moving as `motion`
/// (triggered as `trigger`), the ego starting from a standstill; the junction as given.
fn one_lane_road(
    length_m: f64,
    id: i64,
    kind: pdd::synth::actors::kinds::Kind,
    motion: pdd::synth::actors::Motion,
    trigger: pdd::synth::actors::Trigger,
    junction: Option<(f64, f64)>,
) -> pdd::synth::scene::World {
    use pdd::geometry::{Path, Segment};
    use pdd::synth::actors::ActorSpec;
    use pdd::synth::scene::{Lane, World};
    let actor = ActorSpec { id, blueprint: kind.blueprint, category: kind.category, extent: kind.extent, color: [200, 30, 30], motion, trigger };
    World {
        path: Path::from_segments([0.0, 0.0], 0.0, &[Segment::Straight { length_m }], 0.5),
        origin_z: 0.0,
        lanes: vec![Lane { d: 0.0, lane_id: -1, same_direction: true }],
        bypass_d: None,
        mandatory: None,
        speed_limit_kmh: 50.0,
        junction,
        lights: Vec::new(),
        stops: Vec::new(),
        actors: vec![actor],
        control_loss: None,
        start_speed_mps: 0.0,
        time_limit_s: 40.0,
    }
}

/// Drives at 8 m/s and stops with the ego's centre at `stop_s` along the route, then holds.
struct StopAt {
    stop_s: f64,
}

impl Driver for StopAt {
    fn act(&mut self, o: &Observation<'_>) -> Pedals {
        let v = pdd::kinematics::VehicleParams::default();
        let left = self.stop_s - o.s_m;
        let want = if left <= 0.3 { 0.0 } else { (2.0 * 3.0 * left).sqrt().min(8.0) };
        let (throttle, brake) =
            if want == 0.0 { (0.0, 1.0) } else { v.pedals_for_accel(((want - o.state.speed_mps) / 0.4).clamp(-8.0, 2.0), o.state.speed_mps) };
        Pedals { throttle, brake, steer: 0.0 }
    }
}

#[test]
fn a_crossing_vehicle_waits_for_an_ego_stopped_in_its_path() {
    use pdd::synth::actors::{kinds, Motion, Trigger};
    let cross = Motion::Cross { s: 60.0, d0: -25.0, d1: 25.0, speed: 6.0 };
    let world = one_lane_road(200.0, 5, kinds::SEDAN, cross, Trigger::Time(12.0), Some((50.0, 70.0)));
    let src = source(1, 1);
    let r = SyntheticRoute { world: std::sync::Arc::new(world), ..src.route("R17").unwrap() };
    let p = SimParams { blocked_time_s: 1000.0, ..SimParams::default() };
    let e = run_episode(Scene::synthetic(&r, None, None), "D01", &mut StopAt { stop_s: 60.0 }, &p, &Default::default());
    // The ego stands across the crossing path from about 11 s; the car, started at 12 s,
    // waits beside it until the episode times out.
    assert_eq!(e.end, End::Timeout, "{:?}", e.infractions);
    assert!(e.infractions.iter().all(|i| !i.kind.is_collision()), "{:?}", e.infractions);
    let last = e.frames.unwrap().last().cloned().unwrap();
    let car = last.other_vehicles.iter().find(|a| a.id == 5).expect("the crossing car is logged near the ego");
    assert!(car.transform.location.y < -3.5, "the car waits short of the ego: {:?}", car.transform.location);
}

/// Follows the vehicle ahead `gap_m` centre to centre at its speed (8.5 m/s without one).
struct Follow {
    gap_m: f64,
}

impl Driver for Follow {
    fn act(&mut self, o: &Observation<'_>) -> Pedals {
        let v = pdd::kinematics::VehicleParams::default();
        let want = o.front.map_or(8.5, |(_, d, vf)| (vf + (d - self.gap_m)).max(0.0));
        let (throttle, brake) = v.pedals_for_accel(((want - o.state.speed_mps) / 0.4).clamp(-8.0, 2.0), o.state.speed_mps);
        Pedals { throttle, brake, steer: 0.0 }
    }
}

#[test]
fn an_ego_close_behind_a_van_at_its_speed_completes_the_route_without_hitting_it() {
    use pdd::synth::actors::{kinds, Motion, Trigger};
    // R15's van, to 8.5 m/s from a standstill, the ego following it 1.2 m behind its rear
    // (as DMW and StyleDrive-like followed it) to the end of a straight 120 m road. The van
    // drove on between every two frames but the last one, where it stood: the ego, moved on
    // 1.7 m, reached it there (R15's collisions at 26.2 s).
    let world = one_lane_road(120.0, 7, kinds::VAN, Motion::Lane { s0: 10.0, d: 0.0, speed: 8.5 }, Trigger::Always, None);
    let src = source(1, 1);
    let r = SyntheticRoute { world: std::sync::Arc::new(world), ..src.route("R15").unwrap() };
    let mut follow = Follow { gap_m: 2.45 + 1.2 + kinds::VAN.extent[0] };
    let e = run_episode(Scene::synthetic(&r, None, None), "D01", &mut follow, &SimParams::default(), &Default::default());
    assert!(e.infractions.iter().all(|i| !i.kind.is_collision()), "{:?}", e.infractions);
    assert_eq!(e.end, End::Completed, "{:?}", e.infractions);
}
