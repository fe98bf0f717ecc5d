//! Speed of the closed-loop simulator, in each world the dataset allows (the log replay, and
//! on a synthetic PDD the synthetic world): every test route of every in-distribution driver
//! (or the first `PDD_BENCH_DRIVERS`), driven one episode at a time by the replayed human
//! controls, in the synthetic world by synth's expert and by each driver's own style model,
//! and by a trained policy conditioned on the driver's own profile (and its base action
//! alone); prints the simulated seconds per wall second of each (the median over
//! `PDD_BENCH_RUNS` runs, default 3), with the routes' mean Driving Score, success rate and
//! infractions; then the same policy episodes batched in lock step (`pdd policy eval`'s way:
//! 64 episodes per network call), one chunk at a time and chunks on all cores.
//!
//! Needs a pipeline run directory (`pdd demo` writes one): `PDD_BENCH_RUN=DIR cargo bench
//! --profile dev --bench sim` (dataset/, split/splits.json, embeddings/, policy/);
//! `PDD_BENCH_VARIANT` picks the variant (default dmw).

use pdd::dataset::Dataset;
use pdd::policy::context::Condition;
use pdd::policy::load::LoadedPolicy;
use pdd::policy::sim_driver::{Job, PolicyDriver};
use pdd::policy::Variant;
use pdd::sim::models::{ExpertDriver, StyleDriver};
use pdd::sim::synthetic::{SyntheticRoute, SyntheticSource};
use pdd::sim::{run_episode, world, Driver, Episode, ReplayDriver, SimParams, WorldRoute};
use std::path::PathBuf;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// A driver's log of a test route, and the route's synthetic world.
struct Route {
    log: world::LoggedRoute,
    synthetic: Option<SyntheticRoute>,
}

impl Route {
    fn world(&self, synthetic: bool) -> WorldRoute<'_> {
        match (&self.synthetic, synthetic) {
            (Some(s), true) => WorldRoute::Synthetic { route: s, log: Some(&self.log), camera: None },
            _ => WorldRoute::Replay { route: &self.log, camera: None },
        }
    }
}

fn main() {
    let Ok(run) = std::env::var("PDD_BENCH_RUN").map(PathBuf::from) else {
        eprintln!("set PDD_BENCH_RUN to a pipeline run directory (pdd demo --out DIR writes one)");
        return;
    };
    let runs: usize = std::env::var("PDD_BENCH_RUNS").ok().and_then(|s| s.parse().ok()).unwrap_or(3);
    let drivers: usize = std::env::var("PDD_BENCH_DRIVERS").ok().and_then(|s| s.parse().ok()).unwrap_or(usize::MAX);
    let variant = std::env::var("PDD_BENCH_VARIANT").ok().and_then(|v| Variant::ALL.into_iter().find(|x| x.as_str() == v)).unwrap_or(Variant::Dmw);
    let ds = Dataset::open(&run.join("dataset")).expect("dataset");
    let splits = pdd::dataset::Splits::read(&run.join("split/splits.json")).expect("splits");
    let z = pdd::dataset::embeddings::read(&run.join("embeddings")).expect("embeddings");
    let policy = LoadedPolicy::load(&run.join("policy"), variant).expect("policy");
    let source = SyntheticSource::of(&ds).expect("ground truth");
    let mut routes = Vec::new();
    for d in splits.id_drivers.iter().take(drivers) {
        for r in &splits.test_routes {
            let synthetic = source.as_ref().map(|s| s.route(r).expect("synthetic route"));
            routes.push(Route { log: world::load(&ds, d, r).expect("route"), synthetic });
        }
    }
    let worlds: &[bool] = if source.is_some() { &[false, true] } else { &[false] };
    for &synthetic in worlds {
        let w = if synthetic { "synthetic" } else { "replay" };
        println!("{w} world:");
        measure("human replay", &routes, synthetic, runs, |_| Box::new(ReplayDriver));
        if synthetic {
            measure("expert", &routes, synthetic, runs, |_| Box::new(ExpertDriver));
            measure("own style model", &routes, synthetic, runs, |r| {
                let s = r.synthetic.as_ref().unwrap();
                let (m, delay) = s.driver_model(&r.log.driver, s.source.settings.seed).expect("model");
                Box::new(StyleDriver::new(m, delay))
            });
        }
        let cond = |r: &Route| policy.condition(&z, &Condition { driver: r.log.driver.clone(), instruction: None }).expect("condition");
        measure(&format!("policy {}", variant.as_str()), &routes, synthetic, runs, |r| Box::new(PolicyDriver::new(&policy, cond(r))));
        measure("its base action alone", &routes, synthetic, runs, |r| {
            Box::new(BaseOnly { policy: &policy, cond: cond(r), memory: Default::default() })
        });
        let jobs: Vec<Job<'_>> = routes.iter().map(|r| Job { world: r.world(synthetic), driver: r.log.driver.clone(), cond: cond(r) }).collect();
        for parallel in [false, true] {
            let (p, veh) = (SimParams::default(), pdd::kinematics::VehicleParams::default());
            let mut rates = Vec::new();
            let mut sim = 0.0;
            for _ in 0..runs {
                let start = Instant::now();
                let eps: Vec<Episode> = if parallel {
                    use rayon::prelude::*;
                    jobs.par_chunks(64)
                        .flat_map_iter(|c| pdd::policy::sim_driver::drive_many(&policy, c, &p, &veh).expect("drive"))
                        .map(|(e, _)| e)
                        .collect()
                } else {
                    jobs.chunks(64).flat_map(|c| pdd::policy::sim_driver::drive_many(&policy, c, &p, &veh).expect("drive")).map(|(e, _)| e).collect()
                };
                sim = eps.iter().map(|e| e.sim_time_s).sum();
                rates.push(sim / start.elapsed().as_secs_f64());
            }
            let how = if parallel { "batched, all cores" } else { "batched, in turn" };
            println!("  policy {} {how:<18} {} routes, {sim:.0} simulated s: median {:.0}x real time", variant.as_str(), jobs.len(), median(rates));
        }
    }
}

/// The motion head's base action alone (the identity residual): what the residual decoder adds.
struct BaseOnly<'a> {
    policy: &'a LoadedPolicy,
    cond: Vec<f32>,
    memory: pdd::policy::sim_driver::Memory,
}

impl Driver for BaseOnly<'_> {
    fn act(&mut self, o: &pdd::sim::Observation<'_>) -> pdd::kinematics::Pedals {
        let state = pdd::policy::sim_driver::state_of(o, &mut self.memory);
        let (t, n) = o.targets();
        let pursuit = pdd::policy::residual::pursuit_steer(&self.policy.controller.vehicle, t, n);
        let d = self.policy.decide(&state, pdd::policy::residual::Pursuit::along(pursuit), &self.cond, None).expect("decision");
        let a = self.policy.controller.apply(o.state.speed_mps, d.base_speed_mps, d.base_steer, pdd::policy::residual::IDENTITY);
        pdd::kinematics::Pedals { throttle: a.throttle, brake: a.brake, steer: a.steer }
    }
}

fn measure<'a>(name: &str, routes: &'a [Route], synthetic: bool, runs: usize, make: impl Fn(&'a Route) -> Box<dyn Driver + 'a>) {
    let (p, veh) = (SimParams::default(), pdd::kinematics::VehicleParams::default());
    let mut rates = Vec::new();
    let mut last: Vec<Episode> = Vec::new();
    for _ in 0..runs {
        let start = Instant::now();
        last = routes.iter().map(|r| run_episode(r.world(synthetic).scene(&p), &r.log.driver, make(r).as_mut(), &p, &veh)).collect();
        let sim: f64 = last.iter().map(|e| e.sim_time_s).sum();
        rates.push(sim / start.elapsed().as_secs_f64());
    }
    let n = last.len() as f64;
    let ds_mean = last.iter().map(|e| e.driving_score).sum::<f64>() / n;
    let sr = last.iter().filter(|e| e.success).count() as f64 / n;
    let sim: f64 = last.iter().map(|e| e.sim_time_s).sum();
    println!(
        "  {name:<24} {} routes, {sim:.0} simulated s: median {:.0}x real time; DS {:.1}, SR {:.1} %",
        last.len(),
        median(rates),
        100.0 * ds_mean,
        100.0 * sr
    );
    let mut kinds: std::collections::BTreeMap<String, usize> = Default::default();
    for e in &last {
        *kinds.entry(format!("end {:?}", e.end)).or_default() += 1;
        for i in &e.infractions {
            *kinds.entry(format!("{:?}", i.kind)).or_default() += 1;
        }
    }
    println!("  {:<24} {}", "", kinds.iter().map(|(k, n)| format!("{k}: {n}")).collect::<Vec<_>>().join(", "));
}
