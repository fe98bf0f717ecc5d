//! Resuming an interrupted conversion. After a route's files are renamed into place, a
//! marker `.progress/<driver_id>/<route_id>.json` records the route's source fingerprint
//! and everything the final manifest needs from it. A rerun reuses every route whose
//! fingerprint is unchanged and whose files are all present; the markers are removed
//! before the manifest is written, so the result equals an uninterrupted run byte for byte.

use super::columns::RouteRow;
use super::diagnostics::Diagnostic;
use super::source_file::{self, SourceFiles, Stamp};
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
    let names = |sub: &str| source_file::list_with_links(&route_dir.join(sub)).unwrap_or_default().into_iter().map(|(name, _)| name).collect();
    let files = SourceFiles { anno: names("anno"), rgb: names("rgb"), ..SourceFiles::default() };
    fingerprint_of(route_dir, settings, &files)
}

/// The same fingerprint as [`fingerprint`], from what a reader already knows of the folder:
/// only the files it did not open are stat-ed.
pub fn fingerprint_of(route_dir: &Path, settings: &str, files: &SourceFiles) -> String {
    use std::fmt::Write as _;
    let mut h = Sha256::new();
    h.update(settings);
    let mut line = String::new();
    let mut add = |path: &Path, known: Option<Stamp>| {
        if let Some(s) = known.or_else(|| source_file::stat(path)) {
            line.clear();
            let _ = write!(line, "{}\0{}\0{}\n", path.display(), s.len, s.mtime_ns);
            h.update(&line);
        }
    };
    add(&route_dir.join("route.json"), files.route_json);
    add(&route_dir.join(crate::raw::metric::METRIC_FILE), None);
    for (sub, names, stamps) in [("anno", &files.anno, &files.anno_stamps), ("rgb", &files.rgb, &files.rgb_stamps)] {
        let mut path = route_dir.join(sub);
        for (i, name) in names.iter().enumerate() {
            path.push(name);
            add(&path, stamps.get(i).copied().flatten());
            path.pop();
        }
    }
    crate::checksum::hex(&h.finalize())
}

/// A usable marker for the route: same fingerprint, and every file still there with its size.
/// The source is fingerprinted (`fingerprint`) only when a marker exists.
pub fn load(staging: &Path, driver_id: &str, route_id: &str, fingerprint: impl FnOnce() -> String) -> Option<RouteDone> {
    let bytes = std::fs::read(marker_path(staging, driver_id, route_id)).ok()?;
    let done: RouteDone = serde_json::from_slice(&bytes).ok()?;
    let intact = done.files.iter().all(|f| std::fs::metadata(staging.join(&f.path)).is_ok_and(|m| m.len() == f.bytes));
    (intact && done.fingerprint == fingerprint()).then_some(done)
}

/// Records a finished route (written after its files are in place).
pub fn save(staging: &Path, driver_id: &str, route_id: &str, done: &RouteDone) -> std::io::Result<()> {
    let path = marker_path(staging, driver_id, route_id);
    std::fs::create_dir_all(path.parent().expect("marker has a parent"))?;
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, serde_json::to_vec(done).expect("marker serializes"))?;
    std::fs::rename(tmp, path)
}
