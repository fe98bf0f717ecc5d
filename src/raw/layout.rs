//! Paths of the raw directory layout:
//! `profiles/<driver_id>.json`, `routes/<driver_id>/<route_id>/{route.json,rgb/NNNN.jpg,anno/NNNN.json[.gz]}`,
//! and on a synthetic PDD its ground truth, [`SYNTH_TRUTH_FILE`].

use std::path::{Path, PathBuf};

/// The ground-truth file `pdd synth` writes beside `profiles/` and `routes/` (its settings
/// and each driver's latent style); `pdd convert` copies it into the dataset.
pub const SYNTH_TRUTH_FILE: &str = "synth_truth.json";

/// A raw PDD root directory.
#[derive(Debug, Clone)]
pub struct RawLayout {
    pub root: PathBuf,
}

impl RawLayout {
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }
    pub fn profiles_dir(&self) -> PathBuf {
        self.root.join("profiles")
    }
    pub fn profile(&self, driver_id: &str) -> PathBuf {
        self.profiles_dir().join(format!("{driver_id}.json"))
    }
    pub fn routes_dir(&self) -> PathBuf {
        self.root.join("routes")
    }
    pub fn route_dir(&self, driver_id: &str, route_id: &str) -> PathBuf {
        self.routes_dir().join(driver_id).join(route_id)
    }
    pub fn route_json(route_dir: &Path) -> PathBuf {
        route_dir.join("route.json")
    }
    /// Frame file stem: 4-digit zero padded, as CARLA data tools write.
    pub fn frame_stem(frame: usize) -> String {
        format!("{frame:04}")
    }
    pub fn rgb(route_dir: &Path, frame: usize) -> PathBuf {
        route_dir.join("rgb").join(format!("{}.jpg", Self::frame_stem(frame)))
    }
    pub fn anno(route_dir: &Path, frame: usize, gzip: bool) -> PathBuf {
        let ext = if gzip { "json.gz" } else { "json" };
        route_dir.join("anno").join(format!("{}.{ext}", Self::frame_stem(frame)))
    }
}
