//! Parameters of `pdd convert`, with documented defaults.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// How camera frames are stored in the dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum ImageMode {
    /// The relative path, width, height and byte size in `frames` (default).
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum SourceKind {
    /// `profiles/` and `routes/<driver>/<route>/{route.json,rgb,anno}` (default).
    #[default]
    PddRaw,
    /// Roll-out run folders holding `metric/metric_info.json`.
    DmwMetric,
    /// The public release's layout: `driver_XX/data/<Scenario>/{metric,boxes,images}`.
    PddRelease,
}

impl SourceKind {
    pub fn as_str(self) -> &'static str {
        match self {
            SourceKind::PddRaw => "pdd-raw",
            SourceKind::DmwMetric => "dmw-metric",
            SourceKind::PddRelease => "pdd-release",
        }
    }
}

/// What `pdd convert` converts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ConvertParams {
    /// Raw PDD root (default `pdd-raw`).
    pub raw: PathBuf,
    /// Output dataset folder (default `pdd-dataset`).
    pub out: PathBuf,
    /// Worker threads; 0 uses every core (default 0).
    pub jobs: usize,
    /// Fail on any diagnostic instead of reporting it (default false).
    pub strict: bool,
    /// Replace an existing output folder and redo every route, instead of resuming an
    /// interrupted run from `<out>.partial` (default false).
    pub force: bool,
    /// Input layout (default `pdd-raw`).
    pub source: SourceKind,
    /// Image storage mode (default `ref`).
    pub images: ImageMode,
    /// Thumbnail size in the `thumbnails` mode (default 64x32).
    pub thumb_width: u32,
    pub thumb_height: u32,
    /// Questionnaires from a survey CSV export instead of `profiles/*.json` (default none).
    pub profiles_csv: Option<PathBuf>,
    /// Convert only shard K of N (1-based): routes whose index in the sorted route list is
    /// K-1 modulo N; `pdd merge` combines the shards (default none).
    pub shard: Option<(usize, usize)>,
    /// Crash testing only: fail once this many routes are done, as an interrupted run would.
    #[serde(skip)]
    #[doc(hidden)]
    pub interrupt_after_routes: Option<usize>,
}

impl Default for ConvertParams {
    fn default() -> Self {
        Self {
            raw: "pdd-raw".into(),
            out: "pdd-dataset".into(),
            jobs: 0,
            strict: false,
            force: false,
            source: SourceKind::PddRaw,
            images: ImageMode::Ref,
            thumb_width: 64,
            thumb_height: 32,
            profiles_csv: None,
            shard: None,
            interrupt_after_routes: None,
        }
    }
}

impl ConvertParams {
    pub fn validate(&self) -> Result<(), String> {
        if self.out.as_os_str().is_empty() {
            return Err("out must not be empty".into());
        }
        if !(8..=1024).contains(&self.thumb_width) || !(8..=1024).contains(&self.thumb_height) {
            return Err("thumbnail size must be between 8 and 1024 pixels".into());
        }
        if let Some((k, n)) = self.shard {
            if n == 0 || k == 0 || k > n {
                return Err(format!("shard {k}/{n}: need 1 <= K <= N"));
            }
        }
        if self.raw == self.out {
            return Err("out must differ from the raw root".into());
        }
        Ok(())
    }
}
