//! Reading one route of the dataset for export: its frames (the feature-group columns,
//! frame numbers, timestamps) and its images (original JPEG bytes from the images table or
//! the source files, or thumbnails from the images table).

use super::features::GROUPS;
use super::ExportError;
use crate::dataset::columns::{f64_col, i64_col, opt_str_col};
use crate::dataset::{Dataset, PolarsContext};
use crate::error::io_at;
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

/// How images are taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageSource {
    /// Original JPEGs embedded in the dataset's images table.
    EmbeddedJpeg,
    /// Original JPEGs read from the source root (`image_path`).
    SourceJpeg,
    Thumbnails,
}

/// Route `d`/`r` of `ds` (image paths relative to `source_root`, which [`ImageSource::SourceJpeg`]
/// needs), images as `images` says.
pub fn load(ds: &Dataset, source_root: Option<&Path>, d: &str, r: &str, images: ImageSource) -> Result<RouteData, ExportError> {
    let path = ds.partition_path("frames", d, r);
    let missing = |what: &str, path: &Path| ExportError::Data { path: path.to_path_buf(), reason: format!("no {what} for this route") };
    let f = ds.route_table("frames", d, r)?.ok_or_else(|| missing("frames", &path))?;
    let frames: Vec<i64> = i64_col(&f, "frame")?.into_iter().map(|v| v.unwrap_or(-1)).collect();
    let timestamps: Vec<f64> = f64_col(&f, "timestamp_s")?.into_iter().map(|v| v.unwrap_or(f64::NAN)).collect();
    let mut groups = Vec::new();
    for g in &GROUPS {
        let cols: Vec<Vec<Option<f64>>> = g.columns.iter().map(|c| f64_col(&f, c)).collect::<Result<_, _>>()?;
        let mut v = Vec::with_capacity(frames.len() * cols.len());
        for i in 0..frames.len() {
            v.extend(cols.iter().map(|c| c[i].map_or(f32::NAN, |x| x as f32)));
        }
        groups.push(v);
    }
    let (images, thumb_size) = match images {
        ImageSource::SourceJpeg => {
            let source_root = source_root.expect("the caller resolves the source root for source JPEGs");
            let paths = opt_str_col(&f, "image_path")?;
            let mut out = Vec::new();
            for (fr, p) in frames.iter().zip(&paths) {
                let p = p.as_ref().ok_or_else(|| ExportError::Data { path: path.clone(), reason: format!("frame {fr}: no image_path") })?;
                let file = source_root.join(p);
                out.push(std::fs::read(&file).map_err(io_at(&file))?);
            }
            (out, None)
        }
        ImageSource::EmbeddedJpeg | ImageSource::Thumbnails => {
            let ipath = ds.partition_path("images", d, r);
            let ib = ds.route_table("images", d, r)?.ok_or_else(|| missing("images", &ipath))?;
            let data_col = if images == ImageSource::Thumbnails { "thumbnail_rgb" } else { "jpeg" };
            let data = ib.column(data_col).at(&ipath)?.binary().at(&ipath)?;
            let by_frame: BTreeMap<i64, usize> = i64_col(&ib, "frame")?.into_iter().enumerate().filter_map(|(i, f)| Some((f?, i))).collect();
            let mut out = Vec::new();
            for fr in &frames {
                let bytes = by_frame.get(fr).and_then(|&i| data.get(i));
                out.push(bytes.ok_or_else(|| ExportError::Data { path: ipath.clone(), reason: format!("frame {fr}: no image") })?.to_vec());
            }
            let size = if images == ImageSource::Thumbnails && ib.height() > 0 {
                let (w, h) = (i64_col(&ib, "width")?[0].unwrap_or(0), i64_col(&ib, "height")?[0].unwrap_or(0));
                Some((w as usize, h as usize))
            } else {
                None
            };
            (out, size)
        }
    };
    Ok(RouteData { frames, timestamps, groups, images, thumb_size })
}
