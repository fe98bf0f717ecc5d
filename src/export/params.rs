//! Parameters of `pdd export`: [`ExportConfig`], how samples are cut, shuffled and sharded
//! (the pipeline's `[export]` section, the command's flags), and [`ExportParams`], the
//! inputs and the output.

use crate::error::{ensure, ParamError};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum ExportImages {
    /// The original JPEG bytes, one `.jpg` per frame.
    #[default]
    Jpeg,
    /// The dataset's thumbnails (convert --images thumbnails), as a uint8 (K, H, W, 3) array.
    Thumbnails,
    /// `--format lerobot` only: the original JPEGs encoded into MP4 videos (H.264, by an
    /// ffmpeg with libx264: `PDD_FFMPEG` or `ffmpeg` on PATH).
    Video,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum ShardFormat {
    /// `{split}-{000000..}.tar`, the files of a sample sharing a key.
    #[default]
    Webdataset,
    /// `data/{split}-00000-of-000NN.parquet`, one row per sample.
    Parquet,
    /// A LeRobot v3.0 dataset (meta/, data/chunk-000/file-000.parquet), one row per frame and
    /// one episode per (driver, route); window, stride, seed and buffer_routes do not apply,
    /// and the shard size bounds a data file.
    Lerobot,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema, clap::Args)]
#[serde(default, deny_unknown_fields)]
pub struct ExportConfig {
    /// Shard format.
    #[arg(long, value_enum, default_value_t = Self::default().format)]
    pub format: ShardFormat,
    /// Frames per sample.
    #[arg(long, default_value_t = Self::default().window)]
    pub window: usize,
    /// Frames between the starts of consecutive windows of a route.
    #[arg(long, default_value_t = Self::default().stride)]
    pub stride: usize,
    /// Upper bound of a shard's size in bytes (a single larger sample gets a shard of its
    /// own); on the command line also with a unit, e.g. 256MB, 1GB, 500kB.
    #[arg(long, alias = "shard-size", value_parser = parse_bytes, default_value_t = Self::default().shard_size_bytes)]
    pub shard_size_bytes: u64,
    /// Images: the original JPEGs, or the dataset's thumbnails.
    #[arg(long, value_enum, default_value_t = Self::default().images)]
    pub images: ExportImages,
    /// Seed of the shuffle.
    #[arg(long, default_value_t = Self::default().seed)]
    pub seed: u64,
    /// Routes held in memory and shuffled together.
    #[arg(long, default_value_t = Self::default().buffer_routes)]
    pub buffer_routes: usize,
    /// `--format lerobot` only: each episode's task is its scenario and a style instruction
    /// of the paper's set (src/instructions/instructions.toml) for the style its driver drove
    /// it in, taken from `questionnaire` (the self-rated style: 1-3 conservative, 4 neutral,
    /// 5-7 aggressive), `behaviour` (the log's mean speed among the drivers of its route:
    /// lowest, middle or highest third; routes with fewer than 3 drivers get none) or a CSV
    /// file with the columns driver_id,style or driver_id,route_id,style (a route's row wins
    /// over its driver's). An episode without a style keeps the scenario alone. Unset: no
    /// instructions.
    #[arg(long, value_name = "SOURCE", value_parser = StyleSource::parse)]
    #[schemars(with = "Option<String>", example = &"behaviour")]
    pub instructions: Option<StyleSource>,
    /// The wording of the instructions (`--instructions`): how directly they state the style.
    #[arg(long, value_enum, default_value_t = Self::default().directness)]
    pub directness: Wording,
}

/// Where `--instructions` takes each episode's driving style from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum StyleSource {
    /// The driver's answer to `self_rated_style`.
    Questionnaire,
    /// The log's mean speed ranked among the route's drivers.
    Behaviour,
    /// A CSV file of styles by driver, or by driver and route.
    File(PathBuf),
}

impl StyleSource {
    /// `questionnaire`, `behaviour` (or `behavior`), else a file's path.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s.trim() {
            "" => Err("give questionnaire, behaviour or a CSV file".into()),
            "questionnaire" => Ok(StyleSource::Questionnaire),
            "behaviour" | "behavior" => Ok(StyleSource::Behaviour),
            path => Ok(StyleSource::File(PathBuf::from(path))),
        }
    }

    pub fn name(&self) -> String {
        match self {
            StyleSource::Questionnaire => "questionnaire".into(),
            StyleSource::Behaviour => "behaviour".into(),
            StyleSource::File(p) => p.display().to_string(),
        }
    }
}

impl TryFrom<String> for StyleSource {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        StyleSource::parse(&s)
    }
}

impl From<StyleSource> for String {
    fn from(s: StyleSource) -> String {
        s.name()
    }
}

/// How directly the exported instructions word their style.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Wording {
    /// Names the behaviour ("please drive faster").
    #[default]
    Explicit,
    /// States a need the behaviour follows from ("I'm running late").
    Implicit,
    /// Describes a situation the need must be inferred from.
    VeryImplicit,
    /// Episode i takes explicit, implicit and very implicit in turn (i mod 3).
    Mixed,
}

impl Wording {
    /// The directness of episode `episode_index`'s instruction.
    pub fn directness(self, episode_index: usize) -> crate::instructions::Directness {
        use crate::instructions::Directness;
        match self {
            Wording::Explicit => Directness::Explicit,
            Wording::Implicit => Directness::Implicit,
            Wording::VeryImplicit => Directness::VeryImplicit,
            Wording::Mixed => Directness::ALL[episode_index % 3],
        }
    }
}

impl Default for ExportConfig {
    fn default() -> Self {
        ExportConfig {
            format: ShardFormat::Webdataset,
            window: 4,
            stride: 4,
            shard_size_bytes: 256 << 20,
            images: ExportImages::Jpeg,
            seed: 7,
            buffer_routes: 16,
            instructions: None,
            directness: Wording::Explicit,
        }
    }
}

impl ExportConfig {
    pub fn check(&self) -> Result<(), ParamError> {
        ensure(self.window > 0, "window", || format!("must be positive, got {:?}", self.window))?;
        ensure(self.stride > 0, "stride", || format!("must be positive, got {:?}", self.stride))?;
        ensure(self.buffer_routes > 0, "buffer_routes", || format!("must be positive, got {:?}", self.buffer_routes))?;
        ensure(self.images != ExportImages::Video || self.format == ShardFormat::Lerobot, "images", || {
            let format = serde_json::to_value(self.format).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default();
            format!("video is written for --format lerobot only, got --format {format}")
        })?;
        ensure(self.instructions.is_none() || self.format == ShardFormat::Lerobot, "instructions", || {
            "episode tasks are written for --format lerobot only".to_string()
        })?;
        ensure(self.shard_size_bytes >= 4096, "shard_size_bytes", || format!("at least 4096 bytes, got {:?}", self.shard_size_bytes))
    }
}

/// A size in bytes, optionally with a unit (k, kB, KiB, M, MB, MiB, G, GB, GiB: powers of 1024).
pub fn parse_bytes(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let split = t.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let n: f64 = num.parse().map_err(|_| format!("`{s}`: bad number"))?;
    let mult = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1.0,
        "kb" | "k" | "kib" => 1024.0,
        "mb" | "m" | "mib" => 1024.0 * 1024.0,
        "gb" | "g" | "gib" => 1024.0 * 1024.0 * 1024.0,
        u => return Err(format!("`{s}`: unknown unit `{u}`")),
    };
    Ok((n * mult) as u64)
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, clap::Args)]
#[serde(default, deny_unknown_fields)]
pub struct ExportParams {
    /// A converted dataset.
    pub dataset: PathBuf,
    /// splits.json of `pdd split`.
    #[arg(long, default_value_os_t = Self::default().splits)]
    pub splits: PathBuf,
    /// Output folder (the shards and index.json).
    #[arg(long, default_value_os_t = Self::default().out)]
    pub out: PathBuf,
    /// A folder with user_embeddings.parquet: each sample gets its driver's z_p.
    #[arg(long)]
    pub embeddings: Option<PathBuf>,
    /// `pdd augment`'s output: each sample gets the augmented actions of its frames.
    #[arg(long)]
    pub augment: Option<PathBuf>,
    /// Replace the output folder if it exists.
    #[arg(long)]
    pub force: bool,
    #[arg(long, value_name = "DIR", help = crate::convert::source_root::HELP)]
    pub source_root: Option<PathBuf>,
    #[serde(flatten)]
    #[command(flatten)]
    pub config: ExportConfig,
}

impl Default for ExportParams {
    fn default() -> Self {
        ExportParams {
            dataset: PathBuf::from("pdd-dataset"),
            splits: PathBuf::from("splits.json"),
            out: PathBuf::from("pdd-shards"),
            embeddings: None,
            augment: None,
            source_root: None,
            force: false,
            config: ExportConfig::default(),
        }
    }
}
