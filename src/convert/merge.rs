//! `pdd merge`: combines the outputs of `pdd convert --shard K/N` (one folder per shard,
//! possibly from different machines) into one dataset equal to a single run: partition
//! files are copied, `routes.parquet` and the diagnostics are rebuilt in route order, and
//! the driver table, which every shard computes alike, is checked to agree.

use super::write::{self, FileEntry};
use super::{finish_dataset, ConvertError, Counts, Diagnostic, Manifest};
use crate::staging::{Resume, Staging};
use arrow::record_batch::RecordBatch;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// What a merge produced.
#[derive(Debug, Clone, Serialize)]
pub struct MergeReport {
    pub out: PathBuf,
    pub shards: usize,
    pub counts: Counts,
}

fn bad(msg: String) -> ConvertError {
    ConvertError::Merge(msg)
}

fn read_batch(path: &Path) -> Result<RecordBatch, ConvertError> {
    let file = std::fs::File::open(path).map_err(ConvertError::io(path))?;
    let err = |cause| ConvertError::Parquet { path: path.to_path_buf(), cause };
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(err)?;
    let schema = builder.schema().clone();
    let batches = builder.build().map_err(err)?.collect::<Result<Vec<_>, _>>().map_err(|cause| ConvertError::Arrow { table: "routes", cause })?;
    arrow::compute::concat_batches(&schema, &batches).map_err(|cause| ConvertError::Arrow { table: "routes", cause })
}

/// Merges shard datasets into `out`.
pub fn run(shards: &[PathBuf], out: &Path, force: bool) -> Result<MergeReport, ConvertError> {
    crate::staging::refuse_existing(out, force)?;
    let mut manifests = Vec::new();
    for dir in shards {
        let path = crate::files::expect_file(dir, "manifest.json", "a shard dataset written by `pdd convert --shard K/N`")?;
        let bytes = std::fs::read(&path).map_err(ConvertError::io(&path))?;
        let m: Manifest = serde_json::from_slice(&bytes).map_err(|e| bad(format!("{}: {e}", path.display())))?;
        let shard = m.shard.ok_or_else(|| bad(format!("{} is not a shard (converted without --shard)", dir.display())))?;
        manifests.push((dir.clone(), m, shard));
    }
    manifests.sort_by_key(|(_, _, s)| s.index);
    let n = manifests.first().map(|(_, _, s)| s.count).ok_or_else(|| bad("no shards given".into()))?;
    let indices: Vec<usize> = manifests.iter().map(|(_, _, s)| s.index).collect();
    if manifests.iter().any(|(_, _, s)| s.count != n) || indices != (1..=n).collect::<Vec<_>>() {
        return Err(bad(format!("need shards 1..{n} of {n} exactly once, got {indices:?}")));
    }
    let first = &manifests[0].1;
    for (dir, m, _) in &manifests {
        if (m.schema_version, &m.source_root, m.image_mode) != (first.schema_version, &first.source_root, first.image_mode) {
            return Err(bad(format!("{} was converted from another source or with other settings", dir.display())));
        }
    }
    let drivers_entry = |m: &Manifest| m.files.iter().find(|f| f.path == "drivers.parquet").cloned();
    let drivers = drivers_entry(first).ok_or_else(|| bad("shard 1 lacks drivers.parquet".into()))?;
    if manifests.iter().any(|(_, m, _)| drivers_entry(m).map(|f| f.sha256) != Some(drivers.sha256.clone())) {
        return Err(bad("the shards disagree on drivers.parquet (different questionnaires?)".into()));
    }

    // Shards converted by different builds of pdd may hold different columns: refused, named.
    let columns = |dir: &Path| -> Result<Vec<String>, ConvertError> {
        Ok(read_batch(&dir.join("routes.parquet"))?.schema().fields().iter().map(|f| f.name().clone()).collect())
    };
    let reference = columns(&manifests[0].0)?;
    for (dir, _, _) in &manifests[1..] {
        let these = columns(dir)?;
        if these != reference {
            let only = |a: &[String], b: &[String]| a.iter().filter(|c| !b.contains(c)).cloned().collect::<Vec<_>>().join(", ");
            return Err(bad(format!(
                "{}'s routes.parquet has other columns than shard 1's (only here: [{}]; only in shard 1: [{}]): \
                 converted by another build of pdd; convert every shard with one",
                dir.display(),
                only(&these, &reference),
                only(&reference, &these)
            )));
        }
    }
    let staging = Staging::start(out, force, Resume::No)?;
    let tmp = staging.tmp.clone();
    let mut files: Vec<FileEntry> = Vec::new();
    let mut counts = Counts { drivers: first.counts.drivers, ..Counts::default() };
    let mut routes = Vec::new();
    let mut diags: Vec<Diagnostic> = Vec::new();
    for (dir, m, _) in &manifests {
        for f in m.files.iter().filter(|f| f.path.contains("/driver_id=")) {
            let dest = tmp.join(&f.path);
            std::fs::create_dir_all(dest.parent().expect("partition file has a folder")).map_err(ConvertError::io(&dest))?;
            std::fs::copy(dir.join(&f.path), &dest).map_err(ConvertError::io(dir.join(&f.path)))?;
            files.push(f.clone());
        }
        routes.push(read_batch(&dir.join("routes.parquet"))?);
        let text = std::fs::read_to_string(dir.join("diagnostics.jsonl")).map_err(ConvertError::io(dir.join("diagnostics.jsonl")))?;
        for line in text.lines().filter(|l| !l.trim().is_empty()) {
            diags.push(serde_json::from_str(line).map_err(|e| bad(format!("{}: {e}", dir.join("diagnostics.jsonl").display())))?);
        }
        counts.routes += m.counts.routes;
        counts.frames += m.counts.frames;
        counts.actors += m.counts.actors;
        counts.signals += m.counts.signals;
        counts.rejected_routes += m.counts.rejected_routes;
    }
    std::fs::copy(manifests[0].0.join("drivers.parquet"), tmp.join("drivers.parquet")).map_err(ConvertError::io(&tmp))?;
    files.push(drivers);
    if let Some(truth) = first.files.iter().find(|f| f.path == crate::raw::SYNTH_TRUTH_FILE) {
        let from = manifests[0].0.join(&truth.path);
        std::fs::copy(&from, tmp.join(&truth.path)).map_err(ConvertError::io(&from))?;
        files.push(truth.clone());
    }

    // routes.parquet in route order, as a single run writes it.
    let schema = routes[0].schema();
    let all = arrow::compute::concat_batches(&schema, &routes).map_err(|cause| ConvertError::Arrow { table: "routes", cause })?;
    let sort_cols: Vec<arrow::compute::SortColumn> = ["driver_id", "route_id"]
        .iter()
        .map(|c| arrow::compute::SortColumn { values: all.column_by_name(c).expect("routes has driver_id and route_id").clone(), options: None })
        .collect();
    let order = arrow::compute::lexsort_to_indices(&sort_cols, None).map_err(|cause| ConvertError::Arrow { table: "routes", cause })?;
    let sorted = arrow::compute::take_record_batch(&all, &order).map_err(|cause| ConvertError::Arrow { table: "routes", cause })?;
    files.push(write::write_parquet(&tmp, "routes.parquet", &sorted)?);

    // Every shard reports the driver-level diagnostics; keep one of each.
    diags.sort();
    diags.dedup();
    counts.tally(&diags);
    // The source as seen from the merged dataset's folder (each shard recorded its own).
    let (source_root, source_root_relative) = super::source_root::record(Path::new(&first.source_root), out, None);
    let head = Manifest { counts: counts.clone(), files: Vec::new(), shard: None, source_root, source_root_relative, ..first.clone() };
    finish_dataset(&tmp, &diags, files, head)?;
    staging.finish()?;
    Ok(MergeReport { out: out.to_path_buf(), shards: manifests.len(), counts })
}
