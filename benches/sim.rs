//! Speed of the closed-loop simulator: every test route of every in-distribution driver
//! (or the first `PDD_BENCH_DRIVERS`), driven once by the replayed human controls and once by
//! a trained policy conditioned on the driver's own profile; prints the simulated seconds per
//! wall second of each (the median over `PDD_BENCH_RUNS` runs, default 3), with the routes'
//! mean Driving Score and success rate; then the same policy episodes batched in lock step
//! (`pdd policy eval`'s way: 64 episodes per network call), one chunk at a time and chunks on all cores.
//!
//! Needs a pipeline run directory (`pdd demo` writes one): `PDD_BENCH_RUN=DIR cargo bench
//! --profile dev --bench sim` (dataset/, split/splits.json, embeddings/, policy/);
//! `PDD_BENCH_VARIANT` picks the variant (default dmw).

use pdd::dataset::Dataset;
use pdd::policy::context::Condition;
use pdd::policy::load::LoadedPolicy;
use pdd::policy::sim_driver::{Job, PolicyDriver};
use pdd::policy::Variant;
use pdd::sim::{simulate, world, Driver, Episode, ReplayDriver, SimParams};
use std::path::PathBuf;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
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
    let mut routes = Vec::new();
    for d in splits.id_drivers.iter().take(drivers) {
        for r in &splits.test_routes {
            routes.push(world::load(&ds, d, r).expect("route"));
        }
    }
    measure("human replay", &routes, runs, |_| ReplayDriver);
    measure(&format!("policy {}", variant.as_str()), &routes, runs, |r| {
        let cond = policy.condition(&z, &Condition { driver: r.driver.clone(), instruction: None }).expect("condition");
        PolicyDriver::new(&policy, cond)
    });
    measure("its base action alone", &routes, runs, |r| {
        let cond = policy.condition(&z, &Condition { driver: r.driver.clone(), instruction: None }).expect("condition");
        BaseOnly { policy: &policy, cond, prev: None }
    });
    let jobs: Vec<Job<'_>> = routes
        .iter()
        .map(|r| Job {
            route: r,
            camera: None,
            cond: policy.condition(&z, &Condition { driver: r.driver.clone(), instruction: None }).expect("condition"),
        })
        .collect();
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
        println!("policy {} {how:<18} {} routes, {sim:.0} simulated s: median {:.0}x real time", variant.as_str(), jobs.len(), median(rates));
    }
}

/// The motion head's base action alone (the identity residual): what the residual decoder adds.
struct BaseOnly<'a> {
    policy: &'a LoadedPolicy,
    cond: Vec<f32>,
    prev: Option<(f64, f64)>,
}

impl Driver for BaseOnly<'_> {
    fn act(&mut self, o: &pdd::sim::Observation<'_>) -> pdd::kinematics::Pedals {
        let state = pdd::policy::sim_driver::state_of(o, self.prev);
        self.prev = Some((o.state.speed_mps, o.state.yaw_rad));
        let (t, n) = o.targets();
        let pursuit = pdd::policy::residual::pursuit_steer(&self.policy.controller.vehicle, t, n);
        let d = self.policy.decide(&state, pursuit, &self.cond, None).expect("decision");
        let a = self.policy.controller.apply(o.state.speed_mps, d.base_speed_mps, d.base_steer, pdd::policy::residual::IDENTITY);
        pdd::kinematics::Pedals { throttle: a.throttle, brake: a.brake, steer: a.steer }
    }
}

fn measure<D: Driver>(name: &str, routes: &[world::LoggedRoute], runs: usize, make: impl Fn(&world::LoggedRoute) -> D) {
    let (p, veh) = (SimParams::default(), pdd::kinematics::VehicleParams::default());
    let mut rates = Vec::new();
    let mut last: Vec<Episode> = Vec::new();
    for _ in 0..runs {
        let start = Instant::now();
        last = routes.iter().map(|r| simulate(r, &mut make(r), &p, &veh)).collect();
        let sim: f64 = last.iter().map(|e| e.sim_time_s).sum();
        rates.push(sim / start.elapsed().as_secs_f64());
    }
    let n = last.len() as f64;
    let ds_mean = last.iter().map(|e| e.driving_score).sum::<f64>() / n;
    let sr = last.iter().filter(|e| e.success).count() as f64 / n;
    let sim: f64 = last.iter().map(|e| e.sim_time_s).sum();
    println!(
        "{name:<24} {} routes, {sim:.0} simulated s: median {:.0}x real time; DS {:.1}, SR {:.1} %",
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
    println!("{:<24} {}", "", kinds.iter().map(|(k, n)| format!("{k}: {n}")).collect::<Vec<_>>().join(", "));
}
