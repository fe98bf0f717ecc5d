//! Reading one route of the dataset for export: its frames (the feature-group columns,
//! frame numbers, timestamps) and its images (original JPEG bytes from the images table or
//! the source files, or thumbnails from the images table).

use super::features::GROUPS;
use super::ExportError;
use arrow::array::{Array, BinaryArray, Float64Array, Int64Array, StringArray};
use arrow::record_batch::RecordBatch;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use std::collections::BTreeMap;
use std::path::Path;

/// A route in memory.
pub struct RouteData {
    pub frames: Vec<i64>,
    pub timestamps: Vec<f64>,
    /// Per feature group, row-major (frame, column) values; NaN for nulls.
    pub groups: Vec<Vec<f32>>,
    /// Per frame: JPEG bytes, or packed RGB thumbnail bytes.
    pub images: Vec<Vec<u8>>,
    /// Thumbnail (width, height) when images are thumbnails.
    pub thumb_size: Option<(usize, usize)>,
}

fn read(path: &Path) -> Result<RecordBatch, ExportError> {
    let f = std::fs::File::open(path).map_err(crate::staging::io_at(path))?;
    let bad = |e: String| ExportError::Data { path: path.to_path_buf(), reason: e };
    let builder = ParquetRecordBatchReaderBuilder::try_new(f).map_err(|e| bad(e.to_string()))?;
    let schema = builder.schema().clone();
    let batches: Vec<RecordBatch> = builder.build().map_err(|e| bad(e.to_string()))?.collect::<Result<_, _>>().map_err(|e| bad(e.to_string()))?;
    arrow::compute::concat_batches(&schema, &batches).map_err(|e| bad(e.to_string()))
}

fn column<'a, T: 'static>(b: &'a RecordBatch, name: &str, path: &Path) -> Result<&'a T, ExportError> {
    b.column_by_name(name)
        .and_then(|c| c.as_any().downcast_ref::<T>())
        .ok_or_else(|| ExportError::Data { path: path.to_path_buf(), reason: format!("column `{name}` missing or of another type") })
}

/// How images are taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageSource {
    /// Original JPEGs embedded in the dataset's images table.
    EmbeddedJpeg,
    /// Original JPEGs read from the source root (`image_path`).
    SourceJpeg,
    Thumbnails,
}

pub fn load(root: &Path, source_root: &Path, d: &str, r: &str, images: ImageSource) -> Result<RouteData, ExportError> {
    let path = root.join(crate::convert::partition("frames", d, r));
    let b = read(&path)?;
    let frames: Vec<i64> = column::<Int64Array>(&b, "frame", &path)?.values().to_vec();
    let timestamps: Vec<f64> = column::<Float64Array>(&b, "timestamp_s", &path)?.values().to_vec();
    let mut groups = Vec::new();
    for g in &GROUPS {
        let cols: Vec<&Float64Array> = g.columns.iter().map(|c| column::<Float64Array>(&b, c, &path)).collect::<Result<_, _>>()?;
        let mut v = Vec::with_capacity(frames.len() * cols.len());
        for i in 0..frames.len() {
            for c in &cols {
                v.push(if c.is_valid(i) { c.value(i) as f32 } else { f32::NAN });
            }
        }
        groups.push(v);
    }
    let (images, thumb_size) = match images {
        ImageSource::SourceJpeg => {
            let paths = column::<StringArray>(&b, "image_path", &path)?;
            let mut out = Vec::new();
            for (i, f) in frames.iter().enumerate() {
                if !paths.is_valid(i) {
                    return Err(ExportError::Data { path: path.clone(), reason: format!("frame {f}: no image_path") });
                }
                let p = source_root.join(paths.value(i));
                out.push(std::fs::read(&p).map_err(crate::staging::io_at(&p))?);
            }
            (out, None)
        }
        ImageSource::EmbeddedJpeg | ImageSource::Thumbnails => {
            let ipath = root.join(crate::convert::partition("images", d, r));
            let ib = read(&ipath)?;
            let data_col = if images == ImageSource::Thumbnails { "thumbnail_rgb" } else { "jpeg" };
            let data = column::<BinaryArray>(&ib, data_col, &ipath)?;
            let fr = column::<Int64Array>(&ib, "frame", &ipath)?;
            let by_frame: BTreeMap<i64, usize> = (0..ib.num_rows()).map(|i| (fr.value(i), i)).collect();
            let mut out = Vec::new();
            for f in &frames {
                let i = *by_frame.get(f).ok_or_else(|| ExportError::Data { path: ipath.clone(), reason: format!("frame {f}: no image") })?;
                out.push(data.value(i).to_vec());
            }
            let size = if images == ImageSource::Thumbnails && ib.num_rows() > 0 {
                let (w, h) = (column::<Int64Array>(&ib, "width", &ipath)?.value(0), column::<Int64Array>(&ib, "height", &ipath)?.value(0));
                Some((w as usize, h as usize))
            } else {
                None
            };
            (out, size)
        }
    };
    Ok(RouteData { frames, timestamps, groups, images, thumb_size })
}
