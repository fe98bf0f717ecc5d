//! A trained variant read back from POLICY_DIR, and one decision of it: the base action,
//! the residual cell the decoder ranks first, and the final action. The simulator's policy
//! driver calls this every frame.

use super::classifier::StyleClassifier;
use super::context::{decode_base, profile_len, CondSources, Condition, ProfileReferences};
use super::data::{Preferences, N_STATE};
use super::error::PolicyError;
use super::evaluate::argmax;
use super::network::{Obs, PolicyNet};
use super::observation::PolicyObservation;
use super::params::ResidualDecode;
use super::params::{ObsInput, PolicyConfig, ProfileReadout, Variant};
use super::profile::ProfileProjection;
use super::residual::{Action, Controller, Pursuit};
use super::shield::Shield;
use super::{files, read_json, PolicyNormalization};
use candle_core::{Device, Tensor};
use std::collections::BTreeMap;
use std::path::Path;

pub struct LoadedPolicy {
    pub variant: Variant,
    pub config: PolicyConfig,
    pub norm: PolicyNormalization,
    pub prefs: Preferences,
    pub classifier: StyleClassifier,
    pub net: PolicyNet,
    pub controller: Controller,
    /// Width of z_p the variant was trained with (0 when it reads none).
    pub embedding_dim: usize,
    /// The closed loop's safety layer (None when the config turns it off).
    pub shield: Option<Shield>,
    /// Whether the residual decoder picks the cell (true, as loaded) or the identity cell
    /// is kept: the base alone.
    pub residual: bool,
    /// The training drivers' mean profile that profile guidance extrapolates from (empty
    /// where the variant reads no profile).
    profile_reference: Vec<f32>,
    /// How DMW and DMW-Vanilla read z_p (None: as it is, or a variant that reads none).
    projection: Option<ProfileProjection>,
    device: Device,
}

/// One decision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    pub base_speed_mps: f64,
    pub base_steer: f64,
    pub cell: usize,
    /// What the residual commands (the base's speed scaled, its steer corrected) and the
    /// safety layer's bound on that speed (m/s; infinite where nothing applies or without
    /// the layer): whether the policy or the layer set the speed.
    pub command_mps: f64,
    pub command_steer: f64,
    pub bound_mps: f64,
    pub action: Action,
}

impl LoadedPolicy {
    pub fn load(dir: &Path, variant: Variant) -> Result<Self, PolicyError> {
        let mut config: PolicyConfig = read_json(&crate::files::expect_file(dir, files::CONFIG, "the output folder of `pdd policy train`")?)?;
        let norm: PolicyNormalization = read_json(&dir.join(files::NORMALIZATION))?;
        let names = super::data::state_names();
        if norm.state.names != names {
            let first = names.iter().zip(&norm.state.names).position(|(a, b)| a != b).unwrap_or(names.len().min(norm.state.names.len()));
            return Err(PolicyError::NotAPolicy {
                path: dir.join(files::NORMALIZATION),
                reason: format!(
                    "trained on {} state features, this pdd reads {} (first difference at {first}: {:?} where it reads {:?}); train it again",
                    norm.state.names.len(),
                    names.len(),
                    norm.state.names.get(first).map_or("(none)", |n| n.as_str()),
                    names.get(first).map_or("(none)", |n| n.as_str()),
                ),
            });
        }
        let prefs: Preferences = read_json(&dir.join(files::PREFERENCES))?;
        let classifier: StyleClassifier = read_json(&dir.join(files::CLASSIFIER))?;
        let weights = dir.join(variant.as_str()).join(super::train::MODEL);
        if !weights.is_file() {
            return Err(PolicyError::NotAPolicy {
                path: dir.into(),
                reason: format!("no trained variant {} ({} missing)", variant.as_str(), weights.display()),
            });
        }
        let device = crate::encoders::device()?;
        let tensors = candle_core::safetensors::load(&weights, &device)
            .map_err(|e| PolicyError::NotAPolicy { path: weights.clone(), reason: e.to_string() })?;
        let l1 = tensors
            .get("residual.l1.weight")
            .ok_or_else(|| PolicyError::NotAPolicy { path: weights.clone(), reason: "no tensor residual.l1.weight".into() })?;
        let cond_dim = l1.dims().get(1).copied().unwrap_or(0).saturating_sub(config.hidden);
        let embedding_dim = match variant {
            Variant::Dmw | Variant::Vanilla => cond_dim.saturating_sub(3),
            _ => 0,
        };
        let net = PolicyNet::new(N_STATE, config.inputs.contains(&ObsInput::Image), config.hidden, cond_dim, 0, &device)?;
        net.weights.set_all(tensors, &weights)?;
        let controller = Controller::of(&config);
        let shield = Shield::of(&config);
        // A policy trained before the projection (z_p read as it is) has no file: its
        // config then says so.
        let projection_file = dir.join(files::PROFILE_PROJECTION);
        let wanted = match config.profile_readout {
            ProfileReadout::Preferences => 2,
            ProfileReadout::Embedding => config.profile_components,
        };
        let projection = match (embedding_dim, wanted) {
            (0, _) | (_, 0) => None,
            (d, m) if !projection_file.is_file() && d != m => {
                config.profile_components = 0;
                config.profile_readout = ProfileReadout::Embedding;
                None
            }
            (d, m) => {
                let p: ProfileProjection = read_json(&projection_file)?;
                let readout = config.profile_readout == ProfileReadout::Preferences;
                if p.dim() != m || p.dim() != d || p.predicts.is_empty() == readout {
                    return Err(PolicyError::NotAPolicy {
                        path: projection_file,
                        reason: format!(
                            "{} {}, where the config asks for {m} {} and the network reads {d}",
                            p.dim(),
                            if p.predicts.is_empty() { "components" } else { "predicted preferences" },
                            if readout { "predicted preferences" } else { "components" },
                        ),
                    });
                }
                Some(p)
            }
        };
        // Read whenever trained with one: the guidance can then be changed on the loaded
        // policy's config. A policy trained before the file existed decodes unguided only.
        let profile_reference = match profile_len(variant, embedding_dim) {
            0 => Vec::new(),
            _ if config.profile_guidance == 1.0 && !dir.join(files::PROFILE_REFERENCE).is_file() => Vec::new(),
            k => profile_reference(dir, variant, k)?,
        };
        Ok(LoadedPolicy {
            variant,
            config,
            norm,
            prefs,
            classifier,
            net,
            controller,
            embedding_dim,
            shield,
            residual: true,
            profile_reference,
            projection,
            device,
        })
    }

    /// The conditioning vector for `c`; `z_p` holds the user embeddings (dmw, vanilla).
    pub fn condition(&self, z_p: &BTreeMap<String, Vec<f64>>, c: &Condition) -> Result<Vec<f32>, PolicyError> {
        CondSources { z_p, projection: self.projection.as_ref(), embedding_dim: self.embedding_dim, prefs: &self.prefs, classifier: &self.classifier }
            .vector(self.variant, c)
    }

    /// The decision for the raw state features `state` (encoders' STATE order, NaN where
    /// unknown), the pursuit steers (towards the route target, and holding the lane:
    /// [`Pursuit::along`] where only the route's is known) and conditioning `cond`.
    pub fn decide(&self, state: &[f64; N_STATE], pursuit: Pursuit, cond: &[f32], image: Option<&[u8]>) -> Result<Decision, PolicyError> {
        Ok(self.decide_batch(std::slice::from_ref(state), &[pursuit], cond, image)?[0])
    }

    /// The state features and the pursuit steers of `obs`: what [`Self::decide_batch`] reads.
    pub fn inputs(&self, obs: &PolicyObservation) -> ([f64; N_STATE], Pursuit) {
        (obs.state(), obs.pursuit(&self.controller.vehicle))
    }

    /// The decisions for observations `obs` (one network call), each conditioned by its row
    /// of `conds` (row-major) and, for policies with the image input, its thumbnail in
    /// `images`.
    pub fn decide_observed(&self, obs: &[PolicyObservation], conds: &[f32], images: Option<&[u8]>) -> Result<Vec<Decision>, PolicyError> {
        let (states, pursuits): (Vec<_>, Vec<_>) = obs.iter().map(|o| self.inputs(o)).unzip();
        self.decide_batch(&states, &pursuits, conds, images)
    }

    /// The thumbnail size a policy with the image input reads ([width, height]).
    pub fn image_size(&self) -> Option<[usize; 2]> {
        self.net.has_image().then_some(self.config.image_size)
    }

    /// The decisions for many states at once (one network call): `conds` holds one
    /// conditioning row per state, row-major; `images` one RGB thumbnail of
    /// [`Self::image_size`] per state (policies with the image input only).
    pub fn decide_batch(
        &self,
        states: &[[f64; N_STATE]],
        pursuits: &[Pursuit],
        conds: &[f32],
        images: Option<&[u8]>,
    ) -> Result<Vec<Decision>, PolicyError> {
        let n = states.len();
        if n == 0 {
            return Ok(Vec::new());
        }
        let obs = self.observe(states, conds, images)?;
        let h = self.net.hidden(&obs)?;
        let route: Vec<f64> = pursuits.iter().map(|p| p.route).collect();
        let base = decode_base(&self.net.motion(&h)?, &route, self.norm.speed_norm(), self.config.steer_correction_limit)?;
        let logits = self.guided_logits(&h, &obs.cond, conds, n)?;
        Ok(states
            .iter()
            .zip(base)
            .zip(&logits)
            .zip(pursuits)
            .map(|(((st, (v, s)), l), p)| {
                let at = |cell: usize| (cell, super::residual::decode(cell));
                let (cell, scale) = match self.config.residual_decode {
                    _ if !self.residual => at(super::residual::IDENTITY),
                    ResidualDecode::Marginal => at(marginal_cell(l)),
                    ResidualDecode::Argmax => at(argmax(l)),
                    ResidualDecode::Mean => (argmax(l), expected_cell(l)),
                };
                let speed = if st[0].is_finite() { st[0] } else { 0.0 };
                let (command_steer, command_mps) = (super::residual::steer_with(s, scale.1), (scale.0 * v).max(0.0));
                let (steer, limit) = match &self.shield {
                    Some(sh) => sh.bound(st, &self.controller.vehicle, p, command_steer, command_mps),
                    None => (command_steer, f64::INFINITY),
                };
                let action = Action { steer, ..self.controller.apply_scaled(speed, v, s, scale, limit) };
                Decision { base_speed_mps: v, base_steer: s, cell, command_mps, command_steer, bound_mps: limit, action }
            })
            .collect())
    }

    /// The residual logits the closed loop decodes for `states` under conditioning rows
    /// `conds` (row-major), profile guidance applied; `images` as for [`Self::decide_batch`].
    pub fn residual_logits(&self, states: &[[f64; N_STATE]], conds: &[f32], images: Option<&[u8]>) -> Result<Vec<Vec<f32>>, PolicyError> {
        if states.is_empty() {
            return Ok(Vec::new());
        }
        let obs = self.observe(states, conds, images)?;
        self.guided_logits(&self.net.hidden(&obs)?, &obs.cond, conds, states.len())
    }

    /// The network's inputs for `states`, `conds` and `images` (at least one state).
    fn observe(&self, states: &[[f64; N_STATE]], conds: &[f32], images: Option<&[u8]>) -> Result<Obs, PolicyError> {
        let n = states.len();
        let images = match (self.image_size(), images) {
            (None, _) => None,
            (Some(size), Some(px)) if px.len() == n * size[0] * size[1] * 3 => {
                Some(super::network::image_tensor(px.iter().copied(), n, size, &self.device)?)
            }
            (Some([w, h]), got) => {
                return Err(PolicyError::Params(crate::error::ParamError::new(
                    "inputs",
                    format!("the policy reads {w}x{h} thumbnails: {} bytes given for {n} states", got.map_or(0, <[u8]>::len)),
                )));
            }
        };
        Ok(Obs {
            state: super::context::states_tensor(&self.norm.state, states, self.config.expert_target_input, &self.device)?,
            images,
            cond: Tensor::from_vec(conds.to_vec(), (n, conds.len() / n), &self.device)?,
        })
    }

    /// The residual logits of hidden features `h` under conditioning `cond` (`conds` its
    /// rows, row-major, `n` of them), with profile guidance: l_ref + w·(l − l_ref), l_ref
    /// conditioned on the training drivers' mean profile with each row's instruction.
    fn guided_logits(&self, h: &Tensor, cond: &Tensor, conds: &[f32], n: usize) -> Result<Vec<Vec<f32>>, PolicyError> {
        let logits = self.net.residual_logits(h, cond)?.to_vec2::<f32>()?;
        let (k, w) = (self.profile_reference.len(), self.config.profile_guidance as f32);
        if k == 0 || w == 1.0 || !self.residual {
            return Ok(logits);
        }
        let dim = conds.len() / n;
        let mut reference = conds.to_vec();
        reference.chunks_mut(dim).for_each(|row| row[..k].copy_from_slice(&self.profile_reference));
        let plain = self.net.residual_logits(h, &Tensor::from_vec(reference, (n, dim), &self.device)?)?.to_vec2::<f32>()?;
        Ok(logits.into_iter().zip(plain).map(|(l, r)| l.iter().zip(&r).map(|(x, y)| y + w * (x - y)).collect()).collect())
    }
}

/// The profile reference of `variant` in POLICY_DIR's profile_reference.json, `len` values.
fn profile_reference(dir: &Path, variant: Variant, len: usize) -> Result<Vec<f32>, PolicyError> {
    let path = dir.join(files::PROFILE_REFERENCE);
    let refs: ProfileReferences = read_json(&path).map_err(|e| match e {
        PolicyError::NotAPolicy { path, reason } => PolicyError::NotAPolicy {
            path,
            reason: format!("{reason} (profile_guidance needs the training drivers' mean profile: retrain with this version)"),
        },
        e => e,
    })?;
    match refs.0.get(variant.as_str()) {
        Some(r) if r.len() == len => Ok(r.clone()),
        got => Err(PolicyError::NotAPolicy {
            path,
            reason: format!("variant {} needs a reference of {len} values, found {}", variant.as_str(), got.map_or(0, Vec::len)),
        }),
    }
}

/// exp(logit − the largest logit) of each cell: the softmax up to its sum.
fn unnormalized_softmax(logits: &[f32]) -> Vec<f64> {
    let m = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    logits.iter().map(|&l| f64::from(l - m).exp()).collect()
}

/// The cell of the most likely speed row under the softmax of `logits` summed over the steer
/// columns, and of the most likely steer column summed over the rows (ties: the lower).
pub fn marginal_cell(logits: &[f32]) -> usize {
    use super::residual::SIDE;
    let w = unnormalized_softmax(logits);
    let best = |mass: &dyn Fn(usize) -> f64| (0..SIDE).fold(0, |b, i| if mass(i) > mass(b) { i } else { b });
    let row = best(&|i| w[i * SIDE..(i + 1) * SIDE].iter().sum());
    let col = best(&|j| (0..SIDE).map(|i| w[i * SIDE + j]).sum());
    row * SIDE + col
}

/// The mean speed scale and steer delta under the softmax of `logits`.
fn expected_cell(logits: &[f32]) -> (f64, f64) {
    let w = unnormalized_softmax(logits);
    let total: f64 = w.iter().sum();
    w.iter().enumerate().fold((0.0, 0.0), |(k, d), (c, &p)| {
        let (kc, dc) = super::residual::decode(c);
        (k + p / total * kc, d + p / total * dc)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::residual::{decode, CELLS};

    #[test]
    fn the_marginal_decoding_takes_the_likeliest_row_and_column_apart() {
        use crate::policy::residual::{IDENTITY, SIDE};
        // Row 1 holds 0.45 of the mass spread over three columns (0.15 each), the identity
        // cell alone 0.25: the joint argmax is the identity, the row marginal row 1.
        let mut p = vec![0.3 / 45.0; CELLS];
        for j in 2..5 {
            p[SIDE + j] = 0.15;
        }
        p[IDENTITY] = 0.25;
        let l: Vec<f32> = p.iter().map(|x| (*x as f32).ln()).collect();
        assert_eq!(crate::policy::evaluate::argmax(&l), IDENTITY);
        assert_eq!(marginal_cell(&l), SIDE + 3, "row 1, the identity's column (its mass 0.25 + 0.15)");
        // One dominant cell is its own marginals; uniform logits give the first cell.
        let mut l = vec![0.0f32; CELLS];
        l[45] = 40.0;
        assert_eq!(marginal_cell(&l), 45);
        assert_eq!(marginal_cell(&[0.0; CELLS]), 0);
    }

    #[test]
    fn the_mean_decoding_averages_the_cells_under_the_softmax() {
        // Uniform: the grid's centre. One dominant cell: that cell's scale and delta.
        let (k, d) = expected_cell(&[0.0; CELLS]);
        assert!((k - 1.0).abs() < 1e-6 && d.abs() < 1e-6, "{k} {d}");
        let mut l = vec![0.0f32; CELLS];
        l[45] = 40.0;
        let (k, d) = expected_cell(&l);
        assert!((k - decode(45).0).abs() < 1e-9 && (d - decode(45).1).abs() < 1e-9);
        // Two equal cells: halfway.
        let mut l = vec![-100.0f32; CELLS];
        (l[0], l[48]) = (0.0, 0.0);
        let (k, d) = expected_cell(&l);
        assert!((k - 1.0).abs() < 1e-9 && d.abs() < 1e-9);
    }
}
