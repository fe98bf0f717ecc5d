//! What a study is ([`StudyConfig`], the TOML file of `pdd study clips --design`): which
//! design, drivers, routes, methods and styles, how many evaluators and the seed, and how
//! the clips are drawn ([`ClipConfig`]); and the parameters of the four commands. Checked
//! before anything runs.

use crate::error::{ensure, ParamError};
use crate::instructions::Style;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The paper's two user studies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Design {
    /// Long-term alignment: a driver's own logged drives as the reference, then roll-outs of
    /// several methods conditioned on that driver, blind and shuffled, each rated 0–10 for
    /// "drives like this driver".
    Alignment,
    /// Instruction following: one scenario under the three styles for each method, blind and
    /// shuffled, each clip rated 0–10 on the paper's three criteria.
    Instruction,
}

impl Design {
    pub fn as_str(self) -> &'static str {
        match self {
            Design::Alignment => "alignment",
            Design::Instruction => "instruction",
        }
    }

    /// The criteria each clip of a trial is rated on.
    pub fn criteria(self) -> &'static [Criterion] {
        match self {
            Design::Alignment => &[Criterion::Alignment],
            Design::Instruction => &[Criterion::Instruction, Criterion::Efficiency, Criterion::Safety],
        }
    }
}

/// What a rating answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Criterion {
    /// Drives like the reference driver.
    Alignment,
    /// Follows the instruction it was given.
    Instruction,
    /// Efficiency, comfort and smoothness.
    Efficiency,
    /// Perceived safety.
    Safety,
}

impl Criterion {
    pub const ALL: [Criterion; 4] = [Criterion::Alignment, Criterion::Instruction, Criterion::Efficiency, Criterion::Safety];

    pub fn as_str(self) -> &'static str {
        match self {
            Criterion::Alignment => "alignment",
            Criterion::Instruction => "instruction",
            Criterion::Efficiency => "efficiency",
            Criterion::Safety => "safety",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.as_str() == s)
    }

    /// The question an evaluator reads.
    pub fn question(self) -> &'static str {
        match self {
            Criterion::Alignment => "How much does this drive look like the reference driver's driving? (0 = not at all, 10 = the same driver)",
            Criterion::Instruction => "How well does this drive follow its instruction? (0 = not at all, 10 = perfectly)",
            Criterion::Efficiency => "How efficient, comfortable and smooth is this drive? (0 = not at all, 10 = very)",
            Criterion::Safety => "How safe does this drive feel? (0 = dangerous, 10 = completely safe)",
        }
    }
}

/// The lowest and highest rating.
pub const RATING_MAX: u8 = 10;

/// How clips are drawn.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ClipConfig {
    /// Frames per second of the animation (default 10).
    pub fps: u32,
    /// The longest a clip plays (s, default 20): where the study's longest drive is longer,
    /// every clip plays faster, by the smallest whole factor that fits it (the page says so).
    pub max_seconds: f64,
    /// A fixed whole factor faster than real time instead (0, the default: from
    /// `max_seconds`). One factor for every clip of the study, so that speeds compare on sight.
    pub speedup: u32,
    /// Width of the top-down view and of the strip under it (px, default 360).
    pub width_px: u32,
    /// Height of the top-down view (px, default 300).
    pub view_height_px: u32,
    /// Height of the speed and acceleration strip (px, default 90).
    pub strip_height_px: u32,
    /// Scale of the top-down view (px per m, default 4: 90 m across at the default width).
    pub px_per_m: f64,
    /// Draw the front camera beside the top-down view (`width_px` wide, half as high) where
    /// the input has one: on a synthetic PDD re-rendered from the drive (roll-outs too), else
    /// the dataset's recorded frames (logs only). Default on.
    pub camera: bool,
}

impl Default for ClipConfig {
    fn default() -> Self {
        ClipConfig { fps: 10, max_seconds: 20.0, speedup: 0, width_px: 360, view_height_px: 300, strip_height_px: 90, px_per_m: 4.0, camera: true }
    }
}

impl ClipConfig {
    pub fn check(&self) -> Result<(), ParamError> {
        ensure((1..=50).contains(&self.fps), "clip.fps", || format!("{} (1 to 50)", self.fps))?;
        ensure(self.max_seconds.is_finite() && self.max_seconds >= 1.0, "clip.max_seconds", || format!("{} (at least 1 s)", self.max_seconds))?;
        ensure(self.speedup <= 100, "clip.speedup", || format!("{} (0 to 100)", self.speedup))?;
        for (field, v) in
            [("clip.width_px", self.width_px), ("clip.view_height_px", self.view_height_px), ("clip.strip_height_px", self.strip_height_px)]
        {
            ensure((40..=2000).contains(&v), field, || format!("{v} px (40 to 2000)"))?;
        }
        ensure(self.px_per_m.is_finite() && self.px_per_m > 0.2 && self.px_per_m <= 50.0, "clip.px_per_m", || {
            format!("{} (0.2 to 50)", self.px_per_m)
        })
    }
}

/// A study, as its TOML file writes it (every field optional).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct StudyConfig {
    /// `alignment` (default) or `instruction`.
    pub design: Design,
    /// Conditioning drivers; empty: the evaluation's drivers (of a dataset: all).
    pub drivers: Vec<String>,
    /// Routes rated; empty: the evaluation's test routes (of a dataset: all).
    pub routes: Vec<String>,
    /// Methods compared: the evaluation's sources (`human-replay`, `base`, `expert`,
    /// `own-model`, a variant such as `dmw` for its run without instruction, or a source
    /// such as `dmw/none`), a name of `sources`, or the built-in `logs` (the driver's own log
    /// of the route) and `other-driver` (another driver's log of it, the same for every
    /// evaluator: a negative control). Instruction design: variants only. Empty: the
    /// human replay and every variant (alignment), every instructed variant (instruction);
    /// of a dataset, `logs` and `other-driver`.
    pub methods: Vec<String>,
    /// Instruction design: the styles shown (default all three).
    pub styles: Vec<Style>,
    /// More roll-outs by method name: converted datasets (CARLA roll-outs converted with
    /// `--source dmw-metric`, say), their drivers the conditioning drivers; relative paths
    /// are read from the design file's folder.
    pub sources: BTreeMap<String, PathBuf>,
    /// Alignment: how many of the driver's own logs of other routes each trial shows as the
    /// reference (default 2).
    pub reference_clips: usize,
    /// Evaluators (default 5).
    pub evaluators: usize,
    /// Evaluators who rate each trial (0, the default: all of them); the trials are spread
    /// evenly over the evaluators.
    pub raters_per_trial: usize,
    /// Seed of the assignment (which evaluator sees what, in which order) and of the
    /// simulated panel (default 7).
    pub seed: u64,
    /// Secret the evaluators' link tokens and the clips' file names are derived from; empty
    /// (the default): drawn from the operating system when the study is built, so that
    /// neither can be guessed from the seed. Set it to build the same study folder again,
    /// byte for byte.
    pub secret: String,
    pub clip: ClipConfig,
}

impl Default for StudyConfig {
    fn default() -> Self {
        StudyConfig {
            design: Design::Alignment,
            drivers: Vec::new(),
            routes: Vec::new(),
            methods: Vec::new(),
            styles: Style::ALL.to_vec(),
            sources: BTreeMap::new(),
            reference_clips: 2,
            evaluators: 5,
            raters_per_trial: 0,
            seed: 7,
            secret: String::new(),
            clip: ClipConfig::default(),
        }
    }
}

impl StudyConfig {
    pub fn check(&self) -> Result<(), ParamError> {
        ensure((1..=500).contains(&self.evaluators), "evaluators", || format!("{} (1 to 500)", self.evaluators))?;
        ensure(self.raters_per_trial <= self.evaluators, "raters_per_trial", || {
            format!("{} is more than the {} evaluators", self.raters_per_trial, self.evaluators)
        })?;
        ensure(self.reference_clips <= 10, "reference_clips", || format!("{} (0 to 10)", self.reference_clips))?;
        ensure(self.design != Design::Instruction || !self.styles.is_empty(), "styles", || "the instruction design needs at least one style".into())?;
        for (field, list) in [("drivers", &self.drivers), ("routes", &self.routes), ("methods", &self.methods)] {
            let mut seen = std::collections::BTreeSet::new();
            if let Some(d) = list.iter().find(|d| !seen.insert(d.as_str())) {
                return Err(ParamError::new(field, format!("{d} is listed twice")));
            }
        }
        if let Some(name) = self.sources.keys().find(|n| n.is_empty() || n.contains(['/', '\\'])) {
            return Err(ParamError::new("sources", format!("`{name}`: a method name is a non-empty word")));
        }
        self.clip.check()
    }

    /// How many evaluators rate each trial.
    pub fn raters(&self) -> usize {
        if self.raters_per_trial == 0 {
            self.evaluators
        } else {
            self.raters_per_trial
        }
    }
}

/// `pdd study clips`.
#[derive(Debug, Clone, PartialEq)]
pub struct ClipsParams {
    /// `pdd policy eval`'s output folder, or a converted dataset.
    pub input: PathBuf,
    pub out: PathBuf,
    pub config: StudyConfig,
    /// Folder relative `sources` paths are read from (the design file's).
    pub base_dir: PathBuf,
    pub force: bool,
}

impl ClipsParams {
    pub fn check(&self) -> Result<(), ParamError> {
        if !self.input.is_dir() {
            let state = if self.input.exists() { "is a file" } else { "does not exist" };
            return Err(ParamError::new(
                "input",
                format!("{} {state}; expected `pdd policy eval`'s output folder or a converted dataset", self.input.display()),
            )
            .at(&self.input));
        }
        self.config.check()
    }
}

/// `pdd study simulate`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimulateParams {
    pub study: PathBuf,
    /// How many of the study's evaluators answer, the first ones (default: all).
    pub evaluators: Option<usize>,
    /// Spread of one rating around the evaluator's judgement (rating points, default 1).
    pub noise: f64,
    /// Spread of the evaluators' personal offsets (rating points, default 0.5).
    pub bias: f64,
    /// Seed of the noise (default: the study's).
    pub seed: Option<u64>,
    pub force: bool,
}

impl SimulateParams {
    pub fn new(study: PathBuf) -> Self {
        SimulateParams { study, evaluators: None, noise: 1.0, bias: 0.5, seed: None, force: false }
    }

    pub fn check(&self) -> Result<(), ParamError> {
        ensure(self.evaluators.is_none_or(|e| e >= 1), "evaluators", || "must be at least 1".into())?;
        ensure(self.noise.is_finite() && (0.0..=5.0).contains(&self.noise), "noise", || format!("{} (0 to 5 rating points)", self.noise))?;
        ensure(self.bias.is_finite() && (0.0..=5.0).contains(&self.bias), "bias", || format!("{} (0 to 5 rating points)", self.bias))
    }
}

/// `pdd study score`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScoreParams {
    pub study: PathBuf,
    /// Answer files (JSON lines or the static pages' CSV); empty: every `answers*.jsonl` and
    /// `answers*.csv` in the study folder.
    pub answers: Vec<PathBuf>,
}

/// The studies a pipeline run makes of its policy evaluation (the `[study]` section), both
/// designs, answered by the simulated panel: what lets the whole path run without people and
/// puts a Ratings column (marked simulated) into the report. A study with people is built
/// with `pdd study clips` on the run's `policy-eval/`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PanelStudies {
    /// Conditioning drivers shown: this many of the evaluation's, in- and out-of-distribution
    /// alternately (default 4).
    pub drivers: usize,
    /// Test routes shown: the evaluation's first ones (default 2).
    pub routes: usize,
    /// Simulated evaluators (default 5).
    pub evaluators: usize,
    /// Of them, rating each trial (default 3).
    pub raters_per_trial: usize,
    /// Seed of the assignment and of the panel (default 7).
    pub seed: u64,
    /// Spread of one simulated rating around the evaluator's judgement (rating points,
    /// default 1).
    pub noise: f64,
    /// Spread of the simulated evaluators' personal offsets (rating points, default 0.5).
    pub bias: f64,
    /// How clips are drawn (default as `pdd study clips`, at 5 frames per second).
    pub clip: ClipConfig,
}

impl Default for PanelStudies {
    fn default() -> Self {
        let s = SimulateParams::new(PathBuf::new());
        PanelStudies {
            drivers: 4,
            routes: 2,
            evaluators: 5,
            raters_per_trial: 3,
            seed: 7,
            noise: s.noise,
            bias: s.bias,
            clip: ClipConfig { fps: 5, ..ClipConfig::default() },
        }
    }
}
