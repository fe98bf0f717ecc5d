//! The data files `data/chunk-CCC/file-FFF.parquet` of a LeRobot export: one row per frame,
//! one row group per episode (LeRobot reads an episode as a row group), the images as the
//! `datasets` library's image struct {bytes, path}. A file is closed at the end of an episode
//! once its bytes reach the limit; file numbers roll over into the next chunk after
//! [`CHUNKS_SIZE`] files.

use super::features::{Feature, AUGMENTED_KEY, EMBEDDING_KEY, GROUP_KEYS, IMAGE_KEY, SOURCE_FRAME_KEY, SOURCE_TIME_KEY};
use super::CHUNKS_SIZE;
use crate::export::features::GROUPS;
use crate::export::io_err;
use arrow::array::{ArrayRef, BinaryArray, FixedSizeListArray, Float32Array, Float64Array, Int64Array, StringArray, StructArray};
use arrow::datatypes::{DataType, Field, Fields, Schema};
use arrow::record_batch::RecordBatch;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The path of data (or episodes) file `file` of chunk `chunk` under `dir`.
pub fn chunk_file(dir: &str, chunk: usize, file: usize) -> String {
    format!("{dir}/chunk-{chunk:03}/file-{file:03}.parquet")
}

/// The (chunk, file) after `at`: the next file, in the next chunk after [`CHUNKS_SIZE`] files.
pub fn next_file(at: (usize, usize)) -> (usize, usize) {
    if at.1 + 1 == CHUNKS_SIZE {
        (at.0 + 1, 0)
    } else {
        (at.0, at.1 + 1)
    }
}

/// One episode's rows.
pub struct Episode<'a> {
    pub episode_index: i64,
    /// The global `index` of the episode's first frame.
    pub first_index: i64,
    pub task_index: i64,
    pub fps: u32,
    /// pdd's frame numbers and timestamps.
    pub frames: &'a [i64],
    pub timestamps_s: &'a [f64],
    /// Per feature group, row-major (frame, column).
    pub groups: &'a [Vec<f32>],
    /// Encoded images (JPEG or PNG), one per frame.
    pub images: &'a [Vec<u8>],
    pub embedding: Option<&'a [f32]>,
    /// Row-major (frame, 3).
    pub augmented: Option<&'a [f32]>,
}

fn fixed_list(values: Vec<f32>, n: usize) -> std::io::Result<ArrayRef> {
    let item = Arc::new(Field::new("item", DataType::Float32, true));
    Ok(Arc::new(FixedSizeListArray::try_new(item, n as i32, Arc::new(Float32Array::from(values)), None).map_err(io_err)?))
}

fn image_struct(images: &[Vec<u8>]) -> std::io::Result<ArrayRef> {
    let fields = Fields::from(vec![Field::new("bytes", DataType::Binary, true), Field::new("path", DataType::Utf8, true)]);
    let bytes: ArrayRef = Arc::new(BinaryArray::from_iter_values(images.iter()));
    let path: ArrayRef = Arc::new(StringArray::new_null(images.len()));
    Ok(Arc::new(StructArray::try_new(fields, vec![bytes, path], None).map_err(io_err)?))
}

/// Rows of an episode handed to the Parquet writer at a time (the row group is the episode):
/// memory holds one such slice of images beside the encoded row group.
const BATCH_ROWS: usize = 128;

/// Rows `rows` of the episode as a record batch, columns in the order of `features`
/// (info.json's keys).
pub fn batch(
    e: &Episode<'_>,
    rows: std::ops::Range<usize>,
    features: &BTreeMap<String, Feature>,
    metadata: &HashMap<String, String>,
) -> std::io::Result<RecordBatch> {
    let ints = |f: &dyn Fn(usize) -> i64| -> ArrayRef { Arc::new(Int64Array::from_iter_values(rows.clone().map(f))) };
    let group = |v: &[f32], dim: usize| fixed_list(v[rows.start * dim..rows.end * dim].to_vec(), dim);
    let mut fields = Vec::new();
    let mut cols: Vec<ArrayRef> = Vec::new();
    for (key, _) in super::features::in_data_files(features) {
        let col: ArrayRef = match key.as_str() {
            IMAGE_KEY => image_struct(&e.images[rows.clone()])?,
            EMBEDDING_KEY => {
                let z = e.embedding.ok_or_else(|| io_err("no user embedding for an episode"))?;
                fixed_list(rows.clone().flat_map(|_| z.iter().copied()).collect(), z.len())?
            }
            AUGMENTED_KEY => group(e.augmented.ok_or_else(|| io_err("no augmented actions for an episode"))?, 3)?,
            SOURCE_FRAME_KEY => Arc::new(Int64Array::from(e.frames[rows.clone()].to_vec())),
            SOURCE_TIME_KEY => Arc::new(Float64Array::from(e.timestamps_s[rows.clone()].to_vec())),
            "timestamp" => Arc::new(Float32Array::from_iter_values(rows.clone().map(|i| (i as f64 / e.fps as f64) as f32))),
            "frame_index" => ints(&|i| i as i64),
            "episode_index" => ints(&|_| e.episode_index),
            "index" => ints(&|i| e.first_index + i as i64),
            "task_index" => ints(&|_| e.task_index),
            k => match GROUP_KEYS.iter().position(|g| *g == k) {
                Some(g) => group(&e.groups[g], GROUPS[g].columns.len())?,
                None => return Err(io_err(format!("no column for feature {k}"))),
            },
        };
        fields.push(Field::new(key, col.data_type().clone(), true));
        cols.push(col);
    }
    RecordBatch::try_new(Arc::new(Schema::new(fields).with_metadata(metadata.clone())), cols).map_err(io_err)
}

/// A written data file.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DataFile {
    pub file: String,
    pub episodes: u64,
    pub frames: u64,
    pub bytes: u64,
}

/// Writes episodes into data files of bounded size.
pub struct DataWriter {
    root: PathBuf,
    limit: u64,
    open: Option<ArrowWriter<std::fs::File>>,
    /// (chunk, file) of the open file, or of the next one.
    at: (usize, usize),
    files: Vec<DataFile>,
}

impl DataWriter {
    pub fn new(root: &Path, limit_bytes: u64) -> Self {
        DataWriter { root: root.to_path_buf(), limit: limit_bytes, open: None, at: (0, 0), files: Vec::new() }
    }

    /// Appends an episode as one row group: the (chunk, file) it went to.
    pub fn write(
        &mut self,
        e: &Episode<'_>,
        features: &BTreeMap<String, Feature>,
        metadata: &HashMap<String, String>,
    ) -> std::io::Result<(usize, usize)> {
        let n = e.frames.len();
        let first = batch(e, 0..n.min(BATCH_ROWS), features, metadata)?;
        if self.open.is_none() {
            let file = chunk_file("data", self.at.0, self.at.1);
            let path = self.root.join(&file);
            std::fs::create_dir_all(path.parent().expect("a chunk folder"))?;
            let props = WriterProperties::builder().set_compression(Compression::SNAPPY).set_max_row_group_row_count(None).build();
            self.open = Some(ArrowWriter::try_new(std::fs::File::create(&path)?, first.schema(), Some(props)).map_err(io_err)?);
            self.files.push(DataFile { file, episodes: 0, frames: 0, bytes: 0 });
        }
        let w = self.open.as_mut().expect("an open file");
        w.write(&first).map_err(io_err)?;
        drop(first);
        for start in (BATCH_ROWS..n).step_by(BATCH_ROWS) {
            w.write(&batch(e, start..n.min(start + BATCH_ROWS), features, metadata)?).map_err(io_err)?;
        }
        w.flush().map_err(io_err)?;
        let at = self.at;
        let f = self.files.last_mut().expect("the open file's entry");
        f.episodes += 1;
        f.frames += n as u64;
        if w.bytes_written() as u64 >= self.limit {
            self.close()?;
        }
        Ok(at)
    }

    fn close(&mut self) -> std::io::Result<()> {
        if let Some(w) = self.open.take() {
            w.close().map_err(io_err)?;
            let f = self.files.last_mut().expect("the closed file's entry");
            f.bytes = std::fs::metadata(self.root.join(&f.file))?.len();
            self.at = next_file(self.at);
        }
        Ok(())
    }

    pub fn finish(mut self) -> std::io::Result<Vec<DataFile>> {
        self.close()?;
        Ok(self.files)
    }
}
