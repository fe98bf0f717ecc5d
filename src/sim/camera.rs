//! What a policy with the image input sees in the simulator, as a thumbnail of the policy's
//! size. On a synthetic PDD (the dataset holds `synth_truth.json`) the route's
//! scene is rebuilt from synth's settings and re-rendered from the simulated ego, with the
//! other actors where the log has them at that time and the lights in their state at that
//! time, then box-downscaled (convert's thumbnails are DCT-downscaled from the JPEGs). On
//! recorded data: the logged frame nearest along the path (an approximation).

use super::error::SimError;
use super::world::{ActorState, LoggedRoute};
use crate::dataset::Dataset;
use crate::kinematics::VehicleState;
use crate::synth::scene::World;
use std::collections::BTreeMap;

/// Per-frame RGB thumbnails, row-major, `size` = [width, height].
#[derive(Debug, Clone, PartialEq)]
pub struct Thumbnails {
    pub size: [usize; 2],
    pub pixels: Vec<u8>,
    /// Frames without a readable image (black thumbnails).
    pub missing: usize,
}

impl Thumbnails {
    /// The thumbnail of frame index `k`.
    pub fn frame(&self, k: usize) -> &[u8] {
        let px = self.size[0] * self.size[1] * 3;
        &self.pixels[k * px..(k + 1) * px]
    }
}

/// The synthetic route's scene and camera.
#[derive(Debug, Clone)]
pub struct SynthCamera {
    world: World,
    weather: &'static str,
    width: u32,
    height: u32,
    fov_deg: f64,
    /// Arc length on synth's route path at the logged path's start.
    s_offset_m: f64,
    spec_of: BTreeMap<i64, usize>,
    /// The policy's thumbnail size.
    pub size: [usize; 2],
}

#[derive(serde::Deserialize)]
struct Truth {
    settings: crate::synth::SynthConfig,
}

impl SynthCamera {
    /// The camera of `route` when the dataset was converted from a synthetic PDD; None otherwise.
    pub fn for_route(ds: &Dataset, route: &LoggedRoute, size: [usize; 2]) -> Result<Option<Self>, SimError> {
        let Some(path) = ds.synth_truth() else { return Ok(None) };
        let bytes = std::fs::read(&path).map_err(|e| SimError::Data { path: path.clone(), reason: e.to_string() })?;
        let truth: Truth = serde_json::from_slice(&bytes).map_err(|e| SimError::Data { path: path.clone(), reason: e.to_string() })?;
        let Some(index) = crate::scenarios::ROUTES.iter().position(|r| r.route_id == route.route) else { return Ok(None) };
        let spec = &crate::scenarios::ROUTES[index];
        let st = &truth.settings;
        let world = crate::synth::scene::build(spec, index, st.seed, st.duration_scale);
        let f0 = &route.frames[0];
        let (s0, _) = world.path.project(f0.pos, 0.0, world.path.length() + 10.0);
        let spec_of = world.actors.iter().enumerate().map(|(i, a)| (a.id, i)).collect();
        Ok(Some(SynthCamera {
            weather: spec.weather,
            width: st.image_width,
            height: st.image_height,
            fov_deg: st.fov_deg,
            s_offset_m: s0 - f0.s_m,
            spec_of,
            world,
            size,
        }))
    }

    /// The frame seen from `ego` (at arc length `s_m` of the logged path) at `t_s` into the
    /// route, with `actors` around it, at the camera's resolution.
    pub fn render(&self, ego: &VehicleState, s_m: f64, actors: &[ActorState], t_s: f64) -> Shot {
        use crate::synth::logger::{actor_shape, signal_shapes};
        let w = &self.world;
        let (ego_s, _) = w.path.project(ego.pos, s_m + self.s_offset_m, 20.0);
        let mut shapes: Vec<_> =
            actors.iter().filter_map(|a| self.spec_of.get(&a.id).map(|&i| actor_shape(&w.actors[i], a.obb.center, a.obb.yaw_rad))).collect();
        let lights: Vec<_> = w.lights.iter().map(|l| l.state(t_s)).collect();
        shapes.extend(signal_shapes(w, &lights));
        let mut px = Vec::new();
        crate::synth::render::render(w, self.weather, ego, ego_s, &mut shapes, self.width, self.height, self.fov_deg, &mut px);
        Shot::Rendered { rgb: px, width: self.width, height: self.height, size: self.size }
    }
}

/// One frame of a camera, as the policy's thumbnail is made from it.
#[derive(Debug, Clone, PartialEq)]
pub enum Shot {
    /// A render at the camera's resolution (packed RGB, row-major), box-downscaled to the
    /// policy's `size` ([width, height]): what a CARLA camera gives the agent.
    Rendered { rgb: Vec<u8>, width: u32, height: u32, size: [usize; 2] },
    /// A logged frame's thumbnail (recorded data: no frame at the camera's resolution).
    Logged(Vec<u8>),
}

impl Shot {
    /// The thumbnail the policy reads.
    pub fn into_thumbnail(self) -> Vec<u8> {
        match self {
            Shot::Rendered { rgb, width, height, size } => crate::convert::images::resize_box(&rgb, width, height, size[0] as u32, size[1] as u32),
            Shot::Logged(t) => t,
        }
    }
}

/// A route's camera for the policy.
#[derive(Debug, Clone)]
pub enum Camera {
    /// Re-rendered (synthetic PDD).
    Synth(Box<SynthCamera>),
    /// The logged frames (index-aligned with the route's frames).
    Logged(Thumbnails),
}

impl Camera {
    /// The camera of `route` for a policy reading `size` thumbnails: re-rendered on a
    /// synthetic PDD, else the logged frames (the dataset's images table or source JPEGs).
    pub fn for_route(ds: &Dataset, route: &LoggedRoute, size: [usize; 2]) -> Result<Self, SimError> {
        if let Some(c) = SynthCamera::for_route(ds, route, size)? {
            return Ok(Camera::Synth(Box::new(c)));
        }
        Ok(Camera::Logged(logged_thumbnails(ds, route, size)?))
    }

    /// The thumbnail an ego in `state` at arc length `s_m` sees at frame `step` of the
    /// episode (`log_frame`: the logged frame nearest along the path, `t_s`: time since the
    /// start).
    pub fn image(&self, route: &LoggedRoute, state: &VehicleState, s_m: f64, step: usize, log_frame: usize, t_s: f64) -> Vec<u8> {
        self.shot(route, state, s_m, step, log_frame, t_s).into_thumbnail()
    }

    /// The frame behind [`Self::image`].
    pub fn shot(&self, route: &LoggedRoute, state: &VehicleState, s_m: f64, step: usize, log_frame: usize, t_s: f64) -> Shot {
        match self {
            Camera::Logged(t) => Shot::Logged(t.frame(log_frame).to_vec()),
            Camera::Synth(c) => {
                let k = step.min(route.frames.len() - 1);
                c.render(state, s_m, &route.actors[k], route.frames[0].t_s + t_s)
            }
        }
    }

    pub fn size(&self) -> [usize; 2] {
        match self {
            Camera::Logged(t) => t.size,
            Camera::Synth(c) => c.size,
        }
    }
}

/// The logged frames' thumbnails of `size`, index-aligned with the route's frames.
pub fn logged_thumbnails(ds: &Dataset, route: &LoggedRoute, size: [usize; 2]) -> Result<Thumbnails, SimError> {
    let at = ds.partition_path("frames", &route.driver, &route.route);
    let (frames, pixels, missing) = crate::dataset::images::route_thumbnails(ds, &route.driver, &route.route, size)?;
    if frames.len() != route.frames.len() || frames.iter().zip(&route.frames).any(|(a, b)| *a != b.frame) {
        return Err(SimError::Data { path: at, reason: format!("{} frames with images, {} simulated", frames.len(), route.frames.len()) });
    }
    Ok(Thumbnails { size, pixels, missing })
}
