//! The synthetic world's reference drivers on synth's scenes, no dataset needed: the expert
//! on every route for each seed (success, collisions, infractions, its speed against its
//! own target), and the synthetic humans (their own style models on synth's noise, as
//! `pdd synth` logs them) against the expert's target.
//!
//! cargo run --release --example synthetic_world -- [DRIVERS] [SEED ...]
//! (defaults: 30 drivers, seeds 7 11 23).

use pdd::sim::models::{ExpertDriver, StyleDriver};
use pdd::sim::score::InfractionKind;
use pdd::sim::synthetic::{SyntheticRoute, SyntheticSource};
use pdd::sim::{run_episode, Episode, Scene, SimParams};
use pdd::synth::SynthConfig;
use std::collections::BTreeMap;
use std::path::PathBuf;

fn source(seed: u64, drivers: usize) -> SyntheticSource {
    let settings = SynthConfig { seed, drivers, ..SynthConfig::default() };
    let drivers = settings.driver_ids().into_iter().enumerate().map(|(i, id)| (id, pdd::synth::driver(seed, i).0)).collect();
    SyntheticSource { truth_path: PathBuf::from("synth_truth.json"), settings, drivers }
}

/// Speed against the logged expert target on moving frames: (Σ speed, Σ target, frames, frames in [0.7, 1.3]).
fn fit(e: &Episode) -> (f64, f64, usize, usize) {
    let mut out = (0.0, 0.0, 0, 0);
    for f in e.frames.iter().flatten().filter(|f| f.speed > 0.5 && f.expert.target_speed > 0.5) {
        let r = f.speed / f.expert.target_speed;
        out.0 += f.speed;
        out.1 += f.expert.target_speed;
        out.2 += 1;
        out.3 += usize::from((0.7..=1.3).contains(&r));
    }
    out
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let drivers: usize = args.first().and_then(|a| a.parse().ok()).unwrap_or(30);
    let seeds: Vec<u64> = if args.len() > 1 { args[1..].iter().filter_map(|a| a.parse().ok()).collect() } else { vec![7, 11, 23] };
    let (p, veh) = (SimParams::default(), pdd::kinematics::VehicleParams::default());
    for &seed in &seeds {
        let src = source(seed, drivers);
        let routes: Vec<SyntheticRoute> = pdd::scenarios::ROUTES.iter().map(|r| src.route(r.route_id).unwrap()).collect();
        let (mut ok, mut hit, mut kinds, mut e_fit) = (0, 0, BTreeMap::<String, usize>::new(), (0.0, 0.0));
        let mut sim_s = 0.0;
        let start = std::time::Instant::now();
        for r in &routes {
            let e = run_episode(Scene::synthetic(r, None, None), "expert", &mut ExpertDriver, &p, &veh);
            ok += usize::from(e.success);
            hit += usize::from(e.infractions.iter().any(|i| i.kind.is_collision()));
            for i in &e.infractions {
                *kinds.entry(format!("{:?}", i.kind)).or_default() += 1;
            }
            if std::env::var("PDD_DIAG").is_ok() {
                let ms: Vec<String> = e
                    .infractions
                    .iter()
                    .filter(|i| i.kind == InfractionKind::MinSpeed)
                    .map(|i| format!("{:.0}", i.percentage.unwrap_or(0.0)))
                    .collect();
                println!("    {} min speed {}", r.route, ms.join(" "));
            }
            if !e.success {
                println!("  seed {seed} {} {:<28} {:?} {:?}", r.route, r.scenario, e.end, e.infractions.iter().map(|i| i.kind).collect::<Vec<_>>());
            }
            let f = fit(&e);
            (e_fit.0, e_fit.1) = (e_fit.0 + f.0, e_fit.1 + f.1);
            if std::env::var("PDD_DIAG").is_ok() {
                let fr = e.frames.as_ref().unwrap();
                let mut lo = (0, 0.0, 0.0, 0);
                for w in fr.windows(2) {
                    let (a, b) = (&w[0], &w[1]);
                    if a.speed > 0.5 && a.expert.target_speed > 0.5 && a.speed / a.expert.target_speed < 0.9 {
                        lo.0 += 1;
                        lo.1 += a.speed;
                        lo.2 += a.expert.target_speed;
                        lo.3 += usize::from(b.speed > a.speed + 0.1);
                    }
                }
                println!(
                    "    {} {:<28} frames {} low {} (v {:.1} target {:.1}, accelerating {}) pooled {:.3}",
                    r.route,
                    r.scenario,
                    fr.len(),
                    lo.0,
                    lo.1 / lo.0.max(1) as f64,
                    lo.2 / lo.0.max(1) as f64,
                    lo.3,
                    f.0 / f.1
                );
            }
            sim_s += e.sim_time_s;
        }
        let wall = start.elapsed().as_secs_f64();
        println!(
            "seed {seed}: expert success {ok}/{}, collisions {hit}, infractions {kinds:?}, driven/target {:.3}, {:.0}x real time",
            routes.len(),
            e_fit.0 / e_fit.1,
            sim_s / wall
        );
        let (mut v, mut t, mut n, mut inside) = (0.0, 0.0, 0, 0);
        let (mut h_ok, mut h_n, mut h_ds) = (0, 0, 0.0);
        let mut red_stop = 0;
        let mut other_seed_ds = 0.0;
        for r in &routes {
            for (id, _) in &src.drivers {
                let (model, delay) = r.driver_model(id, seed).unwrap();
                let e = run_episode(Scene::synthetic(r, None, None), id, &mut StyleDriver::new(model, delay), &p, &veh);
                let (model, delay) = r.driver_model(id, seed + 1000).unwrap();
                other_seed_ds += run_episode(Scene::synthetic(r, None, None), id, &mut StyleDriver::new(model, delay), &p, &veh).driving_score;
                let f = fit(&e);
                (v, t, n, inside) = (v + f.0, t + f.1, n + f.2, inside + f.3);
                h_ok += usize::from(e.success);
                h_n += 1;
                h_ds += e.driving_score;
                red_stop += e.infractions.iter().filter(|i| matches!(i.kind, InfractionKind::RedLight | InfractionKind::StopSign)).count();
            }
        }
        println!(
            "seed {seed}: {drivers} humans: speed/target pooled {:.3}, {:.3} of moving frames in [0.7, 1.3]; success {:.3}, DS {:.1} (another noise seed: {:.1}), red/stop {red_stop}",
            v / t,
            inside as f64 / n as f64,
            h_ok as f64 / h_n as f64,
            100.0 * h_ds / h_n as f64,
            100.0 * other_seed_ds / h_n as f64
        );
    }
}
