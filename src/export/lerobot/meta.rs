//! The metadata of a LeRobot export: `meta/info.json` ([`Info`]), `meta/tasks.parquet` (the
//! task strings as the pandas index, with `task_index`, as LeRobot reads it with pandas) and
//! `meta/episodes/chunk-000/file-000.parquet` (one row per episode: where its rows are, its
//! tasks, and pdd's driver, route, scenario, split and, with `--instructions`, the style of
//! its instruction).

use super::data::chunk_file;
use super::features::Feature;
use crate::export::io_err;
use arrow::array::{ArrayRef, Float64Array, Int64Array, ListBuilder, StringArray, StringBuilder};
use arrow::datatypes::{DataType, Field, Schema};
use arrow::record_batch::RecordBatch;
use parquet::arrow::ArrowWriter;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::Arc;

pub const TASKS_FILE: &str = "meta/tasks.parquet";
pub const INFO_FILE: &str = "meta/info.json";
pub const STATS_FILE: &str = "meta/stats.json";

/// `meta/info.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Info {
    pub codebase_version: String,
    pub robot_type: String,
    pub fps: u32,
    pub total_episodes: u64,
    pub total_frames: u64,
    pub total_tasks: u64,
    pub chunks_size: usize,
    pub data_files_size_in_mb: u64,
    pub video_files_size_in_mb: u64,
    pub data_path: String,
    pub video_path: Option<String>,
    /// Split name -> episode range `start:end`.
    pub splits: BTreeMap<String, String>,
    pub features: BTreeMap<String, Feature>,
}

/// One row of the episodes table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeRow {
    pub episode_index: i64,
    pub task: String,
    pub length: i64,
    pub data_chunk: i64,
    pub data_file: i64,
    pub from_index: i64,
    pub driver_id: String,
    pub route_id: String,
    pub scenario: Option<String>,
    pub split: String,
    /// The style and wording of its task's instruction (`--instructions`).
    pub style: Option<(crate::instructions::Style, crate::instructions::Directness)>,
    /// Where its frames are in the videos, when the camera is exported as videos.
    pub video: Option<super::video::Placed>,
}

fn write_parquet(path: &Path, batch: &RecordBatch) -> std::io::Result<()> {
    std::fs::create_dir_all(path.parent().expect("a meta folder"))?;
    let mut w = ArrowWriter::try_new(std::fs::File::create(path)?, batch.schema(), None).map_err(io_err)?;
    w.write(batch).map_err(io_err)?;
    w.close().map_err(io_err)?;
    Ok(())
}

/// `meta/tasks.parquet` of the tasks in `task_index` order.
pub fn write_tasks(root: &Path, tasks: &[String]) -> std::io::Result<()> {
    // pandas reads the column named in `index_columns` back as the frame's index.
    let pandas = serde_json::json!({
        "index_columns": ["task"],
        "column_indexes": [{"name": null, "field_name": null, "pandas_type": "unicode", "numpy_type": "object", "metadata": {"encoding": "UTF-8"}}],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64", "metadata": null},
            {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": null}
        ],
        "creator": {"library": "pdd", "version": env!("CARGO_PKG_VERSION")},
        "pandas_version": "2.2.3"
    });
    let schema = Schema::new(vec![Field::new("task_index", DataType::Int64, true), Field::new("task", DataType::Utf8, true)])
        .with_metadata(HashMap::from([("pandas".to_string(), pandas.to_string())]));
    let cols: Vec<ArrayRef> =
        vec![Arc::new(Int64Array::from_iter_values(0..tasks.len() as i64)), Arc::new(StringArray::from_iter_values(tasks.iter()))];
    write_parquet(&root.join(TASKS_FILE), &RecordBatch::try_new(Arc::new(schema), cols).map_err(io_err)?)
}

/// `meta/episodes/chunk-000/file-000.parquet`; with `styles`, each episode's instruction
/// style and directness too (null where it has none).
pub fn write_episodes(root: &Path, rows: &[EpisodeRow], styles: bool) -> std::io::Result<()> {
    let int = |f: fn(&EpisodeRow) -> i64| -> ArrayRef { Arc::new(Int64Array::from_iter_values(rows.iter().map(f))) };
    let text = |f: fn(&EpisodeRow) -> Option<&str>| -> ArrayRef { Arc::new(rows.iter().map(f).collect::<StringArray>()) };
    let mut tasks = ListBuilder::new(StringBuilder::new());
    for r in rows {
        tasks.append_value([Some(r.task.as_str())]);
    }
    let mut cols: Vec<(String, ArrayRef)> = vec![
        ("episode_index", int(|r| r.episode_index)),
        ("tasks", Arc::new(tasks.finish())),
        ("length", int(|r| r.length)),
        ("data/chunk_index", int(|r| r.data_chunk)),
        ("data/file_index", int(|r| r.data_file)),
        ("dataset_from_index", int(|r| r.from_index)),
        ("dataset_to_index", int(|r| r.from_index + r.length)),
        ("meta/episodes/chunk_index", int(|_| 0)),
        ("meta/episodes/file_index", int(|_| 0)),
        ("driver_id", text(|r| Some(&r.driver_id))),
        ("route_id", text(|r| Some(&r.route_id))),
        ("scenario", text(|r| r.scenario.as_deref())),
        ("split", text(|r| Some(&r.split))),
    ]
    .into_iter()
    .map(|(n, c)| (n.to_string(), c))
    .collect();
    if styles {
        cols.push(("style".into(), text(|r| r.style.map(|s| s.0.as_str()))));
        cols.push(("instruction_directness".into(), text(|r| r.style.map(|s| s.1.as_str()))));
    }
    if rows.first().is_some_and(|r| r.video.is_some()) {
        let key = super::features::IMAGE_KEY;
        let placed = |f: fn(&super::video::Placed) -> f64| -> ArrayRef {
            Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.video.as_ref().map_or(f64::NAN, f))))
        };
        cols.push((format!("videos/{key}/chunk_index"), int(|r| r.video.map_or(-1, |v| v.chunk as i64))));
        cols.push((format!("videos/{key}/file_index"), int(|r| r.video.map_or(-1, |v| v.file as i64))));
        cols.push((format!("videos/{key}/from_timestamp"), placed(|v| v.from_timestamp)));
        cols.push((format!("videos/{key}/to_timestamp"), placed(|v| v.to_timestamp)));
    }
    let schema = Schema::new(cols.iter().map(|(n, c)| Field::new(n, c.data_type().clone(), true)).collect::<Vec<_>>());
    let batch = RecordBatch::try_new(Arc::new(schema), cols.into_iter().map(|(_, c)| c).collect()).map_err(io_err)?;
    write_parquet(&root.join(chunk_file("meta/episodes", 0, 0)), &batch)
}
