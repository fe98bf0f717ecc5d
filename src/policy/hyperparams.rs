//! `pdd policy train`'s configuration: the variants to train, the network, behaviour
//! cloning and GRPO. Every field has a documented default; a TOML or JSON file overrides
//! any subset. `check()` validates before anything runs.

use super::errors::PolicyError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The policies of the paper's section 6.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// DMW: user embedding z_p + instruction embedding, GRPO with alignment and
    /// style-aware rewards.
    Dmw,
    /// DMW-Vanilla: as DMW, with the fixed reward weights (0.35, 0.35, 0.30).
    Vanilla,
    /// The backbone alone ("SimLingo"-like): no profile, no instruction, behaviour cloning only.
    NoProfile,
    /// StyleDrive-like: conditioned on the instruction's style label only.
    StyleLabel,
    /// MORL-PD-like: conditioned on a per-driver preference vector (speed, comfort) from
    /// the driver's statistics; no instruction.
    PrefVector,
}

impl Variant {
    pub const ALL: [Variant; 5] = [Variant::Dmw, Variant::Vanilla, Variant::NoProfile, Variant::StyleLabel, Variant::PrefVector];

    pub fn as_str(self) -> &'static str {
        match self {
            Variant::Dmw => "dmw",
            Variant::Vanilla => "vanilla",
            Variant::NoProfile => "no-profile",
            Variant::StyleLabel => "style-label",
            Variant::PrefVector => "pref-vector",
        }
    }

    /// Whether GRPO follows behaviour cloning.
    pub fn grpo(self) -> bool {
        self != Variant::NoProfile
    }

    /// Whether the policy reads an instruction (and is rewarded for its style).
    pub fn instructed(self) -> bool {
        matches!(self, Variant::Dmw | Variant::Vanilla | Variant::StyleLabel)
    }

    /// Whether the conditioning identifies a driver (so the counter-driver's augmented
    /// actions are a target).
    pub fn driver_conditioned(self) -> bool {
        matches!(self, Variant::Dmw | Variant::Vanilla | Variant::PrefVector)
    }
}

/// Observation inputs besides the conditioning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObsInput {
    /// Ego state q_t and target point (the route processor's 15 state features, standardised).
    State,
    /// A fresh CNN over the frame's thumbnail.
    Image,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BcConfig {
    /// Default 6.
    pub epochs: usize,
    /// Frames per step. Default 256.
    pub batch_size: usize,
    /// AdamW. Default 1e-3.
    pub lr: f64,
    /// Default 1e-3.
    pub weight_decay: f64,
    /// Label smoothing of the residual head's cross-entropy. Default 0.1.
    pub label_smoothing: f64,
}

impl Default for BcConfig {
    fn default() -> Self {
        BcConfig { epochs: 6, batch_size: 256, lr: 1e-3, weight_decay: 1e-3, label_smoothing: 0.1 }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GrpoConfig {
    /// Sampling steps. Default 1500.
    pub steps: usize,
    /// States per step. Default 128.
    pub batch_states: usize,
    /// Residual actions sampled per state, G (the paper's 4). Default 4.
    pub group: usize,
    /// Policy-ratio clip ε. Default 0.2.
    pub clip_eps: f64,
    /// Weight of KL(π_θ || π_BC). Default 0.05.
    pub kl_beta: f64,
    /// Gradient updates per sampled batch. Default 2.
    pub inner_epochs: usize,
    /// AdamW. Default 1e-3.
    pub lr: f64,
    /// Default 1e-3.
    pub weight_decay: f64,
    /// ε of the advantage normalisation (r - mean) / (std + ε). Default 1e-6.
    pub advantage_eps: f64,
    /// Probability of conditioning a state on the counter-driver's profile. Default 0.5.
    pub p_counter: f64,
    /// Probability that a state carries an instruction (variants that read one). Default 0.75.
    pub p_instruction: f64,
    /// Weight of the alignment reward -d(a, a_target). Default 0.25: with advantages
    /// normalised per group only the ratio to style_weight matters, and at 1:1 the
    /// alignment term's spread drowns the style term (measured in the README).
    pub align_weight: f64,
    /// Weight of the style-aware reward. Default 1.0.
    pub style_weight: f64,
    /// Held-out evaluation and a checkpoint every this many steps. Default 250.
    pub eval_every: usize,
}

impl Default for GrpoConfig {
    fn default() -> Self {
        GrpoConfig {
            steps: 1500,
            batch_states: 128,
            group: 4,
            clip_eps: 0.2,
            kl_beta: 0.05,
            inner_epochs: 2,
            lr: 1e-3,
            weight_decay: 1e-3,
            advantage_eps: 1e-6,
            p_counter: 0.5,
            p_instruction: 0.75,
            align_weight: 0.25,
            style_weight: 1.0,
            eval_every: 250,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PolicyConfig {
    /// Default: all five.
    pub variants: Vec<Variant>,
    /// Default ["state"]; add "image" for the thumbnail CNN.
    pub inputs: Vec<ObsInput>,
    /// Thumbnail size (width, height). Default [32, 16].
    pub image_size: [usize; 2],
    /// Width of the hidden layers. Default 128.
    pub hidden: usize,
    /// Feed the logged expert target speed (and the speed's difference to it) to the network.
    /// Default true. It is privileged: the expert's plan for the logged situation, which in
    /// closed loop is read at the nearest logged place, not for the simulated one. Without it
    /// the motion head barely beats a constant on the synthetic PDD (README).
    pub expert_target_input: bool,
    /// Speed controller time constant (s). Default 1.0.
    pub controller_time_constant_s: f64,
    /// Control interval (s; 5 Hz). Default 0.2.
    pub dt_s: f64,
    /// The style reward rolls an action's command out for this long (s), the speed
    /// controller re-applied every dt_s: one interval alone barely changes the speed.
    /// Default 1.0.
    pub reward_horizon_s: f64,
    /// A reward table file of the shape of src/policy/data/rewards.toml. Default: that table.
    pub rewards: Option<PathBuf>,
    pub bc: BcConfig,
    pub grpo: GrpoConfig,
    /// Default 7.
    pub seed: u64,
}

impl Default for PolicyConfig {
    fn default() -> Self {
        PolicyConfig {
            variants: Variant::ALL.to_vec(),
            inputs: vec![ObsInput::State],
            image_size: [32, 16],
            hidden: 128,
            expert_target_input: true,
            controller_time_constant_s: 1.0,
            dt_s: 0.2,
            reward_horizon_s: 1.0,
            rewards: None,
            bc: BcConfig::default(),
            grpo: GrpoConfig::default(),
            seed: 7,
        }
    }
}

fn bad(field: &'static str, reason: impl Into<String>) -> PolicyError {
    PolicyError::Params { field, reason: reason.into() }
}

impl PolicyConfig {
    /// Reads a TOML (`.toml`) or JSON config; absent fields keep their defaults.
    pub fn read(path: &Path) -> Result<Self, PolicyError> {
        crate::artifact::read_config_file(path).map_err(|reason| PolicyError::Config { path: path.into(), reason })
    }

    pub fn check(&self) -> Result<(), PolicyError> {
        if self.variants.is_empty() {
            return Err(bad("variants", "name at least one variant"));
        }
        let mut v = self.variants.clone();
        v.sort();
        v.dedup();
        if v.len() != self.variants.len() {
            return Err(bad("variants", "a variant is named twice"));
        }
        if !self.inputs.contains(&ObsInput::State) {
            return Err(bad("inputs", "the state input is required (the controller needs the speed)"));
        }
        if self.image_size.contains(&0) || self.hidden == 0 {
            return Err(bad("hidden", "hidden and image_size must be positive"));
        }
        if !(self.controller_time_constant_s > 0.0 && self.dt_s > 0.0 && self.reward_horizon_s >= self.dt_s) {
            return Err(bad("dt_s", "dt_s and controller_time_constant_s must be positive, reward_horizon_s at least dt_s"));
        }
        let (b, g) = (&self.bc, &self.grpo);
        if b.epochs == 0 || b.batch_size == 0 || !(b.lr > 0.0) || !(0.0..1.0).contains(&b.label_smoothing) {
            return Err(bad("bc", "epochs, batch_size and lr must be positive and label_smoothing in [0, 1)"));
        }
        if g.group < 2 {
            return Err(bad("grpo.group", "GRPO needs at least 2 samples per state"));
        }
        if g.batch_states == 0 || g.inner_epochs == 0 || g.eval_every == 0 || !(g.lr > 0.0) {
            return Err(bad("grpo", "batch_states, inner_epochs, eval_every and lr must be positive"));
        }
        if !(0.0..1.0).contains(&g.clip_eps) || g.clip_eps == 0.0 || g.kl_beta < 0.0 || !(g.advantage_eps > 0.0) {
            return Err(bad("grpo.clip_eps", "clip_eps in (0, 1), kl_beta >= 0, advantage_eps > 0"));
        }
        if !(0.0..=1.0).contains(&g.p_counter) || !(0.0..=1.0).contains(&g.p_instruction) {
            return Err(bad("grpo.p_counter", "p_counter and p_instruction are probabilities"));
        }
        Ok(())
    }
}
