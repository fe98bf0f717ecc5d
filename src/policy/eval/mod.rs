//! `pdd policy eval`: the paper's section 6 evaluation, closed loop in the simulator: on a
//! synthetic PDD in the synthetic world (the route's scene simulated again around whoever
//! drives), on recorded data in the log replay of the driver's own log. For every variant,
//! every style (none first, then the instructions, for the variants that read them), every
//! conditioning driver (in- and out-of-distribution) and every test route, the policy drives
//! the route ([`episodes`]); reference rows beside it: the human replay (the logged controls
//! driven again in the simulator; `pdd align-score`'s `human logs` score the logs as recorded),
//! and in the synthetic world synth's expert and each driver's own style model (the
//! reachable ceiling of alignment and driving score).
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
pub mod error;
pub mod folds;
pub mod params;
pub mod report;
pub mod tables;

pub use error::EvalError;
pub use params::{style_name, EvalConfig, EvalParams, EvalStyle};

use crate::align::score::SourceScore;
use crate::cluster::Clusters;
use crate::convert::{self, ConvertParams};
use crate::dataset::{Dataset, Splits};
use crate::error::io_at;
use crate::policy::load::LoadedPolicy;
use crate::policy::{files, PolicyError, Variant};
use crate::staging::{Resume, Staging};
use episodes::{EpisodeSummary, Reference, Replayed};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tables::RouteResult;

/// Name of the human-replay source.
pub const HUMAN: &str = "human-replay";
/// Name of the expert's source (synthetic world).
pub const EXPERT: &str = "expert";
/// Name of the source of each driver's own style model (synthetic world).
pub const OWN_MODEL: &str = "own-model";
/// Name of the source of the base alone (the identity residual).
pub const BASE: &str = "base";

/// One source of an evaluation: a reference driver, or a variant under one style.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Planned {
    Reference(Reference),
    /// The base of this variant with the identity residual.
    Base(Variant),
    Policy(Variant, EvalStyle),
}

impl Planned {
    fn name(self) -> String {
        match self {
            Planned::Reference(Reference::HumanReplay) => HUMAN.into(),
            Planned::Reference(Reference::Expert) => EXPERT.into(),
            Planned::Reference(Reference::OwnModel) => OWN_MODEL.into(),
            Planned::Base(_) => BASE.into(),
            Planned::Policy(v, style) => format!("{}/{}", v.as_str(), style_name(style)),
        }
    }

    /// The variant the source evaluates (none for the references and the base alone).
    fn variant(self) -> Option<Variant> {
        match self {
            Planned::Policy(v, _) => Some(v),
            Planned::Reference(_) | Planned::Base(_) => None,
        }
    }

    /// The trained variant the source drives with.
    fn loads(self) -> Option<Variant> {
        match self {
            Planned::Policy(v, _) | Planned::Base(v) => Some(v),
            Planned::Reference(_) => None,
        }
    }

    fn style(self) -> EvalStyle {
        match self {
            Planned::Policy(_, s) => s,
            Planned::Reference(_) | Planned::Base(_) => None,
        }
    }
}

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
    /// The same at each alternative k of the clusters, in their order.
    #[serde(default)]
    pub alignment_other_k: Vec<SourceScore>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EvalReport {
    pub policy: String,
    pub dataset: String,
    pub splits: String,
    pub clusters: Option<String>,
    /// The world the episodes ran in.
    pub world: crate::sim::WorldKind,
    /// Whether the replayed vehicles reacted to the ego (log replay).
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
    /// User studies' ratings of these roll-outs (`--ratings`, `pdd study score`): the Ratings
    /// columns of the tables.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ratings: Vec<crate::dataset::ratings::StudyRatings>,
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

/// The converted roll-outs of each variant's run without an instruction in EVAL_DIR, named
/// after the variant: what `pdd align-score` scores beside the human replay.
pub fn rollout_datasets(eval_dir: &Path) -> Result<Vec<crate::align::NamedDataset>, EvalError> {
    let r: EvalReport = crate::files::read_json(&eval_dir.join("eval.json"))?;
    Ok(r.sources
        .iter()
        .filter(|s| s.style == "none")
        .filter_map(|s| {
            s.variant.map(|v| crate::align::NamedDataset { name: v.as_str().to_string(), dataset: source_dir(eval_dir, &s.source).join("dataset") })
        })
        .collect())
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
    let frames = crate::policy::data::load(ds, &missing, None, crate::policy::data::BaseLabel::Target, 1.0)?;
    let idx: Vec<usize> =
        (0..frames.len()).filter(|&i| !splits.is_test_route(&frames.routes[frames.route_of[i]].route) && frames.has_expert(i)).collect();
    let fitted = crate::policy::data::Preferences::fit(&frames, &idx);
    prefs.raw.extend(fitted.raw);
    Ok(())
}

pub fn run(p: &EvalParams, progress: &indicatif::ProgressBar) -> Result<EvalReport, EvalError> {
    p.check()?;
    crate::staging::refuse_existing(&p.out, p.force)?;
    let c = &p.config;
    let start = Instant::now();
    // POLICY_DIR first: the split defaults to the one it was trained with.
    crate::files::expect_file(&p.policy, files::CONFIG, "the output folder of `pdd policy train`")?;
    let splits_path = p.splits.clone().unwrap_or_else(|| p.policy.join(files::SPLITS));
    let splits = Splits::read(&splits_path)?;
    let clusters = p.clusters.as_deref().map(Clusters::read).transpose()?;
    let ratings = p.ratings.iter().map(|s| crate::dataset::ratings::StudyRatings::read(s)).collect::<Result<Vec<_>, _>>()?;
    let views = clusters.as_ref().map_or_else(Vec::new, Clusters::views);
    let ds = Dataset::open(&p.dataset)?.for_stage("pdd policy eval", p.source_root.clone());
    let variants = variants_of(p)?;
    let drivers: Vec<String> = if c.drivers.is_empty() { splits.all_drivers() } else { c.drivers.clone() };
    let z_p = p.embeddings.as_deref().map(crate::dataset::embeddings::read).transpose()?.unwrap_or_default();

    progress.set_message("reading the logged test routes");
    let (replayed, missing) = episodes::load_routes(&ds, &drivers, &splits, image_input(p, &variants)?, c.world)?;
    let synthetic = replayed.first().is_some_and(|r| r.synthetic.is_some());
    let staging = Staging::start(&p.out, p.force, Resume::No)?;
    let x = Ctx {
        p,
        splits: &splits,
        views: &views,
        z_p: &z_p,
        replayed: &replayed,
        instructions: crate::instructions::InstructionSet::builtin(),
        dir: staging.tmp.clone(),
    };
    let plan = plan(c, &variants, synthetic);
    progress.set_length((plan.len() * replayed.len()) as u64);
    let profile_variant =
        [Variant::Dmw, Variant::Vanilla, Variant::StyleLabel].into_iter().find(|v| variants.contains(v)).or_else(|| variants.first().copied());
    let profile_key = replayed.first().map(|r| (r.route.driver.clone(), r.route.route.clone()));
    let (mut sources, mut results, mut summaries, mut profiles) = (Vec::new(), Vec::new(), Vec::new(), BTreeMap::new());
    let mut timing = Timing::default();
    let mut loaded: Option<(Variant, LoadedPolicy)> = None;
    for planned in plan {
        if let Some(v) = planned.loads().filter(|v| loaded.as_ref().map(|l| l.0) != Some(*v)) {
            loaded = Some((v, load_variant(p, v, &ds, &drivers, &splits)?));
        }
        if let Some((_, l)) = loaded.as_mut() {
            l.residual = !matches!(planned, Planned::Base(_));
        }
        let out = run_source(&x, planned, loaded.as_ref().map(|l| &l.1), progress)?;
        // The speed profiles: the references and the first instructed variant (dmw when evaluated).
        let variant = planned.variant();
        if variant.is_none() || variant == profile_variant {
            if let Some((e, _)) = profile_key.as_ref().and_then(|(d, r)| out.episodes.iter().find(|(e, _)| &e.driver == d && &e.route == r)) {
                let key = if variant.is_none() { planned.name() } else { style_name(planned.style()).into() };
                profiles.insert(key, e.trace.iter().map(|row| row.speed_mps).collect::<Vec<f64>>());
            }
        }
        results.extend(out.results);
        summaries.extend(out.summaries);
        timing.sources.push(out.timing);
        sources.push(out.run);
    }

    progress.set_message("tables and report");
    let chance = clusters.as_ref().map(|c| crate::align::score::chance_by_size(&c.cluster_sizes));
    let mut tables = tables::build(&results, &sources);
    tables.alignment = alignment_at_k(&ds, &views, &splits, &drivers, &sources)?;
    let mut report = EvalReport {
        policy: p.policy.display().to_string(),
        dataset: p.dataset.display().to_string(),
        splits: splits_path.display().to_string(),
        clusters: p.clusters.as_ref().map(|c| c.display().to_string()),
        world: if synthetic { crate::sim::WorldKind::Synthetic } else { crate::sim::WorldKind::Replay },
        reactive: c.sim.reactive && !synthetic,
        directness: c.directness,
        ood_drivers: drivers.iter().filter(|d| splits.is_ood(d)).cloned().collect(),
        drivers: drivers.clone(),
        test_routes: splits.test_routes.clone(),
        missing,
        sim_time_s: sources.iter().map(|s| s.sim_time_s).sum(),
        sources,
        tables,
        chance,
        ratings,
        files: Vec::new(),
        timing,
    };
    report.timing.sim_wall_s = report.timing.sources.iter().map(|s| s.sim_wall_s).sum();
    report.timing.real_time_factor = report.sim_time_s / report.timing.sim_wall_s.max(1e-9);
    let profile_title = profile_key.map(|(d, r)| format!("{d} on {r}"));
    report.timing.wall_s = start.elapsed().as_secs_f64();
    report::write(&x.dir, &mut report, &summaries, &profiles, profile_title.as_deref())?;
    staging.finish()?;
    Ok(report)
}

/// The thumbnail size the policy's variants read (None without the image input, or with
/// no variant to evaluate).
fn image_input(p: &EvalParams, variants: &[Variant]) -> Result<Option<[usize; 2]>, EvalError> {
    if variants.is_empty() {
        return Ok(None);
    }
    let cfg: crate::policy::PolicyConfig = crate::policy::read_json(&p.policy.join(files::CONFIG))?;
    Ok(cfg.inputs.contains(&crate::policy::params::ObsInput::Image).then_some(cfg.image_size))
}

/// Variant `v` of the policy, with the preference vectors of the evaluated drivers it lacks
/// (MORL-PD-like).
fn load_variant(p: &EvalParams, v: Variant, ds: &Dataset, drivers: &[String], splits: &Splits) -> Result<LoadedPolicy, EvalError> {
    let mut policy = LoadedPolicy::load(&p.policy, v)?;
    if v == Variant::PrefVector {
        extend_preferences(ds, &mut policy.prefs, drivers, splits)?;
    }
    Ok(policy)
}

/// The variants to evaluate: those named, else every variant POLICY_DIR holds.
fn variants_of(p: &EvalParams) -> Result<Vec<Variant>, EvalError> {
    let c = &p.config;
    let variants: Vec<Variant> = if c.variants.is_empty() {
        Variant::ALL.into_iter().filter(|v| p.policy.join(v.as_str()).join(crate::policy::train::MODEL).is_file()).collect()
    } else {
        c.variants.clone()
    };
    if variants.is_empty() && !c.human_replay {
        return Err(PolicyError::NotAPolicy { path: p.policy.clone(), reason: "no trained variant".into() }.into());
    }
    Ok(variants)
}

/// The sources in order: the human replay, the expert and the drivers' own models (in the
/// synthetic world, with `references`), then each variant without an instruction and, for
/// the variants that read one, under each style.
fn plan(c: &EvalConfig, variants: &[Variant], synthetic: bool) -> Vec<Planned> {
    let mut plan = Vec::new();
    if c.human_replay {
        plan.push(Planned::Reference(Reference::HumanReplay));
    }
    if c.references && synthetic {
        plan.extend([Planned::Reference(Reference::Expert), Planned::Reference(Reference::OwnModel)]);
    }
    if let Some(&v) = variants.first().filter(|_| c.base_alone) {
        plan.push(Planned::Base(v));
    }
    for &v in variants {
        plan.push(Planned::Policy(v, None));
        if v.instructed() {
            plan.extend(c.styles.iter().map(|&s| Planned::Policy(v, Some(s))));
        }
    }
    plan
}

/// What every source of an evaluation shares.
struct Ctx<'a> {
    p: &'a EvalParams,
    splits: &'a Splits,
    /// The clusters' fits, the chosen k first (none without clusters).
    views: &'a [Clusters],
    z_p: &'a crate::dataset::embeddings::UserEmbeddings,
    replayed: &'a [Replayed],
    instructions: crate::instructions::InstructionSet,
    /// The staging folder of EVAL_DIR.
    dir: PathBuf,
}

/// One source's episodes and what was measured of them.
struct SourceOutcome {
    episodes: Vec<(crate::sim::Episode, Vec<usize>)>,
    run: SourceRun,
    results: Vec<RouteResult>,
    summaries: Vec<EpisodeSummary>,
    timing: SourceTiming,
}

/// Simulates one source (a reference driver, or `policy` under a style) on every route,
/// then writes, converts, measures and scores its roll-outs.
fn run_source(x: &Ctx<'_>, planned: Planned, policy: Option<&LoadedPolicy>, progress: &indicatif::ProgressBar) -> Result<SourceOutcome, EvalError> {
    let (p, c) = (x.p, &x.p.config);
    let (variant, style) = (planned.variant(), planned.style());
    let source = planned.name();
    progress.set_message(format!("simulating {source}"));
    let source_start = Instant::now();
    let t = Instant::now();
    let eps = match (planned, policy) {
        (Planned::Reference(who), _) => episodes::drive_reference(x.replayed, who, &c.sim)?,
        (Planned::Policy(..) | Planned::Base(_), Some(policy)) => {
            episodes::drive_policy(policy, x.replayed, x.z_p, &x.instructions, style, c.directness, &c.sim, c.batch)?
        }
        (Planned::Policy(..) | Planned::Base(_), None) => {
            return Err(PolicyError::NotAPolicy { path: p.policy.clone(), reason: "not loaded".into() }.into())
        }
    };
    let sim_wall_s = t.elapsed().as_secs_f64();
    progress.inc(x.replayed.len() as u64);

    progress.set_message(format!("writing and converting {source}"));
    let sdir = source_dir(&x.dir, &source);
    let tag = |e: &crate::sim::Episode, r: &Replayed| crate::sim::rollout::RolloutTag {
        policy: p.policy.display().to_string(),
        variant: variant.map_or(source.clone(), |v| v.as_str().to_string()),
        conditioning_driver: r.route.driver.clone(),
        logged_driver: r.route.driver.clone(),
        style: style_name(style).into(),
        instruction: episodes::instruction(&x.instructions, &r.route.scenario, style, c.directness).map(|i| i.1),
        world: e.world,
        reactive: c.sim.reactive && e.world == crate::sim::WorldKind::Replay,
        end: e.end,
        route_completion: e.route_completion,
        driving_score: e.driving_score,
        success: e.success,
        infractions: e.infractions.clone(),
    };
    let (frames, convert_diagnostics) = convert_rollouts(x, &sdir, &eps, &tag)?;
    let stats = sdir.join("stats");
    let dataset = sdir.join("dataset");
    let sp = crate::stats::StatsParams {
        dataset: dataset.clone(),
        out: stats.clone(),
        write_dataset_stats: false,
        config: p.stats.clone(),
        ..crate::stats::StatsParams::default()
    };
    crate::stats::run(&sp, &indicatif::ProgressBar::hidden())?;
    let collided: std::collections::BTreeSet<(&str, &str)> =
        eps.iter().filter(|(e, _)| e.end == crate::sim::End::Collision).map(|(e, _)| (e.driver.as_str(), e.route.as_str())).collect();
    let flag = |d: &str, r: &str| collided.contains(&(d, r));
    let mut scored = crate::align::score_dataset(&Dataset::open(&dataset)?, &source, x.views, x.splits, None, &flag)?.into_iter();
    let (alignment, assigned) = scored.next().map_or((None, Vec::new()), |(s, rows)| (Some(s), rows));
    let alignment_other_k = scored.map(|s| s.0).collect();
    let results = tables::route_results(&source, style, &stats, p.stats.comfort_mode, &eps, x.replayed, x.splits, &assigned)?;
    let summaries = eps.iter().zip(x.replayed).map(|((e, cells), r)| EpisodeSummary::of(&source, variant, style, e, cells, r, x.splits)).collect();
    let sim_time_s: f64 = eps.iter().map(|(e, _)| e.sim_time_s).sum();
    let timing = SourceTiming {
        source: source.clone(),
        sim_wall_s,
        real_time_factor: sim_time_s / sim_wall_s.max(1e-9),
        wall_s: source_start.elapsed().as_secs_f64(),
    };
    let run = SourceRun {
        source,
        variant,
        style: style_name(style).into(),
        episodes: eps.len(),
        sim_time_s,
        frames,
        convert_diagnostics,
        alignment,
        alignment_other_k,
    };
    Ok(SourceOutcome { episodes: eps, run, results, summaries, timing })
}

/// The Alignment Score summaries at each of the clusters' k (none without clusters): every
/// scored source without an instruction (as Table 3), and the references made from the dataset's logged test routes of the
/// evaluated drivers.
fn alignment_at_k(
    ds: &Dataset,
    views: &[Clusters],
    splits: &Splits,
    drivers: &[String],
    sources: &[SourceRun],
) -> Result<Vec<crate::align::references::AlignAtK>, EvalError> {
    if views.is_empty() {
        return Ok(Vec::new());
    }
    let no_flags = |_: &str, _: &str| false;
    let logs = crate::align::score_dataset(ds, "human logs", views, splits, Some(&splits.test_routes), &no_flags)?;
    let answers = ds.answers()?;
    Ok(views
        .iter()
        .zip(logs)
        .enumerate()
        .map(|(v, (view, (_, rows)))| {
            let refs = crate::align::references::references(view, splits, &rows, Some(&answers), Some(drivers));
            let scores: Vec<&SourceScore> = sources
                .iter()
                .filter(|s| s.style == "none")
                .filter_map(|s| if v == 0 { s.alignment.as_ref() } else { s.alignment_other_k.get(v - 1) })
                .collect();
            crate::align::references::AlignAtK::new(view, &scores, refs)
        })
        .collect())
}

/// Writes a source's episodes as raw roll-outs under `sdir/raw` and converts them into
/// `sdir/dataset` (the raw folder is removed unless kept): (frames converted, diagnostics
/// other than the expected missing questionnaires).
fn convert_rollouts(
    x: &Ctx<'_>,
    sdir: &Path,
    eps: &[(crate::sim::Episode, Vec<usize>)],
    tag: &(dyn Fn(&crate::sim::Episode, &Replayed) -> crate::sim::rollout::RolloutTag + Sync),
) -> Result<(u64, usize), EvalError> {
    let raw = sdir.join("raw");
    std::fs::create_dir_all(&raw).map_err(io_at(&raw))?;
    episodes::write_rollouts(&raw, x.replayed, eps, tag)?;
    // Converted inside EVAL.partial, recorded as found once it is renamed to EVAL.
    let relocation = Some((x.dir.to_path_buf(), x.p.out.clone()));
    let cp = ConvertParams { raw: raw.clone(), out: sdir.join("dataset"), relocation, ..ConvertParams::default() };
    let cr = convert::run(&cp, &indicatif::ProgressBar::hidden())?;
    let diagnostics =
        cr.diagnostics_summary.iter().filter(|(a, _)| a.is_problem() && **a != convert::diagnostics::Action::DriverIncomplete).map(|(_, n)| n).sum();
    if !x.p.config.keep_raw {
        std::fs::remove_dir_all(&raw).map_err(io_at(&raw))?;
    }
    Ok((cr.counts.frames, diagnostics))
}
