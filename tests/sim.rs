//! The closed-loop simulator on hand-made routes (kinematics against analytic cases, a
//! scripted crash into a stopped car, red lights and stop signs, the timeout) and on a
//! synthetic PDD (replaying the logged controls reproduces the logged trajectory).

mod common;

use common::{hidden, make_raw};
use pdd::convert::{self, ConvertParams};
use pdd::dataset::Dataset;
use pdd::geometry::Path;
use pdd::kinematics::{Pedals, VehicleParams};
use pdd::record::ActorKind;
use pdd::sim::obb::Obb;
use pdd::sim::reactive::IdmParams;
use pdd::sim::score::InfractionKind;
use pdd::sim::world::{self, ActorState, Light, LoggedFrame, LoggedRoute, StopSign};
use pdd::sim::{simulate, Driver, End, Observation, ReplayDriver, SimParams};
use pdd::synth::scene::LightState;

/// A straight route along +x of `length` m logged at 5 Hz for `seconds`, optionally with a
/// parked car ahead.
fn straight(length: f64, seconds: f64, parked_at: Option<f64>) -> LoggedRoute {
    let n = (seconds / 0.2) as usize + 1;
    let frames: Vec<LoggedFrame> = (0..n)
        .map(|i| {
            let x = length * i as f64 / (n - 1) as f64;
            LoggedFrame {
                frame: i as i64,
                t_s: i as f64 * 0.2,
                pos: [x, 0.0],
                yaw_rad: 0.0,
                speed_mps: 10.0,
                pedals: Pedals::default(),
                s_m: x,
                speed_limit_kmh: 50.0,
                expert_target_mps: 10.0,
                target_point: [10.0, 0.0],
                target_point_next: [20.0, 0.0],
                is_junction: 0.0,
            }
        })
        .collect();
    let car = parked_at.map(|x| ActorState {
        id: 7,
        kind: ActorKind::Vehicle,
        obb: Obb { center: [x, 0.0], yaw_rad: 0.0, half: [2.3, 1.0] },
        speed_mps: 0.0,
        parked: true,
    });
    LoggedRoute {
        driver: "D01".into(),
        route: "R01".into(),
        scenario: "Accident".into(),
        dt_s: 0.2,
        path: Path::from_points(&frames.iter().map(|f| f.pos).collect::<Vec<_>>(), 0.0, 0.5),
        actors: vec![car.into_iter().collect(); n],
        frames,
        lights: Vec::new(),
        stop_signs: Vec::new(),
    }
}

/// Holds a speed with the inverse powertrain, a fixed steer, and optionally stops before `stop_at`.
struct Scripted {
    speed: f64,
    steer: f64,
    stop_at: Option<f64>,
}

impl Driver for Scripted {
    fn act(&mut self, o: &Observation<'_>) -> Pedals {
        let v = VehicleParams::default();
        let target = match self.stop_at {
            Some(x) if o.s_m + v.half_length_m > x - 8.0 && o.s_m + v.half_length_m < x && o.t_s < 20.0 => 0.0,
            _ => self.speed,
        };
        let (throttle, brake) = v.pedals_for_accel(((target - o.state.speed_mps) / 0.5).clamp(-8.0, 3.0), o.state.speed_mps);
        Pedals { throttle, brake, steer: self.steer }
    }
}

#[test]
fn kinematics_follow_analytic_cases() {
    let veh = VehicleParams::default();
    // Holding 10 m/s straight: x grows by 10 m/s, completion when the path ends.
    let r = straight(200.0, 40.0, None);
    let e = simulate(&r, &mut Scripted { speed: 10.0, steer: 0.0, stop_at: None }, &SimParams::default(), &veh);
    assert_eq!(e.end, End::Completed);
    assert!(e.infractions.is_empty() && e.success && e.driving_score == 1.0);
    let at = |t: f64| e.trace.iter().find(|row| (row.t_s - t).abs() < 1e-9).unwrap();
    assert!((at(10.0).x_m - 100.0).abs() < 0.05 && at(10.0).y_m.abs() < 1e-9, "{:?}", at(10.0));
    // A constant steer at constant speed: yaw rate v / L * tan(δ), radius v / ω.
    let steer = 0.05;
    let e = simulate(
        &r,
        &mut Scripted { speed: 10.0, steer, stop_at: None },
        &SimParams { timeout_margin_s: 0.0, timeout_factor: 0.25, offroad_max_m: 1000.0, offroad_min_m: 500.0, ..SimParams::default() },
        &veh,
    );
    let w = 10.0 / veh.wheelbase_m * veh.wheel_angle(steer).tan();
    let row = *e.trace.iter().find(|row| (row.t_s - 6.0).abs() < 1e-9).unwrap();
    assert!((row.yaw_rad - w * 6.0).abs() < 0.01, "yaw {} vs {}", row.yaw_rad, w * 6.0);
    let radius = 10.0 / w;
    let (cx, cy) = (0.0, radius);
    assert!((((row.x_m - cx).powi(2) + (row.y_m - cy).powi(2)).sqrt() - radius).abs() < 0.1, "off the circle: {row:?}");
    assert_eq!(e.end, End::Timeout);
    assert!(e.infractions.iter().any(|i| i.kind == InfractionKind::Timeout));
    // The circle also leaves the route's lanes (Bench2Drive's share-of-the-route multiplier).
    let outside = e.infractions.iter().find(|i| i.kind == InfractionKind::OutsideRouteLanes).map_or(1.0, |i| i.penalty);
    assert!((e.driving_score - e.route_completion * 0.7 * outside).abs() < 1e-12);
}

#[test]
fn driving_into_a_stopped_car_ends_the_episode_with_the_vehicle_penalty() {
    let r = straight(200.0, 30.0, Some(60.0));
    let e = simulate(&r, &mut Scripted { speed: 12.0, steer: 0.0, stop_at: None }, &SimParams::default(), &VehicleParams::default());
    assert_eq!(e.end, End::Collision);
    assert_eq!(e.infractions.len(), 1);
    assert_eq!((e.infractions[0].kind, e.infractions[0].with_id), (InfractionKind::CollisionVehicle, Some(7)));
    // Bumper to bumper at about 60 - 2.3 - 2.45 m from the start.
    let last = e.trace.last().unwrap();
    assert!(last.x_m > 60.0 - 2.3 - 2.45 - 0.5 && last.x_m < 60.0 - 2.3 - 2.45 + 2.5, "{last:?}");
    assert!((e.route_completion - last.s_m / r.path.length()).abs() < 0.01);
    assert!((e.driving_score - e.route_completion * 0.6).abs() < 1e-12 && !e.success);
    // The car was the front vehicle on the way, at its centre distance.
    let seen = e.trace.iter().find(|row| row.front.is_some()).unwrap();
    assert_eq!(seen.front.unwrap().0, 7);
    // A pedestrian or a cone there gives their penalties.
    for (cat, kind, pen) in
        [(ActorKind::Walker, InfractionKind::CollisionPedestrian, 0.5), (ActorKind::Static, InfractionKind::CollisionStatic, 0.65)]
    {
        let mut r2 = r.clone();
        r2.actors.iter_mut().for_each(|a| a[0].kind = cat);
        let e = simulate(&r2, &mut Scripted { speed: 12.0, steer: 0.0, stop_at: None }, &SimParams::default(), &VehicleParams::default());
        assert_eq!(e.infractions[0].kind, kind);
        assert!((e.driving_score - e.route_completion * pen).abs() < 1e-12);
    }
}

#[test]
fn red_lights_and_unstopped_stop_signs_are_infractions() {
    let mut r = straight(150.0, 30.0, None);
    let n = r.frames.len();
    // Red for the first 20 s at 50 m; a stop sign at 100 m.
    r.lights.push(Light {
        id: 3,
        s_stop_m: 50.0,
        state: (0..n).map(|i| if (i as f64) * 0.2 < 20.0 { LightState::Red } else { LightState::Green }).collect(),
    });
    r.stop_signs.push(StopSign { id: 4, s_stop_m: 100.0 });
    let e = simulate(&r, &mut Scripted { speed: 10.0, steer: 0.0, stop_at: None }, &SimParams::default(), &VehicleParams::default());
    let kinds: Vec<_> = e.infractions.iter().map(|i| (i.kind, i.with_id)).collect();
    assert_eq!(kinds, [(InfractionKind::RedLight, Some(3)), (InfractionKind::StopSign, Some(4))]);
    assert_eq!(e.end, End::Completed);
    assert!((e.driving_score - 0.7 * 0.8).abs() < 1e-12 && !e.success);
    // Stopping at the sign clears it; the light crossed after it turned green is fine.
    let mut r2 = r.clone();
    r2.lights[0].state = vec![LightState::Green; n];
    let e = simulate(&r2, &mut Scripted { speed: 10.0, steer: 0.0, stop_at: Some(100.0) }, &SimParams::default(), &VehicleParams::default());
    assert!(e.infractions.is_empty(), "{:?}", e.infractions);
    assert!(e.success);
}

#[test]
fn replaying_the_logged_controls_reproduces_the_logged_trajectory() {
    let dir = tempfile::tempdir().unwrap();
    let raw = make_raw(dir.path(), 1);
    let ds_dir = dir.path().join("ds");
    convert::run(&ConvertParams { raw, out: ds_dir.clone(), ..ConvertParams::default() }, &hidden()).unwrap();
    let ds = Dataset::open(&ds_dir).unwrap();
    let mut worst = Vec::new();
    for route in ["R01", "R06", "R12", "R16", "R18"] {
        let r = world::load(&ds, "D01", route).unwrap();
        assert!(r.path.length() > 20.0 && (r.dt_s - 0.2).abs() < 1e-6);
        let e = simulate(&r, &mut ReplayDriver, &SimParams::default(), &VehicleParams::default());
        // Compare the first 10 s (or the episode) with the log, frame by frame.
        let n = e.trace.len().min(r.frames.len() - 1).min(50);
        let err = (0..n)
            .map(|k| {
                let (row, lf) = (e.trace[k + 1], r.frames[k + 1]);
                ((row.x_m - lf.pos[0]).powi(2) + (row.y_m - lf.pos[1]).powi(2)).sqrt()
            })
            .fold(0.0f64, f64::max);
        worst.push((route, err, e.end));
    }
    // The same vehicle model and substeps as synth: only the logged controls' rounding to
    // 4 decimals separates the replay from the log (measured: 1 to 4 mm).
    for (route, err, end) in &worst {
        assert!(*err < 0.05, "{route}: the replay drifted {err:.3} m from the log within 10 s ({worst:?})");
        assert_eq!(*end, End::Completed, "{route}");
    }
}

#[test]
fn a_dataset_converted_before_absolute_paths_still_finds_its_relative_source() {
    // Older manifests record the source as convert was given it, relative to where it ran,
    // and hold no copy of synth's ground truth: the source is still found from the dataset's
    // parent folders, and so is the truth.
    let dir = tempfile::tempdir().unwrap();
    let raw = make_raw(dir.path(), 1);
    let ds_dir = dir.path().join("runs").join("ds");
    convert::run(&ConvertParams { raw: raw.clone(), out: ds_dir.clone(), ..ConvertParams::default() }, &hidden()).unwrap();
    std::fs::remove_file(ds_dir.join(pdd::synth::TRUTH_FILE)).unwrap();
    let manifest = ds_dir.join("manifest.json");
    let mut m: serde_json::Value = serde_json::from_slice(&std::fs::read(&manifest).unwrap()).unwrap();
    m["source_root"] = "raw".into();
    m.as_object_mut().unwrap().remove("source_root_relative");
    std::fs::write(&manifest, serde_json::to_vec_pretty(&m).unwrap()).unwrap();
    assert!(!std::path::Path::new("raw").exists(), "the test needs a working directory without ./raw");
    let ds = Dataset::open(&ds_dir).unwrap();
    assert_eq!(ds.source_root("a test").unwrap().canonicalize().unwrap(), raw.canonicalize().unwrap());
    assert!(pdd::sim::synthetic::SyntheticSource::of(&ds).unwrap().is_some(), "synth_truth.json not found through the relative source");
    // A relative source that exists nowhere: an error naming where it looked, and no truth.
    m["source_root"] = "no-such-raw-folder".into();
    std::fs::write(&manifest, serde_json::to_vec_pretty(&m).unwrap()).unwrap();
    let ds = Dataset::open(&ds_dir).unwrap();
    let err = ds.source_root("a test").unwrap_err().to_string();
    assert!(err.contains("no-such-raw-folder") && err.contains("--source-root"), "{err}");
    assert!(pdd::sim::synthetic::SyntheticSource::of(&ds).unwrap().is_none());
}

#[test]
fn reactive_vehicles_follow_a_slow_ego_instead_of_driving_through_it() {
    // A car logged 30 m behind the start at 12 m/s; the ego holds 6 m/s.
    let mut r = straight(300.0, 40.0, None);
    let n = r.frames.len();
    for (k, actors) in r.actors.iter_mut().enumerate() {
        let x = -30.0 + 12.0 * 0.2 * k as f64;
        actors.push(ActorState {
            id: 9,
            kind: ActorKind::Vehicle,
            obb: Obb { center: [x, 0.0], yaw_rad: 0.0, half: [2.3, 1.0] },
            speed_mps: 12.0,
            parked: false,
        });
    }
    // And one in the next lane that never meets the ego.
    for (k, actors) in r.actors.iter_mut().enumerate() {
        actors.push(ActorState {
            id: 11,
            kind: ActorKind::Vehicle,
            obb: Obb { center: [-10.0 + 8.0 * 0.2 * k as f64, 3.5], yaw_rad: 0.0, half: [2.3, 1.0] },
            speed_mps: 8.0,
            parked: false,
        });
    }
    let veh = VehicleParams::default();
    let e = simulate(&r, &mut Scripted { speed: 6.0, steer: 0.0, stop_at: None }, &SimParams::default(), &veh);
    let hit = e.infractions.iter().find(|i| i.kind.is_collision()).unwrap();
    assert_eq!((e.end, hit.kind, hit.with_id), (End::Collision, InfractionKind::CollisionVehicle, Some(9)));
    let p = SimParams { reactive: true, ..SimParams::default() };
    let e = simulate(&r, &mut Scripted { speed: 6.0, steer: 0.0, stop_at: None }, &p, &veh);
    assert_eq!(e.end, End::Completed, "{:?}", e.infractions);
    let actors = e.reactive_actors.as_ref().unwrap();
    assert_eq!(actors.len(), e.trace.len());
    let idm = IdmParams::default();
    let mut min_gap = f64::INFINITY;
    for (row, now) in e.trace.iter().zip(actors) {
        let car = now.iter().find(|a| a.id == 9).unwrap();
        let gap = row.x_m - car.obb.center[0] - 2.3 - veh.half_length_m;
        if car.obb.center[0] > -30.0 + 1.0 {
            min_gap = min_gap.min(gap);
        }
        // The unblocked car is exactly where its log puts it.
        let k = ((row.t_s / 0.2).round() as usize).min(n - 1);
        let other = now.iter().find(|a| a.id == 11).unwrap();
        assert!((other.obb.center[0] - (-10.0 + 8.0 * 0.2 * k as f64)).abs() < 1e-9);
    }
    // It settles behind the ego at about IDM's spacing s0 + v T for 6 m/s.
    assert!(min_gap > 0.5 && min_gap < idm.min_gap_m + 6.0 * idm.time_headway_s + 2.0, "min gap {min_gap}");
}

#[test]
fn a_rollout_written_in_the_raw_layout_converts_back_to_the_simulated_frames() {
    use pdd::sim::rollout::{self, RolloutTag};
    let dir = tempfile::tempdir().unwrap();
    let raw = make_raw(dir.path(), 1);
    let ds_dir = dir.path().join("ds");
    convert::run(&ConvertParams { raw, out: ds_dir.clone(), ..ConvertParams::default() }, &hidden()).unwrap();
    let ds = Dataset::open(&ds_dir).unwrap();
    let r = world::load(&ds, "D01", "R06").unwrap();
    let detail = rollout::load_detail(&ds, &r).unwrap();
    let veh = VehicleParams::default();
    // Slower than the log: the ego falls behind, so its surroundings are the log's at the
    // same time, not at the same place.
    let e = simulate(
        &r,
        &mut Scripted { speed: 4.0, steer: 0.0, stop_at: None },
        &SimParams { timeout_factor: 0.5, timeout_margin_s: 0.0, ..SimParams::default() },
        &veh,
    );
    let tag = RolloutTag {
        policy: "scripted".into(),
        variant: "scripted".into(),
        conditioning_driver: "D07".into(),
        logged_driver: "D01".into(),
        style: "none".into(),
        instruction: None,
        world: pdd::sim::WorldKind::Replay,
        reactive: false,
        end: e.end,
        route_completion: e.route_completion,
        driving_score: e.driving_score,
        success: e.success,
        infractions: e.infractions.clone(),
    };
    let out = dir.path().join("rollouts");
    rollout::write(&out, &r, &detail, &e, &tag, veh.half_length_m).unwrap();
    let conv = dir.path().join("rollouts-ds");
    let report = convert::run(&ConvertParams { raw: out, out: conv.clone(), ..ConvertParams::default() }, &hidden()).unwrap();
    // Only the missing questionnaire of the conditioning driver; no image diagnostics.
    assert_eq!(
        report.diagnostics_summary.iter().filter(|(a, _)| **a != convert::diagnostics::Action::DriverIncomplete).count(),
        0,
        "{:?}",
        report.first_diagnostics
    );
    let b = common::read_parquet(&conv.join(convert::partition("frames", "D07", "R06")));
    let (x, y, v) = (common::f64s(&b, "x_m"), common::f64s(&b, "y_m"), common::f64s(&b, "speed_mps"));
    assert_eq!(x.len(), e.trace.len());
    for (k, row) in e.trace.iter().enumerate() {
        assert!(
            (x[k].unwrap() - row.x_m).abs() < 1e-4 && (y[k].unwrap() - row.y_m).abs() < 1e-4 && (v[k].unwrap() - row.speed_mps).abs() < 1e-4,
            "frame {k}"
        );
    }
    assert!(common::strs(&b, "image_path").iter().all(Option::is_none));
    // The front vehicle is the simulation's; the actors are the log's at the same time.
    let fd = common::f64s(&b, "front_vehicle_distance_m");
    for (k, row) in e.trace.iter().enumerate() {
        assert_eq!(fd[k].map(|d| (d * 1e4).round() / 1e4), row.front.map(|f| (f.1 * 1e4).round() / 1e4), "frame {k}");
    }
    let a = common::read_parquet(&conv.join(convert::partition("actors", "D07", "R06")));
    let frames = common::i64s(&a, "frame");
    for k in [0usize, e.trace.len() / 2, e.trace.len() - 1] {
        let logged = r.actors[k.min(r.frames.len() - 1)].len();
        assert_eq!(frames.iter().filter(|f| **f == Some(k as i64)).count(), logged, "actors at frame {k}");
    }
    let meta: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.path().join("rollouts/routes/D07/R06/route.json")).unwrap()).unwrap();
    assert_eq!((meta["rollout"]["logged_driver"].as_str(), meta["scenario"].as_str()), (Some("D01"), Some(r.scenario.as_str())));
    // pdd stats reads it like any log.
    pdd::stats::run(
        &pdd::stats::StatsParams { dataset: conv.clone(), out: dir.path().join("st"), write_dataset_stats: false, ..Default::default() },
        &hidden(),
    )
    .unwrap();
}

/// Bench2Drive's route criteria, each on an episode scripted to trigger it exactly once.
mod criteria {
    use super::*;

    /// Keeps `d_want(s)` across the route at `speed_of(s)` along a straight route along +x.
    struct Lateral<F: Fn(f64) -> f64, G: Fn(f64) -> f64> {
        d_want: F,
        speed_of: G,
    }

    impl<F: Fn(f64) -> f64, G: Fn(f64) -> f64> Driver for Lateral<F, G> {
        fn act(&mut self, o: &Observation<'_>) -> Pedals {
            let v = VehicleParams::default();
            let target = (self.speed_of)(o.s_m);
            let (throttle, brake) = v.pedals_for_accel(((target - o.state.speed_mps) / 0.5).clamp(-8.0, 3.0), o.state.speed_mps);
            // Lateral: aim at the wanted offset 12 m ahead (pure pursuit on a straight road).
            let e_d = (self.d_want)(o.s_m + 12.0) - o.d_m;
            let heading = o.state.yaw_rad;
            let k = 2.0 * (e_d - 12.0 * heading) / (12.0 * 12.0);
            Pedals { throttle, brake, steer: v.steer_for_curvature(k) }
        }
    }

    fn count(e: &pdd::sim::Episode, k: InfractionKind) -> usize {
        e.infractions.iter().filter(|i| i.kind == k).count()
    }

    #[test]
    fn an_ego_that_never_moves_is_blocked_once_after_sixty_seconds() {
        let r = straight(200.0, 100.0, None);
        let e = simulate(&r, &mut Scripted { speed: 0.0, steer: 0.0, stop_at: None }, &SimParams::default(), &VehicleParams::default());
        assert_eq!(e.end, End::Blocked);
        assert_eq!(count(&e, InfractionKind::AgentBlocked), 1);
        assert_eq!(e.infractions.len(), 1, "{:?}", e.infractions);
        // Stopped within a couple of seconds from 10 m/s, then 60 s below 0.1 m/s.
        assert!(e.sim_time_s > 60.0 && e.sim_time_s < 64.0, "{}", e.sim_time_s);
        assert!(!e.success && (e.driving_score - e.route_completion).abs() < 1e-12);
    }

    #[test]
    fn leaving_the_route_ends_it_once() {
        // Beyond 30 m from the route: a steady turn away from it.
        let r = straight(200.0, 40.0, None);
        let e = simulate(&r, &mut Scripted { speed: 10.0, steer: 0.05, stop_at: None }, &SimParams::default(), &VehicleParams::default());
        // Leaving the route also leaves its lanes: that is the only other infraction.
        let others = |e: &pdd::sim::Episode| {
            e.infractions.iter().filter(|i| !matches!(i.kind, InfractionKind::RouteDeviation | InfractionKind::OutsideRouteLanes)).count()
        };
        assert_eq!((e.end, count(&e, InfractionKind::RouteDeviation), others(&e)), (End::RouteDeviation, 1, 0), "{:?}", e.infractions);
        let last = e.trace.last().unwrap();
        let first_far = e.trace.iter().position(|row| row.y_m.abs() >= 30.0).unwrap();
        assert_eq!(first_far, e.trace.len() - 1, "ends at the first frame 30 m off ({last:?})");
        // Between 15 and 30 m off for more than 30 % of the route: a parallel road 20 m away.
        let e = simulate(
            &r,
            &mut Lateral { d_want: |s: f64| if s > 20.0 { 20.0 } else { 0.0 }, speed_of: |_| 10.0 },
            &SimParams::default(),
            &VehicleParams::default(),
        );
        assert_eq!((e.end, count(&e, InfractionKind::RouteDeviation), others(&e)), (End::RouteDeviation, 1, 0), "{:?}", e.infractions);
        assert!(e.route_completion > 0.35 && e.route_completion < 0.6, "{}", e.route_completion);
    }

    #[test]
    fn driving_beside_the_lane_costs_its_share_of_the_route_once() {
        let r = straight(200.0, 40.0, None);
        // 3.5 m to the side from 60 m to 110 m: a quarter of the route, give or take the
        // lane changes.
        let e = simulate(
            &r,
            &mut Lateral { d_want: |s: f64| if (60.0..110.0).contains(&s) { 3.5 } else { 0.0 }, speed_of: |_| 10.0 },
            &SimParams::default(),
            &VehicleParams::default(),
        );
        assert_eq!(e.end, End::Completed);
        assert_eq!((count(&e, InfractionKind::OutsideRouteLanes), e.infractions.len()), (1, 1), "{:?}", e.infractions);
        let i = &e.infractions[0];
        let pct = i.percentage.unwrap();
        assert!((15.0..35.0).contains(&pct), "{pct}");
        assert!((i.penalty - (1.0 - pct / 100.0)).abs() < 1e-12 && (e.driving_score - i.penalty).abs() < 1e-12);
        assert!(!e.success);
    }

    #[test]
    fn one_slow_stretch_among_faster_traffic_is_one_min_speed_infraction_without_a_penalty() {
        // Traffic in the next lane at 5 m/s all along (a car every 40 m, wherever the ego is);
        // the ego at 15 m/s, but 2 m/s over one of the twenty 20 m stretches.
        let mut r = straight(400.0, 60.0, None);
        let cars: Vec<ActorState> = (0..11)
            .map(|j| ActorState {
                id: 30 + j,
                kind: ActorKind::Vehicle,
                obb: Obb { center: [40.0 * j as f64, 3.5], yaw_rad: 0.0, half: [2.3, 1.0] },
                speed_mps: 5.0,
                parked: false,
            })
            .collect();
        for a in r.actors.iter_mut() {
            *a = cars.clone();
        }
        let slow = |s: f64| if (200.0..220.0).contains(&s) { 2.0 } else { 15.0 };
        let e = simulate(&r, &mut Lateral { d_want: |_| 0.0, speed_of: slow }, &SimParams::default(), &VehicleParams::default());
        assert_eq!(e.end, End::Completed);
        assert_eq!((count(&e, InfractionKind::MinSpeed), e.infractions.len()), (1, 1), "{:?}", e.infractions);
        assert!(e.infractions[0].percentage.unwrap() < 100.0);
        assert!(e.success && e.driving_score == 1.0, "Bench2Drive does not penalize minimum speed");
        // With leaderboard 2.0's multiplier it costs.
        let p = SimParams { min_speed_penalty: Some(0.7), ..SimParams::default() };
        let e = simulate(&r, &mut Lateral { d_want: |_| 0.0, speed_of: slow }, &p, &VehicleParams::default());
        let pct = e.infractions[0].percentage.unwrap();
        assert!((e.driving_score - (1.0 - 0.3 * (100.0 - pct) / 100.0)).abs() < 1e-12);
    }
}

/// A release run's `static_car` box, converted into a static actor, is an obstacle the
/// closed loop collides with: a scripted ego that drives on along the logged path hits it.
#[test]
fn a_static_box_of_a_release_run_is_an_obstacle_the_simulator_collides_with() {
    use common::release;
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("release");
    for (route, statics) in [("Accident", vec![[112.0, 50.0]]), ("ParkedObstacle", vec![])] {
        release::Run { statics, ..release::Run::default() }.write(&root.join("driver_01/data").join(route));
    }
    let ds_dir = dir.path().join("ds");
    let config = convert::ConvertConfig { source: convert::SourceKind::PddRelease, ..Default::default() };
    convert::run(&ConvertParams { raw: root, out: ds_dir.clone(), config, ..ConvertParams::default() }, &hidden()).unwrap();
    let ds = Dataset::open(&ds_dir).unwrap();
    let drive = |route: &str| {
        let r = world::load(&ds, "driver_01", route).unwrap();
        simulate(&r, &mut Scripted { speed: 5.0, steer: 0.0, stop_at: None }, &SimParams::default(), &VehicleParams::default())
    };
    // The box files hold every 5th 20 Hz step: between two, the route sees the last ones'
    // actors, the moving car moved on at its speed, the static one where it stands.
    let r = world::load(&ds, "driver_01", "Accident").unwrap();
    assert!((r.dt_s - 0.05).abs() < 1e-9 && r.frames[4].frame == 5);
    assert!(r.actors[..4].iter().all(Vec::is_empty) && r.actors[4..].iter().all(|a| a.len() == 2), "held between box files");
    let car = |k: usize| r.actors[k].iter().find(|a| a.id == 42).unwrap().obb.center[0];
    let cone = |k: usize| r.actors[k].iter().find(|a| a.id == 900).unwrap().obb.center[0];
    assert!((car(6) - car(4) - 3.0 * 0.1).abs() < 1e-9 && cone(6) == cone(4), "{} {}", car(6), car(4));
    assert!((car(9) - release::ego_x(10) - 10.0).abs() < 1e-9, "frame 10 is the next box file's own: {}", car(9));
    let e = drive("Accident");
    assert_eq!(e.end, End::Collision, "{:?}", e.infractions);
    let hits: Vec<_> = e.infractions.iter().filter(|i| i.kind.is_collision()).map(|i| (i.kind, i.with_id)).collect();
    assert_eq!(hits, vec![(InfractionKind::CollisionStatic, Some(900))], "{:?}", e.infractions);
    // Bumper to bumper: the ego's centre about 112 - 2.0 - 2.45 m along +x when it hits.
    let hit = e.trace.last().unwrap().x_m;
    assert!(hit > 112.0 - 2.0 - 2.45 - 0.1 && hit < 112.0 - 2.0 - 2.45 + 1.5, "hit at x = {hit}");
    // The same run without the static box completes.
    let free = drive("ParkedObstacle");
    assert!(free.infractions.iter().all(|i| i.kind != InfractionKind::CollisionStatic) && free.route_completion > 0.95, "{free:?}");
}

/// `pdd convert --derive-actions` on a metric log without controls (a synthetic driver's log
/// with its controls dropped, as DMW's logger writes it): the derived throttle, brake and steer
/// are the dropped controls again (synth drives pdd's vehicle model), and replaying them
/// retraces the logged path.
#[test]
fn actions_derived_from_a_log_without_controls_are_its_controls_and_replay_its_path() {
    let dir = tempfile::tempdir().unwrap();
    let raw = make_raw(dir.path(), 1);
    let runs = dir.path().join("runs");
    let mut annos = Vec::new();
    for route in ["R01", "R12"] {
        let (steps, js) = common::metric_steps(&raw, "D01", route);
        let run = runs.join("agent").join(format!("{route}_Accident"));
        std::fs::create_dir_all(run.join("metric")).unwrap();
        std::fs::write(run.join("metric/metric_info.json"), serde_json::to_vec(&serde_json::Value::Object(steps)).unwrap()).unwrap();
        annos.push(js);
    }
    let convert_with = |derive_actions: bool, out: &str| {
        let config = convert::ConvertConfig { source: convert::SourceKind::DmwMetric, derive_actions, ..Default::default() };
        let ds = dir.path().join(out);
        convert::run(&ConvertParams { raw: runs.clone(), out: ds.clone(), config, ..ConvertParams::default() }, &hidden()).unwrap();
        ds
    };
    let plain = convert_with(false, "plain");
    let routes = common::read_parquet(&plain.join("routes.parquet"));
    assert_eq!(common::strs(&routes, "action_source"), vec![Some("none".into()); 2]);
    let ds_dir = convert_with(true, "derived");
    let routes = common::read_parquet(&ds_dir.join("routes.parquet"));
    assert_eq!(common::strs(&routes, "action_source"), vec![Some("derived".into()); 2]);
    let ds = Dataset::open(&ds_dir).unwrap();
    for (route, js) in ["R01_Accident", "R12_Accident"].iter().zip(&annos) {
        let fr = common::read_parquet(&ds_dir.join(convert::partition("frames", "agent", route)));
        let derived = [common::f64s(&fr, "throttle"), common::f64s(&fr, "brake"), common::f64s(&fr, "steer")];
        // The last frame has no next one to move to: it repeats the one before.
        let mut worst = [0.0f64; 3];
        for (k, anno) in js.iter().enumerate().take(js.len() - 1) {
            // Where the car stops or starts within the frame, every brake beyond the one that
            // stops it (or the throttle under the clamp at 0 m/s) moves it alike: not comparable.
            if anno["speed"].as_f64().unwrap().min(js[k + 1]["speed"].as_f64().unwrap()) < 0.1 {
                continue;
            }
            for (c, key) in ["throttle", "brake", "steer"].iter().enumerate() {
                worst[c] = worst[c].max((derived[c][k].unwrap() - anno["control"][key].as_f64().unwrap()).abs());
            }
        }
        // The log rounds speed, yaw and the controls to 4 decimals (measured: within 1.5e-4).
        if std::env::var("PDD_PRINT_WORST").is_ok() {
            eprintln!("{route}: worst |derived - logged| throttle, brake, steer {worst:?}");
        }
        assert!(worst.iter().all(|w| *w < 1e-3), "{route}: derived actions off the logged ones by {worst:?}");
        let r = world::load(&ds, "agent", route).unwrap();
        let e = simulate(&r, &mut ReplayDriver, &SimParams::default(), &VehicleParams::default());
        // trace[k] is the state at frame k (trace[0] the start).
        let n = e.trace.len().min(r.frames.len());
        let drift = (0..n).map(|k| (e.trace[k].x_m - r.frames[k].pos[0]).hypot(e.trace[k].y_m - r.frames[k].pos[1])).fold(0.0, f64::max);
        if std::env::var("PDD_PRINT_WORST").is_ok() {
            eprintln!("{route}: replay drift {drift:.4} m over {n} frames");
        }
        // Measured: 0.1 mm (the schema README's documented tolerance is 1 cm on such logs).
        assert!(drift < 0.01, "{route}: the replay of the derived actions drifted {drift:.3} m from the log");
        assert_eq!(e.end, End::Completed, "{route}");
    }
}
