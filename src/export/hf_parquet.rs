//! Hugging Face datasets style Parquet shards `data/{split}-00000-of-000NN.parquet`: one
//! row per sample; feature groups as flat float32 lists (shape in index.json), images as a
//! list of JPEG bytes or one packed uint8 thumbnail block. Rows are written in row groups
//! of at most 64 samples, and a shard is closed once its bytes reach the limit (so a shard
//! can exceed it by at most one row group).

use super::features::GROUPS;
use super::sample::{Images, Sample};
use super::{io_err, ShardEntry};
use arrow::array::{ArrayRef, BinaryBuilder, Float32Builder, Float64Builder, Int64Builder, ListBuilder, StringBuilder};
use arrow::datatypes::{DataType, Field, Schema};
use arrow::record_batch::RecordBatch;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use std::path::PathBuf;
use std::sync::Arc;

const ROWS_PER_GROUP: usize = 64;

fn list(item: DataType) -> DataType {
    DataType::List(Arc::new(Field::new("item", item, true)))
}

fn schema(jpeg: bool, z: bool, aug: bool) -> Arc<Schema> {
    let mut f = vec![
        Field::new("key", DataType::Utf8, false),
        Field::new("driver_id", DataType::Utf8, false),
        Field::new("route_id", DataType::Utf8, false),
        Field::new("split", DataType::Utf8, false),
        Field::new("scenario", DataType::Utf8, false),
        Field::new("scenario_type", DataType::Utf8, false),
        Field::new("profile_text", DataType::Utf8, true),
        Field::new("frames", list(DataType::Int64), false),
        Field::new("timestamps_s", list(DataType::Float64), false),
    ];
    for g in &GROUPS {
        f.push(Field::new(g.name, list(DataType::Float32), false));
    }
    f.push(if jpeg { Field::new("images", list(DataType::Binary), false) } else { Field::new("thumbs", DataType::Binary, false) });
    if z {
        f.push(Field::new("z_p", list(DataType::Float32), false));
    }
    if aug {
        f.push(Field::new("aug_action", list(DataType::Float32), false));
    }
    Arc::new(Schema::new(f))
}

fn batch(rows: &[Sample], jpeg: bool) -> std::io::Result<RecordBatch> {
    let (z, aug) = (rows.first().is_some_and(|s| s.z_p.is_some()), rows.first().is_some_and(|s| s.aug_action.is_some()));
    let strs = |f: &dyn Fn(&Sample) -> &str| -> ArrayRef {
        let mut b = StringBuilder::new();
        for s in rows {
            b.append_value(f(s));
        }
        Arc::new(b.finish())
    };
    let mut cols: Vec<ArrayRef> = vec![
        strs(&|s| &s.key),
        strs(&|s| &s.meta.driver_id),
        strs(&|s| &s.meta.route_id),
        strs(&|s| &s.meta.split),
        strs(&|s| &s.meta.scenario),
        strs(&|s| &s.meta.scenario_type),
    ];
    let mut text = StringBuilder::new();
    let mut frames = ListBuilder::new(Int64Builder::new());
    let mut times = ListBuilder::new(Float64Builder::new());
    for s in rows {
        text.append_option(s.meta.profile_text.as_deref());
        frames.append_value(s.meta.frames.iter().map(|v| Some(*v)));
        times.append_value(s.meta.timestamps_s.iter().map(|v| Some(*v)));
    }
    cols.push(Arc::new(text.finish()));
    cols.push(Arc::new(frames.finish()));
    cols.push(Arc::new(times.finish()));
    for g in 0..GROUPS.len() {
        let mut b = ListBuilder::new(Float32Builder::new());
        for s in rows {
            b.append_value(s.groups[g].iter().map(|v| Some(*v)));
        }
        cols.push(Arc::new(b.finish()));
    }
    if jpeg {
        let mut b = ListBuilder::new(BinaryBuilder::new());
        for s in rows {
            if let Images::Jpeg(v) = &s.images {
                for img in v {
                    b.values().append_value(img);
                }
            }
            b.append(true);
        }
        cols.push(Arc::new(b.finish()));
    } else {
        let mut b = BinaryBuilder::new();
        for s in rows {
            match &s.images {
                Images::Thumbs { data, .. } => b.append_value(data),
                Images::Jpeg(_) => b.append_value([]),
            }
        }
        cols.push(Arc::new(b.finish()));
    }
    for (on, get) in [(z, (|s: &Sample| s.z_p.clone()) as fn(&Sample) -> Option<Vec<f32>>), (aug, |s: &Sample| s.aug_action.clone())] {
        if on {
            let mut b = ListBuilder::new(Float32Builder::new());
            for s in rows {
                b.append_value(get(s).unwrap_or_default().into_iter().map(Some));
            }
            cols.push(Arc::new(b.finish()));
        }
    }
    RecordBatch::try_new(schema(jpeg, z, aug), cols).map_err(io_err)
}

/// The shards of one split.
pub struct ParquetSink {
    dir: PathBuf,
    split: String,
    limit: u64,
    jpeg: bool,
    pending: Vec<Sample>,
    writer: Option<(ArrowWriter<std::fs::File>, PathBuf, u64)>,
    written: Vec<(PathBuf, u64)>,
}

impl ParquetSink {
    pub fn new(dir: PathBuf, split: &str, limit: u64, jpeg: bool) -> Self {
        ParquetSink { dir, split: split.into(), limit, jpeg, pending: Vec::new(), writer: None, written: Vec::new() }
    }

    pub fn add(&mut self, s: &Sample) -> std::io::Result<()> {
        self.pending.push(s.clone());
        if self.pending.len() >= ROWS_PER_GROUP {
            self.flush()?;
        }
        Ok(())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        if self.pending.is_empty() {
            return Ok(());
        }
        if self.writer.is_none() {
            let path = self.dir.join(format!("data/.{}-{:05}.parquet.tmp", self.split, self.written.len()));
            let props = WriterProperties::builder().set_compression(Compression::SNAPPY).set_max_row_group_row_count(Some(ROWS_PER_GROUP)).build();
            let first = &self.pending[0];
            let w =
                ArrowWriter::try_new(std::fs::File::create(&path)?, schema(self.jpeg, first.z_p.is_some(), first.aug_action.is_some()), Some(props))
                    .map_err(io_err)?;
            self.writer = Some((w, path, 0));
        }
        let b = batch(&self.pending, self.jpeg)?;
        let (w, _, n) = self.writer.as_mut().expect("open writer");
        w.write(&b).map_err(io_err)?;
        w.flush().map_err(io_err)?;
        *n += self.pending.len() as u64;
        self.pending.clear();
        if w.bytes_written() as u64 >= self.limit {
            self.close()?;
        }
        Ok(())
    }

    fn close(&mut self) -> std::io::Result<()> {
        if let Some((w, path, n)) = self.writer.take() {
            w.close().map_err(io_err)?;
            self.written.push((path, n));
        }
        Ok(())
    }

    /// Closes the last shard and names every shard `{split}-{i:05}-of-{n:05}.parquet`.
    pub fn finish(mut self) -> std::io::Result<Vec<ShardEntry>> {
        self.flush()?;
        self.close()?;
        let n = self.written.len();
        let mut out = Vec::new();
        for (i, (tmp, samples)) in self.written.iter().enumerate() {
            let file = format!("data/{}-{i:05}-of-{n:05}.parquet", self.split);
            let path = self.dir.join(&file);
            std::fs::rename(tmp, &path)?;
            let bytes = std::fs::read(&path)?;
            let sha256 = crate::checksum::sha256_hex(&bytes);
            out.push(ShardEntry { file, split: self.split.clone(), samples: *samples, bytes: bytes.len() as u64, sha256 });
        }
        Ok(out)
    }
}
