//! `pdd sim`: one closed-loop episode on a logged route, driven by the replayed human
//! controls or by a trained policy variant conditioned on a driver's profile (and an
//! instruction, for the variants that read one).

use super::context::Condition;
use super::instructions::InstructionSet;
use super::load::LoadedPolicy;
use super::sim_driver::PolicyDriver;
use super::{PolicyError, Style, Variant};
use crate::dataset::Dataset;
use crate::error::ParamError;
use crate::sim::camera::Camera;
use crate::sim::{simulate, simulate_with_camera, world, Episode, ReplayDriver, SimError, SimParams};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Debug, Clone, PartialEq)]
pub struct DriveParams {
    pub dataset: PathBuf,
    /// The driver whose logged route is replayed.
    pub driver: String,
    pub route: String,
    /// A trained policy folder; without it the logged controls are replayed.
    pub policy: Option<PathBuf>,
    pub variant: Variant,
    /// EMB_DIR of `pdd encoders embed` (dmw and vanilla read z_p from it).
    pub embeddings: Option<PathBuf>,
    /// Condition on this driver's profile (default: `driver`).
    pub condition: Option<String>,
    /// A style instruction from the instruction set for the route's scenario.
    pub style: Option<Style>,
    /// Which of the style's three instructions: 0 explicit, 1 implicit, 2 very implicit.
    pub directness: usize,
    pub sim: SimParams,
}

#[derive(Debug, thiserror::Error)]
pub enum DriveError {
    #[error(transparent)]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error("{driver}/{route}: {cause}")]
    Route { driver: String, route: String, cause: SimError },
    #[error("policy: {0}")]
    Policy(#[from] PolicyError),
    #[error("the policy reads the camera: {0}")]
    Camera(SimError),
    #[error("the policy failed to decide: {0}")]
    Decision(String),
    #[error(transparent)]
    Params(#[from] ParamError),
}

/// The episode and what drove it.
#[derive(Debug, Clone, Serialize)]
pub struct DriveReport {
    pub scenario: String,
    /// `human replay` or `policy VARIANT`.
    pub driven_by: String,
    pub instruction: Option<String>,
    pub episode: Episode,
}

pub fn run(p: &DriveParams) -> Result<DriveReport, DriveError> {
    let ds = Dataset::open(&p.dataset)?;
    let route =
        world::load(&ds, &p.driver, &p.route).map_err(|cause| DriveError::Route { driver: p.driver.clone(), route: p.route.clone(), cause })?;
    let veh = crate::kinematics::VehicleParams::default();
    let Some(dir) = &p.policy else {
        let episode = simulate(&route, &mut ReplayDriver, &p.sim, &veh);
        return Ok(DriveReport { scenario: route.scenario.clone(), driven_by: "human replay".into(), instruction: None, episode });
    };
    let policy = LoadedPolicy::load(dir, p.variant)?;
    let camera = policy.image_size().map(|size| Camera::for_route(&ds, &route, size)).transpose().map_err(DriveError::Camera)?;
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
    let episode = simulate_with_camera(&route, camera.as_ref(), &mut d, &p.sim, &veh);
    if let Some(err) = d.error {
        return Err(DriveError::Decision(err));
    }
    Ok(DriveReport { scenario: route.scenario.clone(), driven_by: format!("policy {}", p.variant.as_str()), instruction: text, episode })
}
