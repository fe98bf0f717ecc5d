//! `pdd study`: the paper's user studies. `clips` renders the drives a study shows (from
//! `pdd policy eval`'s output folder or a converted dataset) and writes its design: the
//! blind trials and the balanced, seeded assignment of trials to evaluators ([`design`]);
//! `simulate` answers as a panel that judges by the driving metrics ([`simulate`]); `score`
//! unblinds and aggregates the answers ([`score`]).
//!
//! STUDY_DIR: `study.toml` (the design as run), `key.json` (what every clip shows: never
//! served to evaluators), `assignment.json` (each evaluator's link token, trials and clip
//! order), `clips/<name>.gif` and `clips/<name>.png` (the animation and its poster, named
//! by an opaque name derived from the study's secret), the answers (`answers.jsonl`,
//! `answers-simulated.jsonl`, the static pages' `answers-*.csv`) and, once scored,
//! `ratings.{json,md,html}`.

pub mod answers;
pub mod clip;
pub mod design;
pub mod error;
pub mod pages;
pub mod panel;
pub mod params;
pub mod raster;
pub mod score;
pub mod serve;
pub mod simulate;
pub mod sources;

pub use error::StudyError;
pub use params::{ClipConfig, ClipsParams, Criterion, Design, PanelStudies, ScoreParams, SimulateParams, StudyConfig};

use crate::dataset::Dataset;
use crate::kinematics::VehicleParams;
use crate::rng::Rng;
use crate::staging::{Resume, Staging};
use design::{ClipKey, Key, Role, Trial};
use rayon::prelude::*;
use serde::Serialize;
use sources::MethodData;
use std::collections::BTreeMap;
use std::path::PathBuf;

pub const KEY: &str = "key.json";
pub const ASSIGNMENT: &str = "assignment.json";
pub const DESIGN_FILE: &str = "study.toml";
pub const CLIPS: &str = "clips";

/// What `pdd study clips` built.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClipsReport {
    pub study: String,
    pub design: Design,
    pub drivers: usize,
    pub routes: usize,
    pub methods: Vec<String>,
    pub trials: usize,
    pub clips: usize,
    pub clip_frames: usize,
    pub clip_bytes: u64,
    /// Clips with the front camera beside the top-down view.
    pub with_camera: usize,
    /// Every clip plays this many times faster than real time.
    pub speedup: u32,
    pub evaluators: usize,
    /// Trials left out, and why.
    pub skipped: Vec<String>,
}

/// One clip to draw: a drive in a dataset, and what it stands for.
#[derive(Debug, Clone)]
struct Planned {
    dataset: PathBuf,
    /// The drive's driver and route in that dataset.
    drove: String,
    route: String,
    role: Role,
    method: Option<String>,
    driver: String,
    style: Option<String>,
    id: String,
}

pub fn run_clips(p: &ClipsParams, progress: &indicatif::ProgressBar) -> Result<ClipsReport, StudyError> {
    p.check()?;
    crate::staging::refuse_existing(&p.out, p.force)?;
    let c = &p.config;
    progress.set_message("reading the study's input");
    let inputs = sources::resolve(&p.input, c, &p.base_dir)?;
    let secret = if c.secret.is_empty() { design::fresh_secret() } else { c.secret.clone() };
    let logs_root = inputs.logs.root.clone();
    // Every dataset clips come from, opened once, and what each holds.
    let mut held: BTreeMap<PathBuf, std::collections::BTreeSet<(String, String)>> = BTreeMap::new();
    held.insert(logs_root.clone(), inputs.logged.iter().flat_map(|(d, rs)| rs.iter().map(move |r| (d.clone(), r.clone()))).collect());
    let mut datasets: BTreeMap<PathBuf, Dataset> = BTreeMap::from([(logs_root.clone(), inputs.logs.clone())]);
    for m in &inputs.methods {
        if let MethodData::Rollouts(by) = &m.data {
            for path in by.values() {
                if !datasets.contains_key(path) {
                    let ds = Dataset::open(path)?;
                    held.insert(path.clone(), ds.route_keys()?.into_iter().collect());
                    datasets.insert(path.clone(), ds);
                }
            }
        }
    }
    let has = |ds: &PathBuf, d: &str, r: &str| held.get(ds).is_some_and(|s| s.contains(&(d.to_string(), r.to_string())));
    let name = |what: &str| design::opaque(&secret, what);

    let (mut planned, mut trials, mut skipped): (BTreeMap<String, Planned>, Vec<Trial>, Vec<String>) = (BTreeMap::new(), Vec::new(), Vec::new());
    for d in &inputs.drivers {
        let refs: Vec<String> = if c.design == Design::Alignment { reference_routes(&inputs, d, c) } else { Vec::new() };
        for r in &inputs.routes {
            let add = |pl: Planned, planned: &mut BTreeMap<String, Planned>| {
                let id = pl.id.clone();
                planned.entry(id.clone()).or_insert(pl);
                id
            };
            let ref_plans: Vec<Planned> = refs
                .iter()
                .filter(|x| *x != r)
                .take(c.reference_clips)
                .map(|x| Planned {
                    dataset: logs_root.clone(),
                    drove: d.clone(),
                    route: x.clone(),
                    role: Role::Reference,
                    method: None,
                    driver: d.clone(),
                    style: None,
                    id: name(&format!("clip:reference:{d}:{x}")),
                })
                .collect();
            let mut rated: Vec<Vec<Planned>> = Vec::new();
            let mut missing = None;
            for m in &inputs.methods {
                let mut of_method = Vec::new();
                let spec = |dataset: PathBuf, drove: String, style: Option<String>| {
                    let what = format!("clip:{}:{}:{d}:{drove}:{r}", m.name, style.as_deref().unwrap_or("none"));
                    Planned {
                        dataset,
                        drove,
                        route: r.clone(),
                        role: Role::Rated,
                        method: Some(m.name.clone()),
                        driver: d.clone(),
                        style,
                        id: name(&what),
                    }
                };
                match &m.data {
                    MethodData::Logs => of_method.push(spec(logs_root.clone(), d.clone(), None)),
                    MethodData::OtherDriver => match other_driver(&inputs, d, r, c.seed) {
                        Some(o) => of_method.push(spec(logs_root.clone(), o, None)),
                        None => missing = Some(format!("no other driver logged {r}")),
                    },
                    MethodData::Rollouts(by) => {
                        for (style, path) in by {
                            let style = (c.design == Design::Instruction).then(|| style.clone());
                            of_method.push(spec(path.clone(), d.clone(), style));
                        }
                    }
                }
                if let Some(x) = of_method.iter().find(|x| !has(&x.dataset, &x.drove, &x.route)) {
                    missing = Some(format!("{} lacks {}/{}", x.dataset.display(), x.drove, x.route));
                }
                rated.push(of_method);
            }
            if c.design == Design::Alignment && refs.iter().all(|x| x == r) && c.reference_clips > 0 {
                missing = Some(format!("{d} logged no other route to show as the reference"));
            }
            if let Some(why) = missing {
                skipped.push(format!("{d} on {r}: {why}"));
                continue;
            }
            // The references join the clips drawn only with a trial that shows them.
            let ref_ids: Vec<String> = ref_plans.into_iter().map(|pl| add(pl, &mut planned)).collect();
            match c.design {
                Design::Alignment => {
                    let clips = rated.into_iter().flatten().map(|pl| add(pl, &mut planned)).collect();
                    trials.push(Trial {
                        trial: format!("t{}", &name(&format!("trial:{d}:{r}"))[..12]),
                        driver: d.clone(),
                        route: r.clone(),
                        method: None,
                        references: ref_ids,
                        clips,
                    });
                }
                Design::Instruction => {
                    for (m, of_method) in inputs.methods.iter().zip(rated) {
                        let clips = of_method.into_iter().map(|pl| add(pl, &mut planned)).collect();
                        let trial = format!("t{}", &name(&format!("trial:{d}:{r}:{}", m.name))[..12]);
                        trials.push(Trial {
                            trial,
                            driver: d.clone(),
                            route: r.clone(),
                            method: Some(m.name.clone()),
                            references: Vec::new(),
                            clips,
                        });
                    }
                }
            }
        }
    }
    if trials.is_empty() {
        return Err(StudyError::data(
            &p.input,
            format!("no trial can be built: {}", skipped.first().cloned().unwrap_or_else(|| "no driver and route selected".into())),
        ));
    }

    let staging = Staging::start(&p.out, p.force, Resume::No)?;
    let clip_dir = staging.tmp.join(CLIPS);
    std::fs::create_dir_all(&clip_dir).map_err(crate::error::io_at(&clip_dir))?;
    progress.set_length(planned.len() as u64);
    progress.set_message("drawing the clips");
    let ego = VehicleParams::default();
    let list: Vec<&Planned> = planned.values().collect();
    let durations: Vec<f64> = list
        .par_iter()
        .map(|pl| Ok(clip::duration_s(&crate::sim::world::load(&datasets[&pl.dataset], &pl.drove, &pl.route)?)))
        .collect::<Result<_, StudyError>>()?;
    let speedup = clip::study_speedup(&durations, &c.clip);
    let keys: Vec<(ClipKey, u64)> = list
        .par_iter()
        .map(|pl| {
            let route = crate::sim::world::load(&datasets[&pl.dataset], &pl.drove, &pl.route)?;
            let (gif, png) = (clip_dir.join(format!("{}.gif", pl.id)), clip_dir.join(format!("{}.png", pl.id)));
            let camera = clip::camera_for(&c.clip, &datasets[&logs_root], &datasets[&pl.dataset], &route);
            let rendered = clip::render(&route, &c.clip, speedup, &ego, camera.as_ref(), &gif, &png)?;
            progress.inc(1);
            let scenario_type = crate::scenarios::scenario_type_of(&route.scenario).map_or("unknown", |t| t.as_str()).to_string();
            let with_camera = camera.is_some();
            Ok(ClipKey {
                clip: pl.id.clone(),
                role: pl.role,
                method: pl.method.clone(),
                driver: pl.driver.clone(),
                drove: pl.drove.clone(),
                route: pl.route.clone(),
                scenario: route.scenario.clone(),
                scenario_type,
                style: pl.style.clone(),
                dataset: pl.dataset.display().to_string(),
                speedup,
                frames: rendered.frames,
                features: clip::features(&route, &ego),
                camera: with_camera,
            })
            .map(|k| (k, rendered.bytes))
        })
        .collect::<Result<Vec<(ClipKey, u64)>, StudyError>>()?;
    let clip_bytes = keys.iter().map(|(_, b)| b).sum();
    progress.set_message("the routes' features over every driver");
    let shown: std::collections::BTreeSet<&String> = keys.iter().map(|(k, _)| &k.route).collect();
    let logs = &datasets[&logs_root];
    let pairs: Vec<(&String, &String)> =
        inputs.logged.iter().flat_map(|(d, rs)| rs.iter().filter(|r| shown.contains(r)).map(move |r| (r, d))).collect();
    let per_route: Vec<(String, clip::ClipFeatures)> = pairs
        .par_iter()
        .map(|(r, d)| Ok(((*r).clone(), clip::features(&crate::sim::world::load(logs, d, r)?, &ego))))
        .collect::<Result<_, StudyError>>()?;
    let mut grouped: BTreeMap<String, Vec<clip::ClipFeatures>> = BTreeMap::new();
    for (r, f) in per_route {
        grouped.entry(r).or_default().push(f);
    }
    let route_means = grouped.into_iter().map(|(r, f)| (r, design::RouteMeans::of(&f))).collect();
    let keys: Vec<ClipKey> = keys.into_iter().map(|(k, _)| k).collect();
    let shown: BTreeMap<&str, design::ShownClip> = keys
        .iter()
        .map(|k| (k.clip.as_str(), design::ShownClip { clip: k.clip.clone(), instruction: k.style.clone(), speedup: k.speedup }))
        .collect();
    let mut plan = design::assign(&trials, c.evaluators, c.raters(), c.seed, &secret, &|id| shown[id].clone());
    plan.design = c.design;
    let methods: Vec<String> = inputs.methods.iter().map(|m| m.name.clone()).collect();
    let key = Key {
        design: c.design,
        criteria: c.design.criteria().to_vec(),
        methods: methods.clone(),
        clips: keys,
        trials,
        skipped: skipped.clone(),
        route_means,
    };
    crate::files::write_json(&staging.tmp.join(KEY), &key)?;
    crate::files::write_json(&staging.tmp.join(ASSIGNMENT), &plan)?;
    let mut as_run = c.clone();
    as_run.secret = String::new();
    let toml = toml::to_string(&as_run).map_err(|e| StudyError::data(&staging.tmp.join(DESIGN_FILE), e.to_string()))?;
    let path = staging.tmp.join(DESIGN_FILE);
    std::fs::write(&path, toml).map_err(crate::error::io_at(&path))?;
    let report = ClipsReport {
        study: p.out.display().to_string(),
        design: c.design,
        drivers: inputs.drivers.len(),
        routes: inputs.routes.len(),
        methods,
        trials: key.trials.len(),
        clips: key.clips.len(),
        clip_frames: key.clips.iter().map(|k| k.frames).sum(),
        clip_bytes,
        with_camera: key.clips.iter().filter(|k| k.camera).count(),
        speedup,
        evaluators: plan.evaluators.len(),
        skipped,
    };
    staging.finish()?;
    Ok(report)
}

/// The driver's own logs shown as the reference: up to `reference_clips` of their routes
/// outside the study's (any of theirs when they logged no other), in a seeded order.
fn reference_routes(inputs: &sources::Inputs, d: &str, c: &StudyConfig) -> Vec<String> {
    let Some(mine) = inputs.logged.get(d) else { return Vec::new() };
    let mut pool: Vec<String> = mine.iter().filter(|r| !inputs.routes.contains(r)).cloned().collect();
    if pool.is_empty() {
        pool = mine.iter().cloned().collect();
    }
    Rng::stream(c.seed, &[Rng::label("study-references"), Rng::label(d)]).shuffle(&mut pool);
    // One more where the trial's own route could be among them.
    pool.truncate(c.reference_clips + usize::from(pool.iter().any(|r| inputs.routes.contains(r))));
    pool
}

/// The driver whose log of `route` stands for another driver's style: a seeded pick among the
/// others who logged it.
fn other_driver(inputs: &sources::Inputs, d: &str, route: &str, seed: u64) -> Option<String> {
    let others: Vec<&String> = inputs.logged.iter().filter(|(o, rs)| o.as_str() != d && rs.contains(route)).map(|(o, _)| o).collect();
    (!others.is_empty()).then(|| (*Rng::stream(seed, &[Rng::label("study-other"), Rng::label(d), Rng::label(route)]).choose(&others)).clone())
}
