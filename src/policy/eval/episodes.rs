//! The episodes of an evaluation: each conditioning driver's own logs of the test routes
//! (with what roll-outs copy from them) and, on a synthetic PDD, the routes' synthetic
//! world; the human replay of their controls, the reference drivers (synth's expert and each
//! driver's own style model, synthetic world only), a policy variant at the wheel under one
//! style (episodes batched in lock step, chunks on all cores), and the roll-outs written in
//! the pdd-raw layout.

use super::params::EvalStyle;
use crate::dataset::{Dataset, Splits};
use crate::instructions::InstructionSet;
use crate::kinematics::VehicleParams;
use crate::policy::context::Condition;
use crate::policy::load::LoadedPolicy;
use crate::policy::sim_driver::{drive_many, Job};
use crate::policy::{PolicyError, Style, Variant};
use crate::sim::camera::Camera;
use crate::sim::models::{ExpertDriver, StyleDriver};
use crate::sim::rollout::{self, LogDetail, RolloutTag};
use crate::sim::synthetic::{SyntheticRoute, SyntheticSource};
use crate::sim::{run_episode, world, Driver, End, Episode, ReplayDriver, SimError, SimParams, WorldChoice, WorldRoute};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// One driver's log of one test route, and the route's synthetic world when it runs there.
pub struct Replayed {
    pub route: world::LoggedRoute,
    /// What an image policy sees on the recorded route.
    pub camera: Option<Camera>,
    pub detail: LogDetail,
    pub scenario_type: String,
    pub synthetic: Option<SyntheticRoute>,
    /// The thumbnail size an image policy reads.
    pub image: Option<[usize; 2]>,
}

impl Replayed {
    /// The route in the world its episodes run in.
    pub fn world(&self) -> WorldRoute<'_> {
        match &self.synthetic {
            Some(s) => WorldRoute::Synthetic { route: s, log: Some(&self.route), camera: self.image },
            None => WorldRoute::Replay { route: &self.route, camera: self.camera.as_ref() },
        }
    }
}

/// The logs of `drivers` on the split's test routes, in (driver, route) order, and the
/// pairs the dataset lacks; with `image`, each with its thumbnails of that size. In the
/// synthetic world (`world`, on a synthetic PDD) each also gets its route's scene.
pub fn load_routes(
    ds: &Dataset,
    drivers: &[String],
    splits: &Splits,
    image: Option<[usize; 2]>,
    world: WorldChoice,
) -> Result<(Vec<Replayed>, Vec<String>), SimError> {
    let source = match world {
        WorldChoice::Replay => None,
        _ => SyntheticSource::of(ds)?,
    };
    if world == WorldChoice::Synthetic && source.is_none() {
        return Err(SimError::Data {
            path: ds.root.join(crate::synth::TRUTH_FILE),
            reason: "the synthetic world needs a dataset converted from `pdd synth` (its ground truth is missing)".into(),
        });
    }
    let mut scenes: BTreeMap<String, SyntheticRoute> = BTreeMap::new();
    if let Some(src) = &source {
        for r in &splits.test_routes {
            scenes.insert(r.clone(), src.route(r)?);
        }
    }
    let present: std::collections::BTreeSet<(String, String)> = ds.route_keys()?.into_iter().collect();
    let type_of = splits.test_route_types();
    let pairs: Vec<(String, String)> = drivers.iter().flat_map(|d| splits.test_routes.iter().map(move |r| (d.clone(), r.clone()))).collect();
    let missing = pairs.iter().filter(|k| !present.contains(*k)).map(|(d, r)| format!("{d}/{r}")).collect();
    // Sequential: polars runs each scan on its own thread pool (called from rayon's
    // workers, the nested pools overflowed a worker's stack).
    let loaded: Result<Vec<Replayed>, SimError> = pairs
        .iter()
        .filter(|k| present.contains(*k))
        .map(|(d, r)| {
            let route = world::load(ds, d, r)?;
            let synthetic = scenes.get(r).cloned();
            let camera = match synthetic {
                None => image.map(|size| Camera::for_route(ds, &route, size)).transpose()?,
                Some(_) => None,
            };
            let detail = rollout::load_detail(ds, &route)?;
            let scenario_type = type_of.get(r.as_str()).copied().unwrap_or(detail.meta.scenario_type.as_str()).to_string();
            Ok(Replayed { route, camera, detail, scenario_type, synthetic, image })
        })
        .collect();
    Ok((loaded?, missing))
}

/// The instruction of `style` for `scenario` at `directness`, from `set`.
pub fn instruction(set: &InstructionSet, scenario: &str, style: EvalStyle, directness: usize) -> Option<(Style, String)> {
    let s = style?;
    set.of(scenario, s).get(directness).map(|i| (s, i.text.clone()))
}

/// A driver that is not a policy: the replayed human controls, or one of synth's models.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reference {
    /// The logged controls.
    HumanReplay,
    /// synth's expert (synthetic world).
    Expert,
    /// The route's driver's own latent style model on the dataset's seed (synthetic world).
    OwnModel,
}

/// `who` at the wheel of every route (in parallel).
pub fn drive_reference(routes: &[Replayed], who: Reference, p: &SimParams) -> Result<Vec<(Episode, Vec<usize>)>, SimError> {
    let veh = VehicleParams::default();
    routes
        .par_iter()
        .map(|r| {
            let mut d: Box<dyn Driver> = match (who, &r.synthetic) {
                (Reference::HumanReplay, _) => Box::new(ReplayDriver),
                (Reference::Expert, _) => Box::new(ExpertDriver),
                (Reference::OwnModel, Some(s)) => {
                    let (model, delay) = s.driver_model(&r.route.driver, s.source.settings.seed)?;
                    Box::new(StyleDriver::new(model, delay))
                }
                (Reference::OwnModel, None) => {
                    return Err(SimError::Data {
                        path: r.detail.meta.route_id.clone().into(),
                        reason: "a driver's own model needs the synthetic world".into(),
                    })
                }
            };
            Ok((run_episode(r.world().scene(p), &r.route.driver, d.as_mut(), p, &veh), Vec::new()))
        })
        .collect()
}

/// `policy` under `style` on every route, each conditioned on the route's own driver.
#[allow(clippy::too_many_arguments)]
pub fn drive_policy(
    policy: &LoadedPolicy,
    routes: &[Replayed],
    z_p: &BTreeMap<String, Vec<f64>>,
    set: &InstructionSet,
    style: EvalStyle,
    directness: usize,
    p: &SimParams,
    batch: usize,
) -> Result<Vec<(Episode, Vec<usize>)>, PolicyError> {
    let style = if policy.variant.instructed() { style } else { None };
    let jobs: Vec<Job<'_>> = routes
        .iter()
        .map(|r| {
            let c = Condition { driver: r.route.driver.clone(), instruction: instruction(set, &r.route.scenario, style, directness) };
            Ok(Job { world: r.world(), driver: r.route.driver.clone(), cond: policy.condition(z_p, &c)? })
        })
        .collect::<Result<_, PolicyError>>()?;
    let veh = VehicleParams::default();
    let chunks: Result<Vec<Vec<(Episode, Vec<usize>)>>, PolicyError> = jobs.par_chunks(batch).map(|c| drive_many(policy, c, p, &veh)).collect();
    Ok(chunks?.into_iter().flatten().collect())
}

/// Writes every episode as a roll-out under `raw` (in parallel).
pub fn write_rollouts(
    raw: &Path,
    routes: &[Replayed],
    eps: &[(Episode, Vec<usize>)],
    tag: &(dyn Fn(&Episode, &Replayed) -> RolloutTag + Sync),
) -> Result<(), SimError> {
    let half = VehicleParams::default().half_length_m;
    routes.par_iter().zip(eps.par_iter()).try_for_each(|(r, (e, _))| rollout::write(raw, &r.route, &r.detail, e, &tag(e, r), half).map(|_| ()))
}

/// One line of episodes.jsonl.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSummary {
    pub source: String,
    pub variant: Option<Variant>,
    pub style: String,
    pub driver_id: String,
    /// `id` or `ood`.
    pub split: String,
    pub route_id: String,
    pub scenario: String,
    pub scenario_type: String,
    /// The world it ran in.
    pub world: crate::sim::WorldKind,
    pub end: End,
    pub route_completion: f64,
    pub driving_score: f64,
    pub success: bool,
    pub infractions: Vec<crate::sim::score::Infraction>,
    pub sim_time_s: f64,
    /// How often each residual cell was chosen (policies only; cell 24 is the base action).
    pub cells: BTreeMap<usize, usize>,
}

impl EpisodeSummary {
    pub fn of(source: &str, variant: Option<Variant>, style: EvalStyle, e: &Episode, cells: &[usize], r: &Replayed, splits: &Splits) -> Self {
        let mut hist = BTreeMap::new();
        for &c in cells {
            *hist.entry(c).or_insert(0) += 1;
        }
        EpisodeSummary {
            source: source.into(),
            variant,
            style: super::style_name(style).into(),
            driver_id: e.driver.clone(),
            split: splits.label(&e.driver).into(),
            route_id: e.route.clone(),
            scenario: r.route.scenario.clone(),
            scenario_type: r.scenario_type.clone(),
            world: e.world,
            end: e.end,
            route_completion: e.route_completion,
            driving_score: e.driving_score,
            success: e.success,
            infractions: e.infractions.clone(),
            sim_time_s: e.sim_time_s,
            cells: hist,
        }
    }
}
