//! `pdd policy train`'s configuration: the variants to train, the network, behaviour
//! cloning and GRPO. Every field has a documented default; a TOML or JSON file overrides
//! any subset. `check()` validates before anything runs.

use crate::error::{ensure, CommonError, ParamError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The policies of the paper's section 6.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, clap::ValueEnum, schemars::JsonSchema)]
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ObsInput {
    /// Ego state q_t and target point (the route processor's 15 state features, standardised).
    State,
    /// A fresh CNN over the frame's thumbnail.
    Image,
}

/// Behaviour cloning of the motion head and the residual decoder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct BcConfig {
    /// Passes over the training frames.
    pub epochs: usize,
    /// Frames per step.
    pub batch_size: usize,
    /// AdamW learning rate.
    pub lr: f64,
    /// AdamW decoupled weight decay.
    pub weight_decay: f64,
    /// Label smoothing of the residual head's cross-entropy.
    pub label_smoothing: f64,
}

impl Default for BcConfig {
    fn default() -> Self {
        BcConfig { epochs: 6, batch_size: 256, lr: 1e-3, weight_decay: 1e-3, label_smoothing: 0.1 }
    }
}

/// What the residual is cloned towards and aligned with ([`PolicyConfig::residual_target`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ResidualTarget {
    /// The driver's speed `residual_horizon_s` later and its steer.
    Speed,
    /// The driver's pedals and steer at the frame (the paper's action distance).
    Action,
    /// The driver's speed scale over the whole route (its speed summed over the route's
    /// moving frames over the base label's: one speed row for every frame of a (driver,
    /// route)) and its steer at the frame: a driver-level label, where the per-frame targets
    /// are mostly the situation and the driver's preference a small offset; frames where the
    /// driver brakes keep the speed target.
    Route,
}

/// How the closed loop decodes the residual ([`PolicyConfig::residual_decode`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ResidualDecode {
    Argmax,
    Mean,
    /// The most likely speed row under the row marginal, and the most likely steer column
    /// under the column marginal.
    Marginal,
}

/// What DMW and DMW-Vanilla read of the user embedding ([`PolicyConfig::profile_readout`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ProfileReadout {
    /// z_p itself, or its leading components under `profile_components`.
    Embedding,
    /// The two preference features predicted from z_p by a ridge regression fitted on the
    /// training drivers ([`super::profile`]).
    Preferences,
}

/// Which routes the expert demonstrates the base on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum DemoRoutes {
    /// Every route of synth's scene set, the test routes included: the base is a generic
    /// driving model (the paper's SimLingo was trained on PDM-Lite's demonstrations of every
    /// scenario); no human log of a test route enters training.
    All,
    /// The training routes only (a base that has never seen the test routes' scenarios).
    Training,
}

/// The base's demonstrations by synth's expert in the synthetic world (synthetic PDD only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct DemoConfig {
    /// The expert drives each route once per factor, its planned speed scaled by it (the
    /// residual grid's range, so the states a personalized policy reaches are covered);
    /// every frame is labelled with the unscaled plan. Empty: no demonstrations.
    pub speed_factors: Vec<f64>,
    pub routes: DemoRoutes,
    /// DAgger-style rounds: a base cloned on the frames so far drives the same routes at the
    /// same factors, through the closed loop's safety layer, and the expert labels every
    /// state it reaches ([`super::dagger`]); 0 turns it off. One round by default: waiting
    /// behind an obstacle for the lane rules' gap takes the base to states the expert's own
    /// demonstrations never visit.
    pub dagger_rounds: usize,
}

impl Default for DemoConfig {
    fn default() -> Self {
        DemoConfig { speed_factors: vec![0.7, 0.85, 1.0, 1.15, 1.3], routes: DemoRoutes::All, dagger_rounds: 1 }
    }
}

/// GRPO of the residual decoder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct GrpoConfig {
    /// Sampling steps.
    pub steps: usize,
    /// States per step.
    pub batch_states: usize,
    /// Residual actions sampled per state, G (the paper's 4).
    pub group: usize,
    /// Policy-ratio clip ε.
    pub clip_eps: f64,
    /// Weight of KL(π_θ || π_BC) on states that carry an instruction.
    pub kl_beta: f64,
    /// Weight of KL(π_θ || π_BC) on states without an instruction (every state of the
    /// variants that read none). Higher than `kl_beta`: there only the alignment reward
    /// moves the residual, and at `kl_beta` the instructed states' style reward, shared
    /// through the network, pulled every driver's roll-outs to one speed (the spread of
    /// DMW's mean speed scale across drivers fell from 0.10 after behaviour cloning, the
    /// humans' spread, to 0.04; measured in the README).
    pub kl_beta_uninstructed: f64,
    /// Gradient updates per sampled batch.
    pub inner_epochs: usize,
    /// AdamW learning rate.
    pub lr: f64,
    /// AdamW decoupled weight decay.
    pub weight_decay: f64,
    /// ε of the advantage normalisation (r - mean) / (std + ε).
    pub advantage_eps: f64,
    /// Probability of conditioning a state on the counter-driver's profile.
    pub p_counter: f64,
    /// Probability that a state carries an instruction (variants that read one).
    pub p_instruction: f64,
    /// Weight of the alignment reward -d(a, a_target). With advantages normalised per group
    /// only the ratio to style_weight matters, and at 1:1 the alignment term's spread drowns
    /// the style term (measured in the README).
    pub align_weight: f64,
    /// Weight of the style-aware reward.
    pub style_weight: f64,
    /// Held-out evaluation and a checkpoint every this many steps.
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
            kl_beta_uninstructed: 2.0,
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

/// The variants to train, their network, behaviour cloning and GRPO.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PolicyConfig {
    /// The variants to train.
    pub variants: Vec<Variant>,
    /// Observation inputs besides the conditioning; add "image" for the thumbnail CNN.
    pub inputs: Vec<ObsInput>,
    /// Thumbnail size (width, height).
    pub image_size: [usize; 2],
    /// Width of the hidden layers.
    pub hidden: usize,
    /// Feed the logged expert target speed (and the speed's difference to it) to the network:
    /// an ablation only. It is privileged: the expert's plan for the logged situation (in the
    /// log replay read at the nearest logged place, not for the simulated one; in the
    /// synthetic world the expert's own plan at the ego's state, which the base would copy).
    pub expert_target_input: bool,
    /// What the base's motion head is cloned on: "plan" (the expert's logged pedals as a
    /// speed one controller time constant ahead) or "target" (the expert's logged target).
    pub base_label: super::data::BaseLabel,
    /// Speed controller time constant (s): a = (v_target − v) / τ.
    pub controller_time_constant_s: f64,
    /// The controller's largest acceleration (m/s²) at the residual's speed scale 1: a
    /// comfort limit within the humans' range (their 95th percentile of |a_lon| on the
    /// default PDD: 2.22); braking is limited by the vehicle only.
    pub comfort_accel_mps2: f64,
    /// How the residual's speed scale k scales the comfort acceleration too: by
    /// 1 + gain·(k − 1) (gain 1: 1.4 to 2.6 m/s² over the grid's 0.7 to 1.3 at a comfort
    /// limit of 2). A launch reaches the limit whatever the target speed, so at gain 0 every
    /// cell accelerates alike there, where drivers differ most; also the demonstrations' and
    /// DAgger's speed factors. At most 3 (the 0.7 row keeps a tenth of the limit).
    pub residual_accel_gain: f64,
    /// Control interval (s; 5 Hz).
    pub dt_s: f64,
    /// The style reward rolls an action's command out for this long (s), the speed
    /// controller re-applied every dt_s: one interval alone barely changes the speed.
    pub reward_horizon_s: f64,
    /// A reward table file of the shape of src/policy/data/rewards.toml; unset: that table.
    #[schemars(example = "my-rewards.toml")]
    pub rewards: Option<PathBuf>,
    /// What the residual is cloned towards and GRPO aligns it with: "speed" (the cell whose
    /// speed target is nearest the speed the driver reached `residual_horizon_s` later, and
    /// whose steer is nearest the driver's) or "action" (the paper's: the cell whose final
    /// pedals and steer are nearest the driver's at that frame, an L1 distance that one
    /// frame's pedal pulse dominates, which drives the residual to its extreme cells) or
    /// "route" (the cell whose speed scale is nearest the driver's route-level speed over
    /// the base label's, and whose steer is nearest the driver's).
    pub residual_target: ResidualTarget,
    /// Under `residual_target = "route"`, measure a driver's route scale against the base's
    /// closed loop ([`super::scale_response`]): the speed factor at which the DAgger round's
    /// base reaches the driver's speed over the label on that route, rather than the ratio
    /// itself (which the base, held back by the safety layer and its waits, does not reach
    /// at that factor). Needs a DAgger round; on recorded data the ratio is used.
    pub route_scale_closed_loop: bool,
    /// The look-ahead of the speed target (s).
    pub residual_horizon_s: f64,
    /// How the closed loop turns the residual distribution into an action: "argmax" (the
    /// paper's: the most likely cell), "mean" (the mean speed scale and steer delta under
    /// the distribution) or "marginal" (the most likely speed row and the most likely steer
    /// column, each summed over the other: the joint argmax favours the row whose steer is
    /// surest, which is the identity's where the steer label is noisy).
    pub residual_decode: ResidualDecode,
    /// Profile guidance at decoding (closed loop only; training is unchanged): the residual
    /// logits the closed loop decodes are l_ref + w·(l − l_ref), where l is conditioned on
    /// the driver's profile and l_ref on the mean profile of the training drivers (their mean
    /// z_p, or the preference vectors' mean, 0), the instruction kept: w = 1 decodes the
    /// network as trained, w > 1 moves each driver further the way its profile moves the
    /// residual (the extrapolation of classifier-free guidance), 0 ignores the profile. The
    /// variants that read no profile (no-profile, style-label) are unchanged. Default 3: the
    /// trained residual orders the drivers right but about half as far apart as the humans;
    /// on two synthetic PDDs DMW's balanced AS rose with w up to 4 (default demo) and 5
    /// (seed 11, the most tried), while its 0.7-cell share and the instructions' speed
    /// ratio moved towards the limits past 3 (the sweep is in the README).
    pub profile_guidance: f64,
    /// How DMW and DMW-Vanilla read the user embedding: 0, z_p itself (the paper's, the
    /// default); m > 0, its first m principal components over the training drivers, each
    /// standardised ([`super::profile`]; the fit is written to the policy folder). With 25
    /// training drivers the residual conditioned on the 64 values of z_p fits directions of
    /// it that do not carry over; on the default demo 1 lifted DMW's in-distribution AS on
    /// three training seeds out of three (median 0.69 to 0.75) and 2 lowered the
    /// out-of-distribution AS, while on seed 11's PDD 1 lowered it (0.77 to 0.68): an option,
    /// not the default (the sweep is in the README).
    pub profile_components: usize,
    /// What DMW and DMW-Vanilla read of z_p: "embedding" (z_p, or its components under
    /// `profile_components`; the paper's) or "preferences": the driver's two preference
    /// features (MORL-PD-like's: speed over the expert's target and mean |acceleration|, each
    /// standardised) as a ridge regression predicts them from z_p, fitted on the training
    /// drivers' embeddings and logs with its penalty chosen by leave-one-driver-out error
    /// ([`super::profile`]; the fit is written to the policy folder). Every driver, out of
    /// distribution too, is read through z_p alone: a supervised bottleneck, not the
    /// driver's logs. Over three training seeds it raised DMW's out-of-distribution AS on
    /// the default demo (median 0.45 to 0.50) and on seed 11's PDD (0.62 to 0.68), while the
    /// in-distribution AS rose on the first (0.66 to 0.71) and fell on the second (0.77 to
    /// 0.73): an option, not the default (the sweep is in the README).
    pub profile_readout: ProfileReadout,
    /// The learned steer correction is bounded to ±this around the pure-pursuit steer (the
    /// expert's own correction is within ±0.26 in 98 % of its demonstration frames): an
    /// out-of-distribution state cannot turn the car around.
    pub steer_correction_limit: f64,
    /// The closed loop's safety layer ([`super::shield`]): the commanded speed never exceeds
    /// the speed from which the ego stops in time, braking at this deceleration (m/s²),
    /// behind the front vehicle along the route, before a red light's line and before a stop
    /// sign it has not stopped for; 0 turns it off. Not used in training.
    pub shield_decel_mps2: f64,
    /// Where the shield stops behind the front vehicle (m, centre to centre: about a car
    /// length and two metres).
    pub shield_stop_distance_m: f64,
    /// Where the shield stops before a light's or stop sign's line (m from the ego's centre
    /// to the line: its front bumper about at the line).
    pub shield_line_margin_m: f64,
    /// The shield's lane rules ([`super::gap`]): a lane is moved into only where each of its
    /// vehicles behind is more than this many seconds from closing in (and each ahead more
    /// than half of it per m/s of closing speed, beyond 2 m between bumpers); every actor in
    /// the ego's path is braked for as the front vehicle is (s; 0 turns the lane rules off).
    pub shield_gap_s: f64,
    /// The lane rules: an oncoming vehicle in the lane moved into must be more than this
    /// many seconds away (s).
    pub shield_oncoming_s: f64,
    /// The base's demonstrations in the synthetic world.
    pub demonstrations: DemoConfig,
    /// Behaviour cloning.
    pub bc: BcConfig,
    /// GRPO of the residual decoder.
    pub grpo: GrpoConfig,
    /// Seed of the weights' initialization, the batches and GRPO's samples.
    pub seed: u64,
}

impl Default for PolicyConfig {
    fn default() -> Self {
        PolicyConfig {
            variants: Variant::ALL.to_vec(),
            inputs: vec![ObsInput::State],
            image_size: [32, 16],
            hidden: 128,
            expert_target_input: false,
            base_label: super::data::BaseLabel::Plan,
            controller_time_constant_s: 1.0,
            comfort_accel_mps2: 2.0,
            residual_accel_gain: 1.0,
            dt_s: 0.2,
            reward_horizon_s: 1.0,
            residual_target: ResidualTarget::Speed,
            steer_correction_limit: 0.3,
            shield_decel_mps2: 3.0,
            shield_stop_distance_m: 7.0,
            shield_line_margin_m: 3.0,
            shield_gap_s: 2.0,
            shield_oncoming_s: 6.0,
            residual_horizon_s: 1.0,
            route_scale_closed_loop: true,
            residual_decode: ResidualDecode::Argmax,
            profile_guidance: 3.0,
            profile_components: 0,
            profile_readout: ProfileReadout::Embedding,
            rewards: None,
            demonstrations: DemoConfig::default(),
            bc: BcConfig::default(),
            grpo: GrpoConfig::default(),
            seed: 7,
        }
    }
}

fn bad(field: &'static str, reason: impl Into<String>) -> ParamError {
    ParamError::new(field, reason)
}

impl PolicyConfig {
    /// Reads a TOML (`.toml`) or JSON config; absent fields keep their defaults.
    pub fn read(path: &Path) -> Result<Self, CommonError> {
        crate::files::read_config(path)
    }

    pub fn check(&self) -> Result<(), ParamError> {
        if self.variants.is_empty() {
            return Err(bad("variants", "name at least one variant"));
        }
        let mut v = self.variants.clone();
        v.sort();
        v.dedup();
        if v.len() != self.variants.len() {
            return Err(bad("variants", "a variant is named twice"));
        }
        ensure(self.inputs.contains(&ObsInput::State), "inputs", || {
            format!("the state input is required (the controller needs the speed), got {:?}", self.inputs)
        })?;
        ensure(!self.image_size.contains(&0), "image_size", || format!("must be positive, got {:?}", self.image_size))?;
        ensure(self.hidden > 0, "hidden", || format!("must be positive, got {:?}", self.hidden))?;
        ensure(self.controller_time_constant_s > 0.0, "controller_time_constant_s", || {
            format!("must be positive, got {:?}", self.controller_time_constant_s)
        })?;
        ensure(self.comfort_accel_mps2 > 0.0, "comfort_accel_mps2", || format!("must be positive, got {}", self.comfort_accel_mps2))?;
        ensure((0.0..=3.0).contains(&self.residual_accel_gain), "residual_accel_gain", || {
            format!("must be within 0 to 3 (0: the speed scale leaves the acceleration limit alone), got {}", self.residual_accel_gain)
        })?;
        ensure(self.demonstrations.speed_factors.iter().all(|f| f.is_finite() && *f > 0.0), "demonstrations.speed_factors", || {
            "every factor must be positive".into()
        })?;
        ensure(self.dt_s > 0.0, "dt_s", || format!("must be positive, got {:?}", self.dt_s))?;
        ensure(self.reward_horizon_s >= self.dt_s, "reward_horizon_s", || format!("at least dt_s ({})", self.dt_s))?;
        ensure(self.residual_horizon_s >= self.dt_s, "residual_horizon_s", || format!("at least dt_s ({})", self.dt_s))?;
        ensure(self.steer_correction_limit >= 0.0, "steer_correction_limit", || {
            format!("must not be negative, got {:?}", self.steer_correction_limit)
        })?;
        ensure(self.profile_guidance >= 0.0 && self.profile_guidance <= 10.0, "profile_guidance", || {
            format!("in [0, 10] (1 decodes the network as trained), got {:?}", self.profile_guidance)
        })?;
        ensure(self.profile_readout == ProfileReadout::Embedding || self.profile_components == 0, "profile_readout", || {
            format!("\"preferences\" reads all of z_p: set profile_components to 0, got {}", self.profile_components)
        })?;
        ensure(self.shield_decel_mps2 >= 0.0, "shield_decel_mps2", || {
            format!("must not be negative (0 turns the shield off), got {}", self.shield_decel_mps2)
        })?;
        ensure(self.shield_gap_s >= 0.0 && self.shield_gap_s.is_finite(), "shield_gap_s", || {
            format!("must be finite and not negative (0 turns the lane rules off), got {}", self.shield_gap_s)
        })?;
        ensure(self.shield_oncoming_s >= 0.0 && self.shield_oncoming_s.is_finite(), "shield_oncoming_s", || {
            format!("must be finite and not negative, got {}", self.shield_oncoming_s)
        })?;
        let (b, g) = (&self.bc, &self.grpo);
        ensure(b.epochs > 0, "bc.epochs", || format!("must be positive, got {:?}", b.epochs))?;
        ensure(b.batch_size > 0, "bc.batch_size", || format!("must be positive, got {:?}", b.batch_size))?;
        ensure(b.lr > 0.0, "bc.lr", || format!("must be positive, got {:?}", b.lr))?;
        ensure((0.0..1.0).contains(&b.label_smoothing), "bc.label_smoothing", || format!("in [0, 1), got {:?}", b.label_smoothing))?;
        ensure(g.group >= 2, "grpo.group", || format!("GRPO needs at least 2 samples per state, got {:?}", g.group))?;
        ensure(g.batch_states > 0, "grpo.batch_states", || format!("must be positive, got {:?}", g.batch_states))?;
        ensure(g.inner_epochs > 0, "grpo.inner_epochs", || format!("must be positive, got {:?}", g.inner_epochs))?;
        ensure(g.eval_every > 0, "grpo.eval_every", || format!("must be positive, got {:?}", g.eval_every))?;
        ensure(g.lr > 0.0, "grpo.lr", || format!("must be positive, got {:?}", g.lr))?;
        ensure(g.clip_eps > 0.0 && g.clip_eps < 1.0, "grpo.clip_eps", || format!("in (0, 1), got {:?}", g.clip_eps))?;
        ensure(g.kl_beta >= 0.0, "grpo.kl_beta", || format!("0 or positive, got {:?}", g.kl_beta))?;
        ensure(g.kl_beta_uninstructed >= 0.0, "grpo.kl_beta_uninstructed", || format!("0 or positive, got {:?}", g.kl_beta_uninstructed))?;
        ensure(g.advantage_eps > 0.0, "grpo.advantage_eps", || format!("must be positive, got {:?}", g.advantage_eps))?;
        ensure((0.0..=1.0).contains(&g.p_counter), "grpo.p_counter", || format!("a probability, in [0, 1], got {:?}", g.p_counter))?;
        ensure((0.0..=1.0).contains(&g.p_instruction), "grpo.p_instruction", || format!("a probability, in [0, 1], got {:?}", g.p_instruction))?;
        Ok(())
    }
}

#[derive(Debug, Clone)]
pub struct TrainParams {
    pub dataset: PathBuf,
    /// EMB_DIR of `pdd encoders embed` (user_embeddings.parquet).
    pub embeddings: PathBuf,
    /// The output folder of `pdd augment` (augmented.parquet).
    pub augment: PathBuf,
    pub out: PathBuf,
    pub config: PolicyConfig,
    /// `splits.json`; without it the default split of `pdd split`.
    pub splits: Option<PathBuf>,
    pub resume: bool,
    /// Run at most this many checkpoints (BC epochs or GRPO chunks) now, leaving OUT.partial.
    pub stop_after: Option<usize>,
    pub force: bool,
    /// Where the dataset's source folder is now, when it moved (`--source-root`; see
    /// [`crate::convert::source_root`]).
    pub source_root: Option<PathBuf>,
}
