//! `pdd validate`: on a raw root, every check `convert` makes, without writing; on a
//! converted dataset, the manifest's checksums and row counts, the key columns of the frames
//! table, frame continuity, timing on each route's frame rate within tolerance, and that
//! every referenced image exists.

use super::diagnostics::{Action, Diagnostic};
use super::{read, write, ConvertError, Manifest, DATASET_FORMAT};
use arrow::array::{Array, Float64Array, Int64Array, StringArray};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;

/// What was checked and what was found.
#[derive(Debug, Clone, Serialize)]
pub struct ValidateReport {
    /// `raw` or `dataset`.
    pub kind: &'static str,
    pub routes: usize,
    pub frames: u64,
    pub files_checked: usize,
    pub diagnostics: Vec<Diagnostic>,
}

/// Validates a raw root or a converted dataset, whichever `dir` is; a dataset's images are
/// looked for in its source folder (`source_root` where given, see [`super::source_root`]).
pub fn run(dir: &Path, source_root: Option<&Path>) -> Result<ValidateReport, ConvertError> {
    if dir.join("manifest.json").is_file() {
        validate_dataset(dir, source_root)
    } else if dir.join("routes").is_dir() {
        validate_raw(dir)
    } else {
        Err(super::wrong_kind(dir, "routes/ folder or manifest.json", "a raw PDD root or a converted dataset"))
    }
}

fn validate_raw(root: &Path) -> Result<ValidateReport, ConvertError> {
    let mut diags = Vec::new();
    let routes = read::discover(root, &mut diags).map_err(ConvertError::io(root.join("routes")))?;
    let per_route: Vec<(u64, Vec<Diagnostic>)> = routes
        .par_iter()
        .map(|src| {
            let data = read::read_route(
                root,
                &src.driver_id,
                &src.route_id,
                read::ImageOptions { mode: super::ImageMode::Ref, thumb_width: 64, thumb_height: 32 },
            );
            (data.frames.len() as u64, data.diagnostics)
        })
        .collect();
    let mut frames = 0;
    for (n, d) in per_route {
        frames += n;
        diags.extend(d);
    }
    let q = crate::questionnaire::Questionnaire::builtin();
    let super::drivers::Profiles { by_driver: profiles, shown: folder } = super::drivers::read_profiles(root, None, &q, &mut diags);
    let with_logs: std::collections::BTreeSet<&String> = routes.iter().map(|r| &r.driver_id).collect();
    for d in &with_logs {
        if !profiles.contains_key(*d) {
            diags.push(Diagnostic::new(format!("{folder}/{d}.json"), None, None, "driver has logs but no questionnaire", Action::DriverIncomplete));
        }
    }
    for d in profiles.keys().filter(|d| !with_logs.contains(d)) {
        diags.push(Diagnostic::new(format!("{folder}/{d}.json"), None, None, "questionnaire without logs", Action::DriverIncomplete));
    }
    diags.sort();
    Ok(ValidateReport { kind: "raw", routes: routes.len(), frames, files_checked: frames as usize, diagnostics: diags })
}

fn column<'a, T: 'static>(batch: &'a arrow::record_batch::RecordBatch, name: &str) -> Option<&'a T> {
    batch.column_by_name(name).and_then(|c| c.as_any().downcast_ref::<T>())
}

fn validate_dataset(dir: &Path, given_source: Option<&Path>) -> Result<ValidateReport, ConvertError> {
    let bytes = std::fs::read(dir.join("manifest.json")).map_err(ConvertError::io(dir.join("manifest.json")))?;
    let mut diags = Vec::new();
    let manifest: Manifest = match serde_json::from_slice(&bytes) {
        Ok(m) => m,
        Err(e) => {
            diags.push(Diagnostic::new("manifest.json", None, None, e.to_string(), Action::Kept));
            return Ok(ValidateReport { kind: "dataset", routes: 0, frames: 0, files_checked: 0, diagnostics: diags });
        }
    };
    if manifest.format != DATASET_FORMAT {
        diags.push(Diagnostic::new("manifest.json", None, Some("format"), format!("unknown format `{}`", manifest.format), Action::Kept));
    }
    // The source images are checked where the dataset refers to them (`--images ref`), and
    // where a dataset that holds its own images still finds its source.
    let raw_root = match super::source_root::resolve(&manifest, dir, given_source) {
        Ok(root) => Some(root),
        Err(tried) => {
            if manifest.image_mode == super::ImageMode::Ref {
                let tried: Vec<String> = tried.iter().map(ToString::to_string).collect();
                let reason = format!("the source folder is not found (tried {}); image paths not checked: pass --source-root", tried.join("; "));
                diags.push(Diagnostic::new("manifest.json", None, Some("source_root"), reason, Action::Kept));
            }
            None
        }
    };
    let route_fps = route_frame_rates(dir);
    let results: Vec<(u64, Vec<Diagnostic>)> = manifest.files.par_iter().map(|f| check_file(dir, f, raw_root.as_deref(), &route_fps)).collect();
    let mut frames = 0;
    for (n, d) in results {
        frames += n;
        diags.extend(d);
    }
    if frames != manifest.counts.frames {
        diags.push(Diagnostic::new(
            "manifest.json",
            None,
            Some("counts.frames"),
            format!("{frames} frame rows, the manifest says {}", manifest.counts.frames),
            Action::Kept,
        ));
    }
    diags.sort();
    let routes = manifest.files.iter().filter(|f| f.path.starts_with("frames/")).count();
    Ok(ValidateReport { kind: "dataset", routes, frames, files_checked: manifest.files.len(), diagnostics: diags })
}

/// Each route's frame rate from routes.parquet, by its frames partition (none where it
/// cannot be read: 5 Hz is assumed then).
fn route_frame_rates(dir: &Path) -> std::collections::BTreeMap<String, f64> {
    let mut route_fps = std::collections::BTreeMap::new();
    if let Ok(file) = std::fs::File::open(dir.join("routes.parquet")) {
        for b in ParquetRecordBatchReaderBuilder::try_new(file).and_then(|b| b.build()).into_iter().flatten().flatten() {
            if let (Some(d), Some(r), Some(f)) =
                (column::<StringArray>(&b, "driver_id"), column::<StringArray>(&b, "route_id"), column::<Float64Array>(&b, "fps"))
            {
                for i in 0..b.num_rows() {
                    route_fps.insert(super::partition("frames", d.value(i), r.value(i)), f.value(i));
                }
            }
        }
    }
    route_fps
}

/// One file of the manifest: present, its checksum, and for a Parquet table its schema and
/// row count, and for a frames partition its frames ([`check_frames`]): (frame rows, findings).
fn check_file(
    dir: &Path,
    f: &write::FileEntry,
    raw_root: Option<&Path>,
    route_fps: &std::collections::BTreeMap<String, f64>,
) -> (u64, Vec<Diagnostic>) {
    let mut out = Vec::new();
    let note = |reason: String| Diagnostic::new(&f.path, None, None, reason, Action::Kept);
    let Ok(data) = std::fs::read(dir.join(&f.path)) else {
        out.push(note("listed in the manifest but missing".into()));
        return (0, out);
    };
    if write::sha256_hex(&data) != f.sha256 {
        out.push(note("sha256 does not match the manifest".into()));
    }
    if !f.path.ends_with(".parquet") {
        return (0, out);
    }
    let batches =
        ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::from(data)).and_then(|b| b.build()).map(|r| r.collect::<Result<Vec<_>, _>>());
    let batches = match batches {
        Ok(Ok(b)) => b,
        Ok(Err(e)) => {
            out.push(note(e.to_string()));
            return (0, out);
        }
        Err(e) => {
            out.push(note(e.to_string()));
            return (0, out);
        }
    };
    let table = f.path.split('/').next().unwrap_or_default();
    if let (Some(want), Some(b)) = (super::columns::table_schema(table), batches.first()) {
        let fields = |s: &arrow::datatypes::Schema| s.fields().iter().map(|x| (x.name().clone(), x.data_type().clone())).collect::<Vec<_>>();
        if fields(&b.schema()) != fields(&want) {
            out.push(note(format!("columns differ from the {table} schema (version {})", super::SCHEMA_VERSION)));
        }
    }
    let rows: u64 = batches.iter().map(|b| b.num_rows() as u64).sum();
    if rows != f.rows {
        out.push(note(format!("{rows} rows, the manifest says {}", f.rows)));
    }
    if !f.path.starts_with("frames/") {
        return (0, out);
    }
    let fps = route_fps.get(&f.path).copied().filter(|f| *f > 0.0).unwrap_or(5.0);
    check_frames(&f.path, &batches, fps, raw_root, &mut out);
    (rows, out)
}

/// The frames of one route partition: numbers increasing without gaps, timestamps on the
/// frame-rate grid, every referenced image present.
fn check_frames(path: &str, batches: &[arrow::record_batch::RecordBatch], fps: f64, raw_root: Option<&Path>, out: &mut Vec<Diagnostic>) {
    let mut prev: Option<(i64, f64)> = None;
    for b in batches {
        let (Some(frame), Some(ts), Some(img)) =
            (column::<Int64Array>(b, "frame"), column::<Float64Array>(b, "timestamp_s"), column::<StringArray>(b, "image_path"))
        else {
            out.push(Diagnostic::new(path, None, None, "frames table lacks frame, timestamp_s or image_path", Action::Kept));
            break;
        };
        for i in 0..b.num_rows() {
            let (n, t) = (frame.value(i), ts.value(i));
            if let Some((pn, pt)) = prev {
                if n <= pn {
                    out.push(Diagnostic::new(path, Some(n), Some("frame"), format!("frame {n} follows {pn}"), Action::Kept));
                } else if n > pn + 1 {
                    out.push(Diagnostic::new(path, Some(n), Some("frame"), format!("gap after frame {pn}"), Action::Kept));
                }
                let expected = pt + (n - pn) as f64 / fps;
                if (t - expected).abs() > read::TIMING_TOLERANCE_S {
                    let reason = format!("{t} s is off the {fps} Hz grid (expected {expected:.3})");
                    out.push(Diagnostic::new(path, Some(n), Some("timestamp_s"), reason, Action::Kept));
                }
            }
            if img.is_valid(i) && raw_root.is_some_and(|root| !root.join(img.value(i)).is_file()) {
                out.push(Diagnostic::new(path, Some(n), Some("image_path"), format!("image {} does not exist", img.value(i)), Action::Kept));
            }
            prev = Some((n, t));
        }
    }
}
