//! A trained policy at the wheel of the simulator, through its [`Driver`] trait: each frame
//! its state features are built from the simulated ego (speed, accelerations and yaw rate
//! from the last frame, the front vehicle among the other actors, headway and TTC from
//! them), from what the world says of the road there ([`crate::sim::Situation`]: the
//! speed limit, the expert's target speed, junction, route target points; on a recorded
//! route from the log at the nearest place along the path, in the synthetic world from the
//! simulated ego's own situation) and from the scene around the simulated ego (the other
//! actors by sector, the governing light, the pending stop sign: [`super::surroundings`]).
//! The same features `pdd policy train` learned from; a policy with the image input sees
//! the route's camera.

use super::data::N_STATE;
use super::error::PolicyError;
use super::load::LoadedPolicy;
use super::observation::PolicyObservation;
pub use super::observation::{observation_of, state_of, Memory};
use super::residual::Pursuit;
use crate::kinematics::{Pedals, VehicleParams};
use crate::sim::{Driver, Episode, Observation, Runner, SimParams, WorldRoute};

pub struct PolicyDriver<'a> {
    policy: &'a LoadedPolicy,
    cond: Vec<f32>,
    memory: Memory,
    /// The residual cell chosen at every frame.
    pub cells: Vec<usize>,
    /// The first error, if a decision failed (the driver then brakes).
    pub error: Option<String>,
    /// Every frame's observation and decision, when asked for ([`Self::traced`]).
    pub trace: Option<Vec<TraceStep>>,
    /// Where every frame's camera render goes, when asked for ([`Self::with_camera_frames`]).
    camera_frames: Option<std::path::PathBuf>,
    /// The first frame that could not be written there.
    pub frames_error: Option<String>,
}

/// One frame of a traced episode: what the policy read and what it decided.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TraceStep {
    pub step: usize,
    /// The world as [`super::observer::Observer`] reads it.
    pub world: super::observer::WorldFrame,
    pub observation: PolicyObservation,
    pub throttle: f64,
    pub brake: f64,
    pub steer: f64,
    pub cell: usize,
    /// The residual's command (m/s, and its steer before the lane rules) and the safety
    /// layer's bound on that speed (m/s; null where none applies): [`super::load::Decision`].
    pub command_mps: f64,
    pub command_steer: f64,
    pub bound_mps: f64,
    /// The thumbnail the policy read (packed RGB, row-major; policies with the image input).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub thumbnail: Option<Vec<u8>>,
}

impl<'a> PolicyDriver<'a> {
    pub fn new(policy: &'a LoadedPolicy, cond: Vec<f32>) -> Self {
        PolicyDriver { policy, cond, memory: Memory::default(), cells: Vec::new(), error: None, trace: None, camera_frames: None, frames_error: None }
    }

    /// Also records every frame's observation and decision in [`Self::trace`].
    pub fn traced(mut self) -> Self {
        self.trace = Some(Vec::new());
        self
    }

    /// Also writes every frame's camera render into `dir` as `{step:05}.png` (RGB at the
    /// camera's resolution, what the thumbnail was box-downscaled from); a frame without a
    /// render (a logged thumbnail) is an error.
    pub fn with_camera_frames(mut self, dir: std::path::PathBuf) -> Self {
        self.camera_frames = Some(dir);
        self
    }

    /// Writes frame `step`'s render, if asked for.
    fn save_frame(&self, step: usize, shot: Option<&crate::sim::camera::Shot>) -> Result<(), String> {
        use crate::sim::camera::Shot;
        let Some(dir) = &self.camera_frames else { return Ok(()) };
        let path = dir.join(format!("{step:05}.png"));
        match shot {
            Some(Shot::Rendered { rgb, width, height, .. }) => {
                image::save_buffer_with_format(&path, rgb, *width, *height, image::ExtendedColorType::Rgb8, image::ImageFormat::Png)
                    .map_err(|e| format!("{}: {e}", path.display()))
            }
            Some(Shot::Logged(_)) => Err(format!("frame {step}: the camera gives logged thumbnails, no render to write to {}", dir.display())),
            None => Err(format!("frame {step}: the policy sees no camera, no frame to write to {}", dir.display())),
        }
    }
}

/// The features and pursuit steer of observation `o` ([`LoadedPolicy::inputs`]); `memory` is updated.
fn features(policy: &LoadedPolicy, o: &Observation<'_>, memory: &mut Memory) -> ([f64; N_STATE], Pursuit) {
    policy.inputs(&observation_of(o, memory))
}

impl Driver for PolicyDriver<'_> {
    fn act(&mut self, o: &Observation<'_>) -> Pedals {
        let observation = observation_of(o, &mut self.memory);
        let (state, pursuit) = self.policy.inputs(&observation);
        let shot = o.shot();
        if let Err(e) = self.save_frame(o.step, shot.as_ref()) {
            self.frames_error.get_or_insert(e);
        }
        let image = shot.map(crate::sim::camera::Shot::into_thumbnail);
        match self.policy.decide(&state, pursuit, &self.cond, image.as_deref()) {
            Ok(d) => {
                self.cells.push(d.cell);
                if let Some(t) = &mut self.trace {
                    let a = d.action;
                    t.push(TraceStep {
                        step: o.step,
                        world: super::observer::WorldFrame::of(o),
                        observation,
                        throttle: a.throttle,
                        brake: a.brake,
                        steer: a.steer,
                        cell: d.cell,
                        command_mps: d.command_mps,
                        command_steer: d.command_steer,
                        bound_mps: d.bound_mps,
                        thumbnail: image,
                    });
                }
                Pedals { throttle: d.action.throttle, brake: d.action.brake, steer: d.action.steer }
            }
            Err(e) => {
                self.error.get_or_insert_with(|| e.to_string());
                Pedals { throttle: 0.0, brake: 1.0, steer: 0.0 }
            }
        }
    }
}

/// One episode of a batch: the route in its world (with the camera of image policies), the
/// driver whose route it is, and the conditioning row.
pub struct Job<'a> {
    pub world: WorldRoute<'a>,
    pub driver: String,
    pub cond: Vec<f32>,
}

/// Many episodes of one policy in lock step: every frame, the episodes still running share
/// one network call. The result holds each episode and the residual cell chosen at each of
/// its frames, in the jobs' order. The same decisions as driving each episode alone with
/// [`PolicyDriver`].
pub fn drive_many(
    policy: &LoadedPolicy,
    jobs: &[Job<'_>],
    p: &SimParams,
    vehicle: &VehicleParams,
) -> Result<Vec<(Episode, Vec<usize>)>, PolicyError> {
    let mut runners: Vec<Runner<'_>> = jobs.iter().map(|j| Runner::new(j.world.scene(p), &j.driver, p, vehicle)).collect();
    let mut memory = vec![Memory::default(); jobs.len()];
    let mut cells = vec![Vec::new(); jobs.len()];
    loop {
        let (mut who, mut states, mut pursuits, mut conds, mut images) = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (j, r) in runners.iter().enumerate() {
            let Some(o) = r.observation() else { continue };
            let (st, pu) = features(policy, &o, &mut memory[j]);
            who.push(j);
            states.push(st);
            pursuits.push(pu);
            conds.extend_from_slice(&jobs[j].cond);
            if let Some(img) = o.image() {
                images.extend(img);
            }
        }
        if who.is_empty() {
            break;
        }
        let images = (!images.is_empty()).then_some(images.as_slice());
        for (j, d) in who.into_iter().zip(policy.decide_batch(&states, &pursuits, &conds, images)?) {
            cells[j].push(d.cell);
            runners[j].advance(Pedals { throttle: d.action.throttle, brake: d.action.brake, steer: d.action.steer });
        }
    }
    Ok(runners.into_iter().map(Runner::finish).zip(cells).collect())
}
