//! Everything a variant's training and evaluation read: the frames and their index sets,
//! normalisations, the conditioning sources (user embeddings, instruction classifier,
//! preference vectors, counter-driver actions), the reward table and the controller; and
//! the conditioning vector and batch tensors built from them.

use super::classifier::StyleClassifier;
use super::data::{Augmented, Frames, Preferences, N_STATE};
use super::error::PolicyError;
use super::network::{Obs, PolicyNet};
use super::params::{PolicyConfig, ResidualTarget, Variant};
use super::profile::ProfileProjection;
use super::residual::{nearest_cell, scale_distance, Action, Controller, DriverTarget, Horizon, ROUTE_BRAKE_THRESHOLD, SPEED_FLOOR_MPS};
use super::reward::RewardTable;
use super::scale_response::ScaleResponse;
use crate::encoders::data::Normalization;
use crate::instructions::InstructionSet;
use crate::instructions::Style;
use candle_core::{Device, Tensor};
use std::collections::BTreeMap;

pub struct Ctx<'a> {
    pub cfg: &'a PolicyConfig,
    pub frames: &'a Frames,
    pub norm: &'a Normalization,
    /// Mean and std of the base's speed label on the training frames and demonstrations.
    pub speed_norm: (f64, f64),
    /// Training frames: in-distribution drivers, training routes, with expert labels.
    pub train: Vec<usize>,
    /// The expert's demonstrations (the base's motion loss only).
    pub demos: Vec<usize>,
    /// Held-out frames: in-distribution drivers' test routes, with expert labels.
    pub heldout: Vec<usize>,
    pub z_p: &'a BTreeMap<String, Vec<f64>>,
    pub projection: Option<&'a ProfileProjection>,
    pub embedding_dim: usize,
    pub augmented: &'a Augmented,
    pub prefs: &'a Preferences,
    pub instructions: &'a InstructionSet,
    pub classifier: &'a StyleClassifier,
    pub rewards: &'a RewardTable,
    pub controller: Controller,
    /// Each route's (`frames.routes` index) driver speed scale ([`route_scales`]).
    pub route_scale: Vec<f64>,
    pub device: Device,
}

/// Each route's (`frames.routes` index) speed scale of its driver: the driver's speed summed
/// over the route's frames where the base label is at least [`SPEED_FLOOR_MPS`], over the
/// base label summed there (1 where no frame counts, e.g. a route of demonstrations only);
/// with a closed-loop `response`, the speed factor at which the base reaches that ratio on
/// the route ([`ScaleResponse::scale_for`]).
pub fn route_scales(frames: &Frames, response: Option<&ScaleResponse>) -> Vec<f64> {
    let mut sums = vec![(0.0, 0.0); frames.routes.len()];
    for i in 0..frames.len() {
        let label = frames.base_speed[i];
        if !frames.demo[i] && label.is_finite() && label >= SPEED_FLOOR_MPS && frames.scene[i].speed_mps.is_finite() {
            let s = &mut sums[frames.route_of[i]];
            (s.0, s.1) = (s.0 + frames.scene[i].speed_mps, s.1 + label);
        }
    }
    sums.into_iter()
        .zip(&frames.routes)
        .map(|((v, b), info)| match (b > 0.0, response) {
            (false, _) => 1.0,
            (true, Some(r)) => r.scale_for(&info.route, v / b),
            (true, None) => v / b,
        })
        .collect()
}

/// Whose profile a state is conditioned on, and the instruction it carries.
#[derive(Debug, Clone, PartialEq)]
pub struct Condition {
    pub driver: String,
    pub instruction: Option<(Style, String)>,
}

/// How many leading values of variant `v`'s conditioning vector are the driver's profile
/// (z_p, `embedding_dim` wide, or the preference vector); the instruction part follows them.
pub fn profile_len(v: Variant, embedding_dim: usize) -> usize {
    match v {
        Variant::Dmw | Variant::Vanilla => embedding_dim,
        Variant::PrefVector => 2,
        Variant::NoProfile | Variant::StyleLabel => 0,
    }
}

/// Where conditioning vectors come from: user embeddings, the instruction classifier and
/// the preference vectors.
#[derive(Clone, Copy)]
pub struct CondSources<'a> {
    pub z_p: &'a BTreeMap<String, Vec<f64>>,
    /// How z_p is read (None: as it is).
    pub projection: Option<&'a ProfileProjection>,
    /// The width of the profile DMW and DMW-Vanilla read (the projection's where there is one).
    pub embedding_dim: usize,
    pub prefs: &'a Preferences,
    pub classifier: &'a StyleClassifier,
}

impl CondSources<'_> {
    pub fn cond_dim(&self, v: Variant) -> usize {
        match v {
            Variant::Dmw | Variant::Vanilla => self.embedding_dim + 3,
            Variant::NoProfile => 0,
            Variant::StyleLabel => 3,
            Variant::PrefVector => 2,
        }
    }

    /// The mean profile part of variant `v`'s conditioning vectors over `drivers`: the
    /// reference that profile guidance ([`PolicyConfig::profile_guidance`]) extrapolates
    /// away from. Empty where the variant reads no profile or `drivers` is empty.
    pub fn profile_reference<'d>(&self, v: Variant, drivers: impl IntoIterator<Item = &'d str>) -> Result<Vec<f32>, PolicyError> {
        let len = profile_len(v, self.embedding_dim);
        let (mut sum, mut n) = (vec![0.0f64; len], 0usize);
        if len > 0 {
            for d in drivers {
                let row = self.vector(v, &Condition { driver: d.to_string(), instruction: None })?;
                sum.iter_mut().zip(&row).for_each(|(s, x)| *s += f64::from(*x));
                n += 1;
            }
        }
        Ok(if n == 0 { Vec::new() } else { sum.into_iter().map(|s| (s / n as f64) as f32).collect() })
    }

    /// The conditioning vector of variant `v`: z_p and the instruction's class posterior
    /// (dmw, vanilla), nothing (no-profile), the one-hot style (style-label), the
    /// preference vector (pref-vector). No instruction reads as zeros.
    pub fn vector(&self, v: Variant, c: &Condition) -> Result<Vec<f32>, PolicyError> {
        let instr = |out: &mut Vec<f32>, label: bool| match &c.instruction {
            Some((s, _)) if label => out.extend((0..3).map(|k| f32::from(u8::from(k == s.index())))),
            Some((_, text)) => out.extend(self.classifier.posterior(text).map(|p| p as f32)),
            None => out.extend([0.0; 3]),
        };
        let mut out = Vec::with_capacity(self.cond_dim(v));
        match v {
            Variant::Dmw | Variant::Vanilla => {
                let z = self
                    .z_p
                    .get(&c.driver)
                    .ok_or_else(|| PolicyError::Data { path: "user_embeddings.parquet".into(), reason: format!("no z_p for driver {}", c.driver) })?;
                if self.projection.is_none() && z.len() != self.embedding_dim {
                    return Err(PolicyError::Data {
                        path: "user_embeddings.parquet".into(),
                        reason: format!("z_p of {} has {} values, the policy {}", c.driver, z.len(), self.embedding_dim),
                    });
                }
                match self.projection {
                    Some(p) => out.extend(p.project(&c.driver, z)?.iter().map(|x| *x as f32)),
                    None => out.extend(z.iter().map(|x| *x as f32)),
                }
                instr(&mut out, false);
            }
            Variant::NoProfile => {}
            Variant::StyleLabel => instr(&mut out, true),
            Variant::PrefVector => {
                let p = self.prefs.vector(&c.driver).ok_or_else(|| PolicyError::Data {
                    path: "preferences".into(),
                    reason: format!("no preference vector for driver {}", c.driver),
                })?;
                out.extend(p.map(|x| x as f32));
            }
        }
        Ok(out)
    }
}

/// Each trained variant's mean profile over its training drivers (the drivers of the
/// preference vectors: every in-distribution driver with training frames), by variant name:
/// profile guidance's reference ([`PolicyConfig::profile_guidance`]). Empty for the variants
/// that read no profile.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
pub struct ProfileReferences(pub BTreeMap<String, Vec<f32>>);

impl ProfileReferences {
    pub fn of(ctx: &Ctx<'_>) -> Result<Self, PolicyError> {
        let drivers = || ctx.prefs.raw.keys().map(String::as_str);
        let refs = ctx.cfg.variants.iter().map(|&v| Ok((v.as_str().to_string(), ctx.sources().profile_reference(v, drivers())?)));
        Ok(ProfileReferences(refs.collect::<Result<_, PolicyError>>()?))
    }
}

/// Base actions (target speed in m/s, steer) of the motion head's outputs (standardised
/// target speed, steer correction) and each row's pure-pursuit steer: the steer is the
/// pursuit steer plus the correction bounded by ±`correction_limit`, clipped to [-1, 1].
pub fn decode_base(motion: &Tensor, pursuit: &[f64], speed_norm: (f64, f64), correction_limit: f64) -> Result<Vec<(f64, f64)>, PolicyError> {
    let (m, s) = speed_norm;
    Ok(motion
        .to_vec2::<f32>()?
        .into_iter()
        .zip(pursuit)
        .map(|(r, p)| ((m + s * r[0] as f64).max(0.0), (p + (r[1] as f64).clamp(-correction_limit, correction_limit)).clamp(-1.0, 1.0)))
        .collect())
}

/// Raw states (simulator side, NaN where unknown) as the network reads them: one row each.
pub fn states_tensor(norm: &Normalization, states: &[[f64; N_STATE]], expert_input: bool, device: &Device) -> Result<Tensor, PolicyError> {
    let rows: Vec<f32> =
        states.iter().flat_map(|st| st.iter().enumerate().map(move |(j, &v)| super::data::network_input(norm, j, v as f32, expert_input))).collect();
    Ok(Tensor::from_vec(rows, (states.len(), N_STATE), device)?)
}

/// The network's input for frames `idx` of `frames` (standardised with `norm`, thumbnails when
/// the config reads them) with conditioning rows `cond` (row-major, cond_dim wide).
pub fn frames_obs(
    frames: &Frames,
    norm: &Normalization,
    cfg: &PolicyConfig,
    device: &Device,
    idx: &[usize],
    cond: Vec<f32>,
    cond_dim: usize,
) -> Result<Obs, PolicyError> {
    let mut state = Vec::with_capacity(idx.len() * N_STATE);
    for &i in idx {
        state.extend(frames.state(norm, i, cfg.expert_target_input));
    }
    let images = match (&frames.thumbs, cfg.inputs.contains(&super::params::ObsInput::Image)) {
        (Some(t), true) => {
            let [w, h] = cfg.image_size;
            let px = w * h * 3;
            Some(super::network::image_tensor(idx.iter().flat_map(|&i| t[i * px..(i + 1) * px].iter().copied()), idx.len(), cfg.image_size, device)?)
        }
        _ => None,
    };
    Ok(Obs { state: Tensor::from_vec(state, (idx.len(), N_STATE), device)?, images, cond: Tensor::from_vec(cond, (idx.len(), cond_dim), device)? })
}

impl Ctx<'_> {
    pub fn sources(&self) -> CondSources<'_> {
        CondSources { z_p: self.z_p, projection: self.projection, embedding_dim: self.embedding_dim, prefs: self.prefs, classifier: self.classifier }
    }

    pub fn cond_dim(&self, v: Variant) -> usize {
        self.sources().cond_dim(v)
    }

    pub fn cond_vec(&self, v: Variant, c: &Condition) -> Result<Vec<f32>, PolicyError> {
        self.sources().vector(v, c)
    }

    /// The conditioning rows of `conds`, row-major.
    pub fn cond_rows(&self, v: Variant, conds: &[Condition]) -> Result<Vec<f32>, PolicyError> {
        let mut flat = Vec::with_capacity(conds.len() * self.cond_dim(v));
        for c in conds {
            flat.extend(self.cond_vec(v, c)?);
        }
        Ok(flat)
    }

    /// Each frame conditioned on its own driver, without an instruction.
    pub fn own_conditions(&self, idx: &[usize]) -> Vec<Condition> {
        idx.iter().map(|&i| Condition { driver: self.frames.driver(i).to_string(), instruction: None }).collect()
    }

    /// The batch of frames `idx` with conditioning rows `cond` (row-major, cond_dim wide).
    pub fn obs(&self, idx: &[usize], cond: Vec<f32>, cond_dim: usize) -> Result<Obs, PolicyError> {
        frames_obs(self.frames, self.norm, self.cfg, &self.device, idx, cond, cond_dim)
    }

    pub fn decode_base(&self, motion: &Tensor, idx: &[usize]) -> Result<Vec<(f64, f64)>, PolicyError> {
        let pursuit: Vec<f64> = idx.iter().map(|&i| self.frames.pursuit[i]).collect();
        decode_base(motion, &pursuit, self.speed_norm, self.cfg.steer_correction_limit)
    }

    /// The base actions of frames `idx`.
    pub fn base_of(&self, net: &PolicyNet, idx: &[usize], obs: &Obs) -> Result<(Tensor, Vec<(f64, f64)>), PolicyError> {
        debug_assert_eq!(obs.state.dim(0)?, idx.len());
        let h = net.hidden(obs)?.detach();
        let base = self.decode_base(&net.motion(&h)?, idx)?;
        Ok((h, base))
    }

    /// What the driver of frame `i` did there: its action, and its speed
    /// `residual_horizon_s` later on the same route (the route's last frame's near its end).
    pub fn driver_target(&self, i: usize) -> DriverTarget {
        let f = self.frames;
        let ahead = (self.cfg.residual_horizon_s / self.cfg.dt_s).round() as usize;
        let mut j = i;
        while j + 1 < f.len() && j < i + ahead && f.route_of[j + 1] == f.route_of[i] {
            j += 1;
        }
        DriverTarget { action: f.human[i], speed_mps: f.scene[j].speed_mps, route_scale: self.route_scale[f.route_of[i]] }
    }

    /// A counter-driver action `a` at frame `i` as a target: the speed it would reach
    /// holding `a` for `residual_horizon_s`.
    /// Its route scale: the own driver's, times the speed it reaches over the speed the own
    /// driver reached (the counter-driver would drive that much faster or slower here).
    pub fn counter_target(&self, i: usize, a: Action) -> DriverTarget {
        let v = self.frames.scene[i].speed_mps;
        let accel = self.controller.vehicle.accel_from_pedals(a.throttle, a.brake, v);
        let speed_mps = (v + accel * self.cfg.residual_horizon_s).max(0.0);
        let own = self.driver_target(i);
        let route_scale = own.route_scale * speed_mps.max(SPEED_FLOOR_MPS) / own.speed_mps.max(SPEED_FLOOR_MPS);
        DriverTarget { action: a, speed_mps, route_scale }
    }

    /// Frame `i`'s speed and the look-ahead the residual's speed target is compared over.
    pub fn horizon(&self, i: usize) -> Horizon {
        Horizon { speed_mps: self.frames.scene[i].speed_mps, horizon_s: self.cfg.residual_horizon_s, dt_s: self.cfg.dt_s }
    }

    /// The distance of cell `cell` around base (speed, steer) at frame `i` to a driver's
    /// target, as `residual_target` measures it: the speed distance, the paper's action
    /// distance d, or the route-scale distance (the speed distance where the driver brakes).
    pub fn target_distance(&self, i: usize, base: (f64, f64), cell: usize, t: &DriverTarget) -> f64 {
        let speed = || self.controller.speed_distance(self.horizon(i), base.0, base.1, cell, t);
        match self.cfg.residual_target {
            ResidualTarget::Speed => speed(),
            ResidualTarget::Action => self.controller.apply(self.frames.scene[i].speed_mps, base.0, base.1, cell).distance(&t.action),
            ResidualTarget::Route if t.action.brake > ROUTE_BRAKE_THRESHOLD => speed(),
            ResidualTarget::Route => scale_distance(base.1, cell, t),
        }
    }

    /// The residual cell nearest the driver's target around base (speed, steer), as
    /// [`Self::target_distance`] measures it (ties: the cell nearest the identity; for the
    /// action distance, the lowest cell).
    pub fn target_cell(&self, i: usize, base: (f64, f64), t: &DriverTarget) -> usize {
        match self.cfg.residual_target {
            ResidualTarget::Action => self.controller.best_cell(self.frames.scene[i].speed_mps, base.0, base.1, &t.action),
            _ => nearest_cell(|c| self.target_distance(i, base, c, t)),
        }
    }

    /// The instruction of `style` at directness `k` (0..3) for frame `i`'s scenario.
    pub fn instruction(&self, i: usize, style: Style, k: usize) -> Option<(Style, String)> {
        let scenario = &self.frames.routes[self.frames.route_of[i]].scenario;
        self.instructions.of(scenario, style).get(k % 3).map(|x| (style, x.text.clone()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::data::RouteInfo;
    use crate::policy::reward::Scene;
    use crate::scenarios::ScenarioType;

    /// Frames of `routes` (route index, driver speed, base label, demonstration).
    fn frames(routes: usize, rows: &[(usize, f64, f64, bool)]) -> Frames {
        let info = |r: usize| RouteInfo { driver: format!("D{r}"), route: "R01".into(), scenario: "s".into(), scenario_type: ScenarioType::Merging };
        let n = rows.len();
        Frames {
            routes: (0..routes).map(info).collect(),
            route_of: rows.iter().map(|r| r.0).collect(),
            frame: (0..n as i64).collect(),
            raw_state: vec![0.0; n * N_STATE],
            scene: rows.iter().map(|r| Scene { speed_mps: r.1, reference_speed_mps: r.2, front: None }).collect(),
            expert: vec![[0.0, 0.0]; n],
            base_speed: rows.iter().map(|r| r.2).collect(),
            pursuit: vec![0.0; n],
            human: vec![Action::default(); n],
            demo: rows.iter().map(|r| r.3).collect(),
            thumbs: None,
            missing_images: 0,
        }
    }

    #[test]
    fn a_route_s_scale_is_its_driver_s_speed_over_the_base_label_where_the_label_moves() {
        let f = frames(
            3,
            &[
                // Route 0: 8 and 10 m/s against labels of 10 and 10: 0.9; the stop (label 0) and
                // a NaN label do not count.
                (0, 8.0, 10.0, false),
                (0, 10.0, 10.0, false),
                (0, 0.5, 0.0, false),
                (0, 30.0, f64::NAN, false),
                // Route 1: 12 over 10, and a demonstration frame that is not the driver's.
                (1, 12.0, 10.0, false),
                (1, 5.0, 10.0, true),
                // Route 2: demonstrations only: 1.
                (2, 5.0, 10.0, true),
            ],
        );
        let s = route_scales(&f, None);
        assert!((s[0] - 0.9).abs() < 1e-12 && (s[1] - 1.2).abs() < 1e-12 && s[2] == 1.0, "{s:?}");
        // Against a closed loop that reaches 0.2 + 0.6 k of its label at factor k on the
        // route (every route here is R01): the factor that reaches the driver's ratio.
        let mut response = ScaleResponse::default();
        for k in [0.7, 1.0, 1.3] {
            response.add("R01", k, 10.0 * (0.2 + 0.6 * k), 10.0);
        }
        let c = route_scales(&f, Some(&response));
        assert!((c[0] - 0.7 / 0.6).abs() < 1e-9 && (c[1] - 1.0 / 0.6).abs() < 1e-9 && c[2] == 1.0, "{c:?}");
    }
}
