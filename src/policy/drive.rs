//! `pdd sim`: one closed-loop episode on a route, in the log replay or the synthetic world,
//! with any driver at the wheel: the replayed human controls, synth's expert, a driver's own
//! latent style model, or a trained policy variant conditioned on a driver's profile (and an
//! instruction, for the variants that read one).

use super::context::Condition;
use super::load::LoadedPolicy;
use super::sim_driver::PolicyDriver;
use super::{PolicyError, Style, Variant};
use crate::dataset::Dataset;
use crate::error::ParamError;
use crate::instructions::InstructionSet;
use crate::sim::camera::Camera;
use crate::sim::models::{ExpertDriver, StyleDriver};
use crate::sim::synthetic::{SyntheticRoute, SyntheticSource};
use crate::sim::{run_episode, world, Driver, Episode, ReplayDriver, SimError, SimParams, WorldChoice, WorldKind, WorldRoute};
use crate::staging::{Resume, Staging};
use serde::Serialize;
use std::path::PathBuf;

/// Who drives.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Wheel {
    /// The logged controls, replayed.
    Replay,
    /// synth's expert (synthetic world).
    Expert,
    /// That driver's own latent style model (synthetic world).
    Driver(String),
    /// The trained policy variant.
    Policy,
}

impl std::str::FromStr for Wheel {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "replay" => Ok(Wheel::Replay),
            "expert" => Ok(Wheel::Expert),
            "policy" => Ok(Wheel::Policy),
            _ => match s.strip_prefix("driver:") {
                Some(id) if !id.is_empty() => Ok(Wheel::Driver(id.to_string())),
                _ => Err(format!("{s:?}: one of replay, expert, driver:ID, policy")),
            },
        }
    }
}

impl Wheel {
    pub fn name(&self) -> String {
        match self {
            Wheel::Replay => "human replay".into(),
            Wheel::Expert => "expert".into(),
            Wheel::Driver(id) => format!("driver {id}'s model"),
            Wheel::Policy => "policy".into(),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct DriveParams {
    pub dataset: PathBuf,
    /// The driver whose route is driven (its log, in the replay world).
    pub driver: String,
    pub route: String,
    /// Who drives; None: the policy with `policy`, else the replayed controls.
    pub wheel: Option<Wheel>,
    pub world: WorldChoice,
    /// The noise seed of a driver's own model; None: the dataset's seed (reproduces its log).
    pub seed: Option<u64>,
    /// A trained policy folder.
    pub policy: Option<PathBuf>,
    pub variant: Variant,
    /// Drive the variant's base with the identity residual (`pdd policy eval`'s base-alone
    /// row), not the residual's cell.
    pub base_alone: bool,
    /// EMB_DIR of `pdd encoders embed` (dmw and vanilla read z_p from it).
    pub embeddings: Option<PathBuf>,
    /// Condition on this driver's profile (default: `driver`).
    pub condition: Option<String>,
    /// A style instruction from the instruction set for the route's scenario.
    pub style: Option<Style>,
    /// Which of the style's three instructions: 0 explicit, 1 implicit, 2 very implicit.
    pub directness: usize,
    pub sim: SimParams,
    /// Where the dataset's source folder is now, when it moved (`--source-root`; see
    /// [`crate::convert::source_root`]).
    pub source_root: Option<PathBuf>,
    /// Write the policy's trace here, one JSON object: `world`, `route_m` (the points of the
    /// route's path) and `steps`, each frame's `world` (as [`super::observer::Observer`]
    /// reads it), `observation` (as `pdd.Policy.decide` reads it) and decision (`throttle`,
    /// `brake`, `steer`, `cell`; the residual's `command_mps` and `command_steer` and the
    /// safety layer's `bound_mps`), and for a policy with the image input the `thumbnail` it
    /// read (packed RGB as a list of bytes, [`LoadedPolicy::image_size`]).
    pub trace: Option<PathBuf>,
    /// Write the camera frame of every step here, `{step:05}.png` at the camera's resolution
    /// (what each thumbnail was box-downscaled from: what a CARLA camera hands the agent);
    /// policies with the image input on a re-rendered (synthetic PDD) camera only. The folder
    /// is replaced, and appears only when the episode has run.
    pub trace_camera: Option<PathBuf>,
}

#[derive(Debug, thiserror::Error)]
pub enum DriveError {
    #[error("{0}")]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error("{driver}/{route}: {cause}")]
    Route { driver: String, route: String, cause: SimError },
    #[error("policy: {0}")]
    Policy(#[from] PolicyError),
    #[error("the policy reads the camera: {0}")]
    Camera(SimError),
    #[error("the policy failed to decide: {0}")]
    Decision(String),
    #[error("--trace-camera: {0}")]
    CameraFrames(String),
    #[error("{0}")]
    Params(#[from] ParamError),
    #[error("{0}")]
    Common(#[from] crate::error::CommonError),
}

/// The episode and what drove it.
#[derive(Debug, Clone, Serialize)]
pub struct DriveReport {
    pub scenario: String,
    /// `human replay`, `expert`, `driver ID's model` or `policy VARIANT`.
    pub driven_by: String,
    pub world: WorldKind,
    pub instruction: Option<String>,
    pub episode: Episode,
}

/// The synthetic route of `p`, when the world chosen is the synthetic one.
pub fn synthetic_route(ds: &Dataset, world: WorldChoice, route: &str) -> Result<Option<SyntheticRoute>, SimError> {
    if world == WorldChoice::Replay {
        return Ok(None);
    }
    match SyntheticSource::of(ds)? {
        Some(src) => Ok(Some(src.route(route)?)),
        None if world == WorldChoice::Synthetic => Err(SimError::Data {
            path: ds.root.join(crate::synth::TRUTH_FILE),
            reason: "the synthetic world needs a dataset converted from `pdd synth` (its ground truth is missing)".into(),
        }),
        None => Ok(None),
    }
}

/// The staging folder of `--trace-camera`, refused where no frames are rendered (`size`:
/// the policy's thumbnail size; `camera`: the log replay's camera).
fn camera_frames(p: &DriveParams, size: Option<[usize; 2]>, camera: Option<&Camera>) -> Result<Option<Staging>, DriveError> {
    let Some(dir) = &p.trace_camera else { return Ok(None) };
    let why = match (size, camera) {
        (None, _) => format!("variant {} reads no images", p.variant.as_str()),
        (Some(_), Some(Camera::Logged(_))) => "this dataset's camera is its logged thumbnails (a synthetic PDD's camera is re-rendered)".into(),
        _ => return Ok(Some(Staging::start(dir, true, Resume::No)?)),
    };
    Err(ParamError::new("trace_camera", format!("no camera frames to write: {why}")).into())
}

/// The route in its world: synthetic when there is one, else the log replay.
fn world_of<'a>(
    synthetic: Option<&'a SyntheticRoute>,
    route: &'a world::LoggedRoute,
    camera: Option<&'a Camera>,
    size: Option<[usize; 2]>,
) -> WorldRoute<'a> {
    match synthetic {
        Some(s) => WorldRoute::Synthetic { route: s, log: Some(route), camera: size },
        None => WorldRoute::Replay { route, camera },
    }
}

pub fn run(p: &DriveParams) -> Result<DriveReport, DriveError> {
    p.sim.check()?;
    let ds = Dataset::open(&p.dataset)?.for_stage("pdd sim", p.source_root.clone());
    let at = |cause: SimError| DriveError::Route { driver: p.driver.clone(), route: p.route.clone(), cause };
    // A driver or route the dataset lacks: say which exist, not which file is missing.
    let keys = ds.route_keys()?;
    if !keys.iter().any(|(d, r)| *d == p.driver && *r == p.route) {
        let mut drivers: Vec<String> = keys.iter().map(|(d, _)| d.clone()).collect();
        drivers.dedup();
        let reason = if drivers.contains(&p.driver) {
            let routes: Vec<String> = keys.iter().filter(|(d, _)| *d == p.driver).map(|(_, r)| r.clone()).collect();
            ("route", format!("{}: driver {} has no log of it{}", p.route, p.driver, crate::error::nearest_names(&p.route, &routes)))
        } else {
            ("driver", format!("{}: no such driver in {}{}", p.driver, p.dataset.display(), crate::error::nearest_names(&p.driver, &drivers)))
        };
        return Err(ParamError::new(reason.0, reason.1).into());
    }
    let route = world::load(&ds, &p.driver, &p.route).map_err(at)?;
    let synthetic = synthetic_route(&ds, p.world, &p.route).map_err(at)?;
    let wheel = p.wheel.clone().unwrap_or(if p.policy.is_some() { Wheel::Policy } else { Wheel::Replay });
    let veh = crate::kinematics::VehicleParams::default();
    let needs_synthetic = |what: &str| -> Result<&SyntheticRoute, DriveError> {
        synthetic.as_ref().ok_or_else(|| {
            ParamError::new("wheel", format!("{what} drives only in the synthetic world (a synthetic PDD, world auto or synthetic)")).into()
        })
    };
    let report = |driven_by: String, instruction: Option<String>, episode: Episode| DriveReport {
        scenario: route.scenario.clone(),
        driven_by,
        world: episode.world,
        instruction,
        episode,
    };
    let drive = |w: WorldRoute<'_>, d: &mut dyn Driver| run_episode(w.scene(&p.sim), &p.driver, d, &p.sim, &veh);
    match wheel {
        Wheel::Replay => Ok(report(wheel.name(), None, drive(world_of(synthetic.as_ref(), &route, None, None), &mut ReplayDriver))),
        Wheel::Expert => {
            needs_synthetic("the expert")?;
            Ok(report(wheel.name(), None, drive(world_of(synthetic.as_ref(), &route, None, None), &mut ExpertDriver)))
        }
        Wheel::Driver(ref id) => {
            let s = needs_synthetic("a driver's own model")?;
            let seed = p.seed.unwrap_or(s.source.settings.seed);
            let (model, delay) = s.driver_model(id, seed).map_err(at)?;
            Ok(report(wheel.name(), None, drive(world_of(synthetic.as_ref(), &route, None, None), &mut StyleDriver::new(model, delay))))
        }
        Wheel::Policy => {
            let dir = p.policy.as_ref().ok_or_else(|| ParamError::new("policy", "the policy at the wheel needs --policy"))?;
            let mut policy = LoadedPolicy::load(dir, p.variant)?;
            policy.residual = !p.base_alone;
            let size = policy.image_size();
            let camera = match (size, &synthetic) {
                (Some(size), None) => Some(Camera::for_route(&ds, &route, size).map_err(DriveError::Camera)?),
                _ => None,
            };
            let z = match &p.embeddings {
                Some(e) => crate::dataset::embeddings::read(e)?,
                None => Default::default(),
            };
            let instruction = match p.style {
                Some(s) => {
                    let set = InstructionSet::builtin();
                    let list = set.of(&route.scenario, s);
                    let text = list.get(p.directness).ok_or_else(|| ParamError::new("directness", "0, 1 or 2"))?.text.clone();
                    Some((s, text))
                }
                None => None,
            };
            let text = instruction.as_ref().map(|i| i.1.clone());
            let cond = policy.condition(&z, &Condition { driver: p.condition.clone().unwrap_or_else(|| p.driver.clone()), instruction })?;
            let mut d = PolicyDriver::new(&policy, cond);
            if p.trace.is_some() {
                d = d.traced();
            }
            let frames = camera_frames(p, size, camera.as_ref())?;
            if let Some(s) = &frames {
                d = d.with_camera_frames(s.tmp.clone());
            }
            let episode = drive(world_of(synthetic.as_ref(), &route, camera.as_ref(), size), &mut d);
            let failed = d.error.clone().map(DriveError::Decision).or_else(|| d.frames_error.clone().map(DriveError::CameraFrames));
            if let Some(err) = failed {
                if let Some(s) = frames {
                    s.abandon()?;
                }
                return Err(err);
            }
            if let Some(s) = frames {
                s.finish()?;
            }
            if let (Some(path), Some(trace)) = (&p.trace, &d.trace) {
                // The path's points: the logged positions in the log replay (the observer
                // rebuilds the same path from them), the world's path in the synthetic world.
                let route_m: Vec<[f64; 2]> = match &synthetic {
                    None => route.frames.iter().map(|f| f.pos).collect(),
                    Some(s) => s.world.path.points().to_vec(),
                };
                crate::files::write_json(path, &serde_json::json!({ "world": episode.world, "route_m": route_m, "steps": trace }))?;
            }
            Ok(report(format!("policy {}", p.variant.as_str()), text, episode))
        }
    }
}
