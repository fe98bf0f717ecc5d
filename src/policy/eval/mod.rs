//! `pdd policy eval`: the paper's section 6 evaluation, closed loop in the log-replay
//! simulator. For every variant, every style (none first, then the instructions, for the
//! variants that read them), every conditioning driver (in- and out-of-distribution) and
//! every test route, the policy drives the driver's own log of the route ([`episodes`]).
//! The roll-outs are written in the pdd-raw layout, converted with `pdd convert`, measured
//! with `pdd stats` and scored with `pdd align-score`'s code, then gathered into the
//! paper's Tables 1–3 ([`tables`]) and written as JSON, Markdown, HTML and plots
//! ([`report`]).
//!
//! EVAL_DIR: `eval.json`, `eval.md`, `eval.html`, `episodes.jsonl` (one line per episode),
//! `timing.json` (wall-clock times, kept apart so the other files are reproducible),
//! `plots/{speed_profiles,alignment_by_driver}.svg`, and per source (`human-replay`,
//! `VARIANT/STYLE`) `rollouts/SOURCE/{dataset,stats}` (and `raw` with `keep_raw`).

pub mod episodes;
pub mod errors;
pub mod params;
pub mod report;
pub mod tables;

pub use errors::EvalError;
pub use params::{style_name, EvalParams, EvalStyle};

use crate::align::score::SourceScore;
use crate::artifact::Splits;
use crate::cluster::Clusters;
use crate::convert::{self, ConvertParams};
use crate::policy::load::LoadedPolicy;
use crate::policy::{files, PolicyError, Variant};
use crate::staging::{io_at, Staging};
use crate::stats::scan::Dataset;
use episodes::{EpisodeSummary, Replayed};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tables::RouteResult;

/// Name of the human-replay source.
pub const HUMAN: &str = "human-replay";

/// One evaluated source: a variant under one style, or the human replay.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourceRun {
    pub source: String,
    pub variant: Option<Variant>,
    pub style: String,
    pub episodes: usize,
    pub sim_time_s: f64,
    /// Frames converted, and conversion diagnostics other than the expected missing
    /// questionnaires.
    pub frames: u64,
    pub convert_diagnostics: usize,
    pub alignment: Option<SourceScore>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EvalReport {
    pub policy: String,
    pub dataset: String,
    pub splits: String,
    pub clusters: Option<String>,
    pub reactive: bool,
    pub directness: usize,
    pub drivers: Vec<String>,
    /// Those of them out of distribution.
    pub ood_drivers: Vec<String>,
    pub test_routes: Vec<String>,
    /// Recordings of the split that the dataset lacks, left out.
    pub missing: Vec<String>,
    pub sources: Vec<SourceRun>,
    pub tables: tables::Tables,
    /// Chance level of the Alignment Score (cluster sizes' frequencies), when scored.
    pub chance: Option<f64>,
    pub sim_time_s: f64,
    pub files: Vec<String>,
    /// Wall-clock times, written to timing.json apart from the reproducible outputs.
    #[serde(skip)]
    pub timing: Timing,
}

/// How long the evaluation took (timing.json).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// The whole evaluation.
    pub wall_s: f64,
    /// The simulation alone, and simulated seconds per wall-clock second of it.
    pub sim_wall_s: f64,
    pub real_time_factor: f64,
    pub sources: Vec<SourceTiming>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SourceTiming {
    pub source: String,
    /// The simulation, and simulated seconds per wall-clock second of it.
    pub sim_wall_s: f64,
    pub real_time_factor: f64,
    /// Simulation, writing, converting, measuring and scoring.
    pub wall_s: f64,
}

/// The folder of a source's roll-outs under EVAL_DIR.
pub fn source_dir(out: &Path, source: &str) -> PathBuf {
    out.join("rollouts").join(source)
}

/// Extends `prefs` with the preference vectors of `drivers` it lacks (out-of-distribution
/// drivers), fitted on their training-route frames and standardised with the training fit.
fn extend_preferences(ds: &Dataset, prefs: &mut crate::policy::data::Preferences, drivers: &[String], splits: &Splits) -> Result<(), PolicyError> {
    let missing: Vec<String> = drivers.iter().filter(|d| !prefs.raw.contains_key(*d)).cloned().collect();
    if missing.is_empty() {
        return Ok(());
    }
    let frames = crate::policy::data::load(ds, &missing, None)?;
    let idx: Vec<usize> =
        (0..frames.len()).filter(|&i| !splits.is_test_route(&frames.routes[frames.route_of[i]].route) && frames.has_expert(i)).collect();
    let fitted = crate::policy::data::Preferences::fit(&frames, &idx);
    prefs.raw.extend(fitted.raw);
    Ok(())
}

pub fn run(p: &EvalParams, progress: &indicatif::ProgressBar) -> Result<EvalReport, EvalError> {
    p.check()?;
    crate::staging::refuse_existing(&p.out, p.force)?;
    let start = Instant::now();
    let splits_path = p.splits.clone().unwrap_or_else(|| p.policy.join(files::SPLITS));
    let splits = Splits::read(&splits_path)?;
    let clusters = p.clusters.as_deref().map(Clusters::read).transpose()?;
    let ds = Dataset::open(&p.dataset)?;
    let variants: Vec<Variant> = if p.variants.is_empty() {
        Variant::ALL.into_iter().filter(|v| p.policy.join(v.as_str()).join(crate::policy::train::MODEL).is_file()).collect()
    } else {
        p.variants.clone()
    };
    if variants.is_empty() && !p.human_replay {
        return Err(PolicyError::NotAPolicy { path: p.policy.clone(), reason: "no trained variant".into() }.into());
    }
    let drivers: Vec<String> = if p.drivers.is_empty() {
        let mut d: Vec<String> = splits.id_drivers.iter().chain(&splits.ood_drivers).cloned().collect();
        d.sort();
        d
    } else {
        p.drivers.clone()
    };
    let z_p = match &p.embeddings {
        Some(e) => crate::augment::read_embeddings(e)?,
        None => BTreeMap::new(),
    };

    progress.set_message("reading the logged test routes");
    let image = if variants.is_empty() {
        None
    } else {
        let cfg: crate::policy::PolicyConfig = crate::policy::read_json(&p.policy.join(files::CONFIG))?;
        cfg.inputs.contains(&crate::policy::hyperparams::ObsInput::Image).then_some(cfg.image_size)
    };
    let (replayed, missing) = episodes::load_routes(&ds, &drivers, &splits, image)?;
    let staging = Staging::begin(&p.out).map_err(io_at(&p.out))?;
    let dir = staging.tmp.clone();
    let mut sources = Vec::new();
    let mut results: Vec<RouteResult> = Vec::new();
    let mut summaries: Vec<EpisodeSummary> = Vec::new();
    let mut profiles: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let profile_key = replayed.first().map(|r| (r.route.driver.clone(), r.route.route.clone()));

    let mut plan: Vec<(Option<Variant>, EvalStyle)> = Vec::new();
    if p.human_replay {
        plan.push((None, None));
    }
    for &v in &variants {
        plan.push((Some(v), None));
        if v.instructed() {
            plan.extend(p.styles.iter().map(|&s| (Some(v), Some(s))));
        }
    }
    progress.set_length((plan.len() * replayed.len()) as u64);
    let profile_variant =
        [Variant::Dmw, Variant::Vanilla, Variant::StyleLabel].into_iter().find(|v| variants.contains(v)).or_else(|| variants.first().copied());
    let mut loaded: Option<(Variant, LoadedPolicy)> = None;
    let mut timing = Timing::default();
    let instructions = crate::policy::instructions::InstructionSet::builtin();
    for (variant, style) in plan {
        let source = variant.map_or(HUMAN.to_string(), |v| format!("{}/{}", v.as_str(), style_name(style)));
        progress.set_message(format!("simulating {source}"));
        let source_start = Instant::now();
        if let Some(v) = variant.filter(|v| loaded.as_ref().map(|l| l.0) != Some(*v)) {
            let mut policy = LoadedPolicy::load(&p.policy, v)?;
            if v == Variant::PrefVector {
                extend_preferences(&ds, &mut policy.prefs, &drivers, &splits)?;
            }
            loaded = Some((v, policy));
        }
        let t = Instant::now();
        let eps = match variant {
            None => episodes::replay_human(&replayed, &p.sim),
            Some(_) => {
                let policy =
                    loaded.as_ref().map(|l| &l.1).ok_or_else(|| PolicyError::NotAPolicy { path: p.policy.clone(), reason: "not loaded".into() })?;
                episodes::drive_policy(policy, &replayed, &z_p, &instructions, style, p.directness, &p.sim, p.batch)?
            }
        };
        let sim_wall_s = t.elapsed().as_secs_f64();
        progress.inc(replayed.len() as u64);
        // The speed profiles: the human replay and the first instructed variant (dmw when evaluated).
        if variant.is_none() || variant == profile_variant {
            if let Some((d, r)) = &profile_key {
                if let Some((e, _)) = eps.iter().find(|(e, _)| &e.driver == d && &e.route == r) {
                    profiles.insert(
                        if variant.is_none() { HUMAN.into() } else { style_name(style).into() },
                        e.trace.iter().map(|row| row.speed_mps).collect(),
                    );
                }
            }
        }

        progress.set_message(format!("writing and converting {source}"));
        let sdir = source_dir(&dir, &source);
        let raw = sdir.join("raw");
        std::fs::create_dir_all(&raw).map_err(io_at(&raw))?;
        let tag = |e: &crate::sim::Episode, r: &Replayed| crate::sim::rollout::RolloutTag {
            policy: p.policy.display().to_string(),
            variant: variant.map_or(HUMAN.to_string(), |v| v.as_str().to_string()),
            conditioning_driver: r.route.driver.clone(),
            logged_driver: r.route.driver.clone(),
            style: style_name(style).into(),
            instruction: episodes::instruction(&instructions, &r.route.scenario, style, p.directness).map(|i| i.1),
            reactive: p.sim.reactive,
            end: e.end,
            route_completion: e.route_completion,
            driving_score: e.driving_score,
            success: e.success,
            infractions: e.infractions.clone(),
        };
        episodes::write_rollouts(&raw, &replayed, &eps, &tag)?;
        let dataset = sdir.join("dataset");
        let cr =
            convert::run(&ConvertParams { raw: raw.clone(), out: dataset.clone(), ..ConvertParams::default() }, &indicatif::ProgressBar::hidden())?;
        let convert_diagnostics =
            cr.diagnostics_summary.iter().filter(|(a, _)| **a != convert::diagnostics::Action::DriverIncomplete).map(|(_, n)| n).sum();
        if !p.keep_raw {
            std::fs::remove_dir_all(&raw).map_err(io_at(&raw))?;
        }
        let stats = sdir.join("stats");
        let sp = crate::stats::StatsParams {
            dataset: dataset.clone(),
            out: stats.clone(),
            write_dataset_stats: false,
            ..crate::stats::StatsParams::default()
        };
        crate::stats::run(&sp, &indicatif::ProgressBar::hidden())?;
        let rds = Dataset::open(&dataset)?;
        let (alignment, assigned) = match &clusters {
            Some(c) => {
                let (s, rows) = crate::align::score_dataset(&rds, &source, c, &splits, None)?;
                (Some(s), rows)
            }
            None => (None, Vec::new()),
        };
        let rs = tables::route_results(&source, style, &stats, &eps, &replayed, &splits, &assigned)?;
        summaries.extend(eps.iter().zip(&replayed).map(|((e, cells), r)| EpisodeSummary::of(&source, variant, style, e, cells, r, &splits)));
        results.extend(rs);
        let sim_time_s: f64 = eps.iter().map(|(e, _)| e.sim_time_s).sum();
        timing.sources.push(SourceTiming {
            source: source.clone(),
            sim_wall_s,
            real_time_factor: sim_time_s / sim_wall_s.max(1e-9),
            wall_s: source_start.elapsed().as_secs_f64(),
        });
        sources.push(SourceRun {
            source,
            variant,
            style: style_name(style).into(),
            episodes: eps.len(),
            sim_time_s,
            frames: cr.counts.frames,
            convert_diagnostics,
            alignment,
        });
    }

    progress.set_message("tables and report");
    let chance = clusters.as_ref().map(|c| crate::align::score::chance_by_size(&c.cluster_sizes));
    let tables = tables::build(&results, &sources);
    let mut report = EvalReport {
        policy: p.policy.display().to_string(),
        dataset: p.dataset.display().to_string(),
        splits: splits_path.display().to_string(),
        clusters: p.clusters.as_ref().map(|c| c.display().to_string()),
        reactive: p.sim.reactive,
        directness: p.directness,
        ood_drivers: drivers.iter().filter(|d| splits.is_ood(d)).cloned().collect(),
        drivers,
        test_routes: splits.test_routes.clone(),
        missing,
        sim_time_s: sources.iter().map(|s| s.sim_time_s).sum(),
        sources,
        tables,
        chance,
        files: Vec::new(),
        timing,
    };
    report.timing.sim_wall_s = report.timing.sources.iter().map(|s| s.sim_wall_s).sum();
    report.timing.real_time_factor = report.sim_time_s / report.timing.sim_wall_s.max(1e-9);
    let profile_title = profile_key.map(|(d, r)| format!("{d} on {r}"));
    report.timing.wall_s = start.elapsed().as_secs_f64();
    report::write(&dir, &mut report, &summaries, &profiles, profile_title.as_deref())?;
    staging.finish().map_err(io_at(&p.out))?;
    Ok(report)
}
