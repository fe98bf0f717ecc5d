//! Parameters of `pdd convert`: [`ConvertConfig`], what the dataset holds and where the
//! input comes from (the pipeline's `[convert]` section), and [`ConvertParams`], the raw
//! root, the output and how the run goes (threads, strictness, shards, resuming).

use crate::error::{ensure, ParamError};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// How camera frames are stored in the dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ImageMode {
    /// The relative path, width, height and byte size in `frames`.
    #[default]
    Ref,
    /// Also a small RGB thumbnail per frame in `images/` (DCT-scaled decode).
    Thumbnails,
    /// Also the original JPEG bytes per frame in `images/`.
    Embed,
}

impl ImageMode {
    pub fn as_str(self) -> &'static str {
        match self {
            ImageMode::Ref => "ref",
            ImageMode::Thumbnails => "thumbnails",
            ImageMode::Embed => "embed",
        }
    }
}

/// The layout of the input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum SourceKind {
    /// `profiles/` and `routes/<driver>/<route>/{route.json,rgb,anno}`.
    #[default]
    PddRaw,
    /// Roll-out run folders holding `metric/metric_info.json`.
    DmwMetric,
    /// The public release's layout: `driver_XX/data/<Scenario>/{metric,boxes,images}`.
    PddRelease,
    /// PDM-Lite / carla_garage expert training data: route folders with
    /// `measurements/`, `boxes/`, `rgb/` and `results.json.gz`.
    PdmLite,
    /// Whichever of the above the folder holds, as `pdd inspect` detects it.
    Auto,
}

impl SourceKind {
    /// The layout this source reads, for errors about a folder that holds none of it.
    pub fn layout(self) -> &'static str {
        match self {
            SourceKind::PddRaw => "routes/<driver>/<route>/ with route.json, rgb/ and anno/",
            SourceKind::DmwMetric => "roll-out folders with metric/metric_info.json",
            SourceKind::PddRelease => "driver_XX/data/<Scenario>/ with metric/, boxes/ and images/",
            SourceKind::PdmLite => "route folders with measurements/*.json.gz (and boxes/, rgb/, results.json.gz)",
            SourceKind::Auto => "any of the layouts of pdd-raw, pdd-release, pdm-lite and dmw-metric",
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            SourceKind::PddRaw => "pdd-raw",
            SourceKind::DmwMetric => "dmw-metric",
            SourceKind::PddRelease => "pdd-release",
            SourceKind::PdmLite => "pdm-lite",
            SourceKind::Auto => "auto",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema, clap::Args)]
#[serde(default, deny_unknown_fields)]
pub struct ConvertConfig {
    /// Input layout.
    #[arg(long, value_enum, default_value_t = Self::default().source)]
    pub source: SourceKind,
    /// Image storage; export can use thumbnails.
    #[arg(long, value_enum, default_value_t = Self::default().images)]
    pub images: ImageMode,
    /// Thumbnail width in the `thumbnails` mode (px).
    #[arg(long, default_value_t = Self::default().thumb_width)]
    pub thumb_width: u32,
    /// Thumbnail height in the `thumbnails` mode (px).
    #[arg(long, default_value_t = Self::default().thumb_height)]
    pub thumb_height: u32,
    /// The questionnaires: a folder of profile JSON files or a survey CSV export. Unset: the
    /// first of `profiles/`, `personal_info/` and `user_profile_data/personal_info/` under the
    /// raw root that holds JSON files. A JSON file not in pdd's questionnaire shape is the
    /// profile of the driver it is named after, read as free text.
    #[arg(long, alias = "profiles-csv", value_name = "DIR|CSV")]
    #[serde(alias = "profiles_csv")]
    #[schemars(example = "survey.csv")]
    pub profiles: Option<PathBuf>,
    /// `dmw-metric` and `pdd-release` runs without route.json: the scenario they drove (a
    /// PDD scenario gets its scenario type; any other name is kept with a null type).
    #[arg(long)]
    #[schemars(example = &"ParkedObstacle")]
    pub scenario: Option<String>,
    /// `dmw-metric` and `pdd-release` runs without route.json: a leaderboard or Bench2Drive
    /// route file; a run whose folder path holds one of its route ids drove that route's
    /// (first) scenario.
    #[arg(long = "routes", value_name = "FILE.xml")]
    #[schemars(example = "bench2drive220.xml")]
    pub routes_file: Option<PathBuf>,
    /// Frames without human controls (DMW's metric log has none) get the throttle, brake and
    /// steer that take pdd's default vehicle model from the frame's logged speed and yaw to the
    /// next frame's (what the simulator needs to replay the log, not the human's pedals);
    /// recorded as `action_source` = `derived` in routes.parquet. Off: such actions stay null
    /// and the stages that need actions say so.
    #[arg(long)]
    pub derive_actions: bool,
    /// Resample every route to this rate (Hz; e.g. 5, the PDD's, for DMW's 20 Hz metric logs):
    /// a route logged at k times it keeps every step whose number is a multiple of k, renumbered
    /// step / k; nothing is aggregated (schema/README.md). Unset: the logged rate.
    #[arg(long, value_name = "HZ")]
    #[schemars(example = 5.0)]
    pub resample: Option<f64>,
    /// `pdm-lite`: the driver id of the expert's routes (unset: the raw folder's name).
    #[arg(long)]
    #[schemars(example = &"pdm_lite")]
    pub driver: Option<String>,
}

impl Default for ConvertConfig {
    fn default() -> Self {
        ConvertConfig {
            source: SourceKind::PddRaw,
            images: ImageMode::Ref,
            thumb_width: 64,
            thumb_height: 32,
            profiles: None,
            scenario: None,
            routes_file: None,
            derive_actions: false,
            resample: None,
            driver: None,
        }
    }
}

impl ConvertConfig {
    pub fn check(&self) -> Result<(), ParamError> {
        let ok = |v: u32| (8..=1024).contains(&v);
        ensure(ok(self.thumb_width), "thumb_width", || format!("must be between 8 and 1024 pixels, got {:?}", self.thumb_width))?;
        ensure(ok(self.thumb_height), "thumb_height", || format!("must be between 8 and 1024 pixels, got {:?}", self.thumb_height))?;
        ensure(self.resample.is_none_or(|hz| hz.is_finite() && hz > 0.0), "resample", || {
            format!("must be a positive rate in Hz, got {:?}", self.resample)
        })
    }
}

/// `K/N` of `--shard`.
pub fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let (k, n) = s.split_once('/').ok_or_else(|| format!("`{s}`: expected K/N"))?;
    Ok((k.trim().parse().map_err(|_| format!("`{s}`: bad K"))?, n.trim().parse().map_err(|_| format!("`{s}`: bad N"))?))
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, clap::Args)]
#[serde(default, deny_unknown_fields)]
pub struct ConvertParams {
    /// Raw PDD root (profiles/ and routes/), or a folder of roll-out runs with --source dmw-metric.
    pub raw: PathBuf,
    /// Output dataset folder.
    #[arg(long, default_value_os_t = Self::default().out)]
    pub out: PathBuf,
    /// Worker threads; 0 uses every core.
    #[arg(long, default_value_t = Self::default().jobs)]
    pub jobs: usize,
    /// Fail on any diagnostic instead of reporting it (nothing is written).
    #[arg(long)]
    pub strict: bool,
    /// Replace an existing output folder and redo every route (without it, a rerun after an
    /// interruption resumes from `<out>.partial`).
    #[arg(long)]
    pub force: bool,
    /// Convert only shard K of N (1-based, e.g. 3/8): routes whose index in the sorted route
    /// list is K-1 modulo N, for a Slurm array or a Kubernetes indexed Job; `pdd merge`
    /// combines the shards.
    #[arg(long, value_parser = parse_shard)]
    pub shard: Option<(usize, usize)>,
    /// Crash testing only: fail once this many routes are done, as an interrupted run would.
    #[serde(skip)]
    #[arg(skip)]
    #[doc(hidden)]
    pub interrupt_after_routes: Option<usize>,
    /// For a stage that converts inside its own staging folder and then renames it:
    /// (staging folder, final folder); the source root is recorded as it will be found.
    #[serde(skip)]
    #[arg(skip)]
    pub relocation: Option<super::source_root::Relocation>,
    #[serde(flatten)]
    #[command(flatten)]
    pub config: ConvertConfig,
}

impl Default for ConvertParams {
    fn default() -> Self {
        Self {
            raw: "pdd-raw".into(),
            out: "pdd-dataset".into(),
            jobs: 0,
            strict: false,
            force: false,
            shard: None,
            interrupt_after_routes: None,
            relocation: None,
            config: ConvertConfig::default(),
        }
    }
}

impl ConvertParams {
    pub fn check(&self) -> Result<(), ParamError> {
        self.config.check()?;
        ensure(!self.out.as_os_str().is_empty(), "out", || "must not be empty".into())?;
        if let Some((k, n)) = self.shard {
            ensure(n > 0 && k > 0 && k <= n, "shard", || format!("{k}/{n}: need 1 <= K <= N"))?;
        }
        ensure(self.raw != self.out, "out", || "must differ from the raw root".into())
    }
}
