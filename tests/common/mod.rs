//! Helpers shared by the integration tests.

#![allow(dead_code)]

use arrow::array::{Array, BooleanArray, Float64Array, Int64Array, StringArray, StringViewArray};
use arrow::record_batch::RecordBatch;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use pdd::synth::{self, SynthConfig, SynthParams};
use std::path::{Path, PathBuf};

pub mod pdm_lite;
pub mod release;

/// Every file below `root` with its bytes, sorted by relative path.
pub fn tree_bytes(root: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.strip_prefix(root).unwrap().display().to_string(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// A whole Parquet file as one record batch.
pub fn read_parquet(path: &Path) -> RecordBatch {
    let f = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let builder = ParquetRecordBatchReaderBuilder::try_new(f).unwrap();
    let schema = builder.schema().clone();
    let batches: Vec<RecordBatch> = builder.build().unwrap().map(|b| b.unwrap()).collect();
    arrow::compute::concat_batches(&schema, &batches).unwrap()
}

pub fn f64s(b: &RecordBatch, name: &str) -> Vec<Option<f64>> {
    let a = b.column_by_name(name).unwrap_or_else(|| panic!("no column {name}")).as_any().downcast_ref::<Float64Array>().unwrap();
    (0..a.len()).map(|i| a.is_valid(i).then(|| a.value(i))).collect()
}

pub fn i64s(b: &RecordBatch, name: &str) -> Vec<Option<i64>> {
    let a = b.column_by_name(name).unwrap_or_else(|| panic!("no column {name}")).as_any().downcast_ref::<Int64Array>().unwrap();
    (0..a.len()).map(|i| a.is_valid(i).then(|| a.value(i))).collect()
}

/// A string column, whether written as Utf8 (pdd convert) or Utf8View (polars).
pub fn strs(b: &RecordBatch, name: &str) -> Vec<Option<String>> {
    let col = b.column_by_name(name).unwrap_or_else(|| panic!("no column {name}"));
    if let Some(a) = col.as_any().downcast_ref::<StringArray>() {
        return (0..a.len()).map(|i| a.is_valid(i).then(|| a.value(i).to_string())).collect();
    }
    let a = col.as_any().downcast_ref::<StringViewArray>().unwrap_or_else(|| panic!("{name} is not a string column"));
    (0..a.len()).map(|i| a.is_valid(i).then(|| a.value(i).to_string())).collect()
}

pub fn bools(b: &RecordBatch, name: &str) -> Vec<bool> {
    let a = b.column_by_name(name).unwrap().as_any().downcast_ref::<BooleanArray>().unwrap();
    (0..a.len()).map(|i| a.value(i)).collect()
}

pub fn hidden() -> indicatif::ProgressBar {
    indicatif::ProgressBar::hidden()
}

/// A small synthetic raw PDD (32x16 images, 30 % route length) under `dir/raw`.
pub fn make_raw(dir: &Path, drivers: usize) -> PathBuf {
    let raw = dir.join("raw");
    let config = SynthConfig { drivers, seed: 21, image_width: 32, image_height: 16, duration_scale: 0.3, ..SynthConfig::default() };
    let p = SynthParams { out: raw.clone(), config, ..SynthParams::default() };
    synth::run(&p, &hidden()).unwrap();
    raw
}

/// A small pipeline config under `run_dir`: 4 drivers, short routes, tiny images, 1 OOD
/// driver, k = 2, small encoders trained for 2 epochs, a small policy (dmw and no-profile,
/// 1 BC epoch, 20 GRPO steps), tiny study clips.
pub fn tiny_pipeline_config(run_dir: &Path) -> pdd::pipeline::PipelineConfig {
    let mut c = pdd::pipeline::PipelineConfig { run_dir: run_dir.to_path_buf(), ..Default::default() };
    c.synth.config.drivers = 4;
    c.synth.config.duration_scale = 0.2;
    c.synth.config.image_width = 32;
    c.synth.config.image_height = 16;
    c.split.ood = 1;
    c.cluster.k = Some(2);
    let m = &mut c.encoders.model;
    (m.text.d_model, m.text.layers, m.text.heads, m.text.ff) = (16, 1, 2, 32);
    (m.route.d_model, m.route.layers, m.route.heads, m.route.ff, m.route.window, m.route.stride) = (16, 1, 2, 32, 4, 2);
    (m.embedding_dim, m.train.epochs, m.train.warmup_steps) = (16, 2, 5);
    let p = &mut c.policy.model;
    p.variants = vec![pdd::policy::Variant::Dmw, pdd::policy::Variant::NoProfile];
    (p.hidden, p.bc.epochs, p.grpo.steps, p.grpo.eval_every, p.grpo.batch_states) = (16, 1, 20, 10, 32);
    c.study.config.clip = pdd::study::ClipConfig {
        fps: 2,
        max_seconds: 5.0,
        width_px: 64,
        view_height_px: 64,
        strip_height_px: 40,
        px_per_m: 2.0,
        speedup: 0,
        camera: true,
    };
    c
}

/// The frames of `driver`/`route` of a raw PDD as a metric log's steps (the keys DMW's logger
/// writes: no controls, expert or target points), and the frames' annotations.
pub fn metric_steps(raw: &Path, driver: &str, route: &str) -> (serde_json::Map<String, serde_json::Value>, Vec<serde_json::Value>) {
    let dir = raw.join("routes").join(driver).join(route).join("anno");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    let js: Vec<serde_json::Value> = files.iter().map(|p| serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()).collect();
    let keep = [
        "location",
        "rotation",
        "velocity",
        "acceleration",
        "angular_velocity",
        "forward_vector",
        "right_vector",
        "speed",
        "lane_info",
        "lane_change_count",
        "distance_to_front_vehicle",
        "front_vehicle_info",
        "other_vehicles",
    ];
    let steps = js
        .iter()
        .enumerate()
        .map(|(i, j)| (i.to_string(), serde_json::Value::Object(keep.iter().map(|k| (k.to_string(), j[*k].clone())).collect())))
        .collect();
    (steps, js)
}
