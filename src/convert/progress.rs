//! Resuming an interrupted conversion. After a route's files are renamed into place, a
//! marker `.progress/<driver_id>/<route_id>.json` records the route's source fingerprint
//! and everything the final manifest needs from it. A rerun reuses every route whose
//! fingerprint is unchanged and whose files are all present; the markers are removed
//! before the manifest is written, so the result equals an uninterrupted run byte for byte.

use super::columns::RouteRow;
use super::diagnostics::Diagnostic;
use super::write::FileEntry;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// Folder of the markers inside the staging folder.
pub const PROGRESS_DIR: &str = ".progress";

/// What a converted route contributes to the dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RouteDone {
    pub fingerprint: String,
    pub row: Option<RouteRow>,
    pub files: Vec<FileEntry>,
    pub diagnostics: Vec<Diagnostic>,
    /// Frame, actor and signal rows.
    pub rows: [u64; 3],
}

pub fn marker_path(staging: &Path, driver_id: &str, route_id: &str) -> PathBuf {
    staging.join(PROGRESS_DIR).join(driver_id).join(format!("{route_id}.json"))
}

/// Fingerprint of a route's source and of the settings that shape its output: names, sizes
/// and modification times of route.json, `metric/metric_info.json` and every file in `anno/`
/// and `rgb/`.
pub fn fingerprint(route_dir: &Path, settings: &str) -> String {
    let mut h = Sha256::new();
    h.update(settings);
    let mut add = |p: &Path| {
        if let Ok(m) = std::fs::metadata(p) {
            let mtime = m.modified().ok().and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok()).map_or(0, |d| d.as_nanos());
            h.update(format!("{}\0{}\0{}\n", p.display(), m.len(), mtime));
        }
    };
    add(&route_dir.join("route.json"));
    add(&route_dir.join(crate::raw::metric::METRIC_FILE));
    for sub in ["anno", "rgb"] {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(route_dir.join(sub)).map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect()).unwrap_or_default();
        entries.sort();
        for e in entries {
            add(&e);
        }
    }
    crate::checksum::hex(&h.finalize())
}

/// A usable marker for the route: same fingerprint, and every file still there with its size.
pub fn load(staging: &Path, driver_id: &str, route_id: &str, fingerprint: &str) -> Option<RouteDone> {
    let bytes = std::fs::read(marker_path(staging, driver_id, route_id)).ok()?;
    let done: RouteDone = serde_json::from_slice(&bytes).ok()?;
    let intact = done.files.iter().all(|f| std::fs::metadata(staging.join(&f.path)).is_ok_and(|m| m.len() == f.bytes));
    (done.fingerprint == fingerprint && intact).then_some(done)
}

/// Records a finished route (written after its files are in place).
pub fn save(staging: &Path, driver_id: &str, route_id: &str, done: &RouteDone) -> std::io::Result<()> {
    let path = marker_path(staging, driver_id, route_id);
    std::fs::create_dir_all(path.parent().expect("marker has a parent"))?;
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, serde_json::to_vec(done).expect("marker serializes"))?;
    std::fs::rename(tmp, path)
}
