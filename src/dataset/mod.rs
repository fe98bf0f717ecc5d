//! The converted dataset, the one home of its readers: [`Dataset::open`] checks the manifest
//! (format and schema version); [`tables`] scans the Hive-partitioned per-route tables
//! (`frames`, `actors`, `signals`, `images`), `routes.parquet` and `drivers.parquet`, and
//! reads one route's partition; [`images`] gives a route's thumbnails; and the stage
//! artifacts that other stages read have their type here, with the writer their stage uses
//! and the reader every other stage uses: the split ([`splits`]), artifact metadata and
//! leakage checks ([`artifact`]), route statistics ([`stats_tables`]), user embeddings
//! ([`embeddings`]), augmented actions ([`augmented`]) and driver clusters ([`clusters`]).
//! Every reader fails with one [`DatasetError`].
//!
//! Reading uses polars everywhere (lazy scans, or a whole small file); `pdd convert` stays the
//! only writer of the dataset's tables and owns their format (the manifest type, the
//! partition paths, the Parquet writer settings), which this module reads.

pub mod artifact;
pub mod augmented;
pub mod batches;
pub mod clusters;
pub mod columns;
pub mod embeddings;
pub mod error;
pub mod images;
pub mod ratings;
pub mod splits;
pub mod stats_tables;
pub mod tables;

pub use error::{DatasetError, PolarsContext};
pub use splits::Splits;

use crate::convert::{Manifest, DATASET_FORMAT, SCHEMA_VERSION};
use std::path::{Path, PathBuf};

/// Partition keys of the per-route tables.
pub const KEYS: [&str; 2] = ["driver_id", "route_id"];

/// The partition keys as polars expressions.
pub fn keys() -> [polars::prelude::Expr; 2] {
    [polars::prelude::col("driver_id"), polars::prelude::col("route_id")]
}

/// An opened dataset.
#[derive(Debug, Clone)]
pub struct Dataset {
    pub root: PathBuf,
    pub manifest: Manifest,
    /// The stage reading it, named in its errors.
    pub stage: &'static str,
    /// `--source-root`: where the source folder is now, when the user says.
    pub source_override: Option<PathBuf>,
}

impl Dataset {
    /// Opens the dataset at `root`: its manifest must parse, have the dataset format and a
    /// schema version this build reads, and count at least one frame.
    pub fn open(root: &Path) -> Result<Self, DatasetError> {
        let path = root.join("manifest.json");
        let bytes = std::fs::read(&path).map_err(|e| DatasetError::NotADataset {
            path: root.to_path_buf(),
            reason: if path.exists() {
                format!("cannot read manifest.json ({e})")
            } else {
                format!("it {}, expected a converted dataset (the output of `pdd convert`)", crate::files::what_it_is(root, "manifest.json"))
            },
        })?;
        let manifest: Manifest =
            serde_json::from_slice(&bytes).map_err(|e| DatasetError::NotADataset { path: path.clone(), reason: e.to_string() })?;
        if manifest.format != DATASET_FORMAT {
            return Err(DatasetError::NotADataset { path, reason: format!("format `{}`, expected `{DATASET_FORMAT}`", manifest.format) });
        }
        if manifest.schema_version > SCHEMA_VERSION {
            return Err(DatasetError::NotADataset {
                path,
                reason: format!("schema version {} is newer than this pdd reads ({SCHEMA_VERSION})", manifest.schema_version),
            });
        }
        if manifest.counts.frames == 0 {
            return Err(DatasetError::NotADataset { path, reason: "the dataset has no frames".into() });
        }
        Ok(Dataset { root: root.to_path_buf(), manifest, stage: "this stage", source_override: None })
    }

    /// Names the stage that opened the dataset (for its errors) and the source folder the
    /// user gave it (`--source-root`), which then wins over the recorded one.
    pub fn for_stage(mut self, stage: &'static str, source_root: Option<PathBuf>) -> Self {
        self.stage = stage;
        self.source_override = source_root;
        self
    }

    /// The folder the dataset was converted from (image paths are relative to it), found as
    /// [`crate::convert::source_root`] says; `why` says what the stage needs it for, for the
    /// error that names every folder tried when none is there. Only stages that read source
    /// files call this: the rest work on a dataset whose source is gone.
    pub fn source_root(&self, why: &str) -> Result<PathBuf, DatasetError> {
        crate::convert::source_root::resolve(&self.manifest, &self.root, self.source_override.as_deref()).map_err(|tried| {
            DatasetError::SourceNotFound {
                dataset: self.root.clone(),
                stage: self.stage.to_string(),
                why: why.to_string(),
                tried: tried.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "),
            }
        })
    }

    /// A synthetic PDD's ground truth (`synth_truth.json`): the dataset's own copy, or in a
    /// dataset converted before convert copied it, the source folder's when that is found.
    /// None on recorded data.
    pub fn synth_truth(&self) -> Option<PathBuf> {
        let own = self.root.join(crate::raw::SYNTH_TRUTH_FILE);
        if own.is_file() {
            return Some(own);
        }
        let source = crate::convert::source_root::resolve(&self.manifest, &self.root, self.source_override.as_deref()).ok()?;
        Some(source.join(crate::raw::SYNTH_TRUTH_FILE)).filter(|p| p.is_file())
    }

    /// The file of `table`'s partition of one route.
    pub fn partition_path(&self, table: &str, driver: &str, route: &str) -> PathBuf {
        self.root.join(crate::convert::partition(table, driver, route))
    }
}
