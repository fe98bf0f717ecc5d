//! Camera frames as thumbnails for the models that see them: from the dataset's `images`
//! table (`--images thumbnails`: resized by a box filter; `embed`: decoded) or from the
//! source JPEGs (`ref`: decoded at a DCT scale, then box-filtered). A frame without a
//! readable image gets a black thumbnail and is counted.

use super::columns::{i64_col, opt_str_col};
use super::error::DatasetError;
use super::Dataset;
use crate::convert::images::{resize_box, thumbnail};
use crate::convert::ImageMode;
use std::collections::BTreeMap;

enum Image {
    Rgb(Vec<u8>, u32, u32),
    Jpeg(Vec<u8>),
}

/// The thumbnails of `frames` of one route (`paths`: their `image_path`s), `size` =
/// [width, height], RGB row-major, concatenated; and how many frames had no readable image.
pub fn thumbnails(
    ds: &Dataset,
    driver: &str,
    route: &str,
    frames: &[i64],
    paths: &[Option<String>],
    size: [usize; 2],
) -> Result<(Vec<u8>, usize), DatasetError> {
    let (w, h) = (size[0] as u32, size[1] as u32);
    let px = size[0] * size[1] * 3;
    let (table, source_root) = match ds.manifest.image_mode {
        ImageMode::Thumbnails | ImageMode::Embed => (Some(images_table(ds, driver, route)?), None),
        // Frames without an image path (a recording without a camera) need no source.
        ImageMode::Ref if paths.iter().all(Option::is_none) => (None, None),
        ImageMode::Ref => (None, Some(ds.source_root("the image input reads the camera frames of an `--images ref` dataset from the source JPEGs")?)),
    };
    let mut thumbs = vec![0u8; frames.len() * px];
    let mut missing = 0;
    for (k, f) in frames.iter().enumerate() {
        let thumb = match &table {
            Some(t) => t.get(f).and_then(|img| match img {
                Image::Rgb(bytes, sw, sh) => Some(resize_box(bytes, *sw, *sh, w, h)),
                Image::Jpeg(bytes) => thumbnail(bytes, w, h).ok(),
            }),
            None => paths[k]
                .as_ref()
                .zip(source_root.as_ref())
                .and_then(|(p, root)| std::fs::read(root.join(p)).ok())
                .and_then(|b| thumbnail(&b, w, h).ok()),
        };
        match thumb {
            Some(t) if t.len() == px => thumbs[k * px..(k + 1) * px].copy_from_slice(&t),
            _ => missing += 1,
        }
    }
    Ok((thumbs, missing))
}

/// The thumbnails of every frame of one route, in frame order: (frames, pixels, frames
/// without a readable image).
pub fn route_thumbnails(ds: &Dataset, driver: &str, route: &str, size: [usize; 2]) -> Result<(Vec<i64>, Vec<u8>, usize), DatasetError> {
    let path = ds.partition_path("frames", driver, route);
    let df = ds.route_table("frames", driver, route)?.ok_or_else(|| DatasetError::data(&path, "no frames for this driver and route"))?;
    let frames: Vec<i64> = i64_col(&df, "frame")?.into_iter().map(|v| v.unwrap_or(-1)).collect();
    let paths = opt_str_col(&df, "image_path")?;
    let (pixels, missing) = thumbnails(ds, driver, route, &frames, &paths, size)?;
    Ok((frames, pixels, missing))
}

/// One route's images table: frame -> thumbnail or JPEG.
fn images_table(ds: &Dataset, d: &str, r: &str) -> Result<BTreeMap<i64, Image>, DatasetError> {
    let path = ds.partition_path("images", d, r);
    if !path.is_file() {
        return Ok(BTreeMap::new());
    }
    let df = super::tables::read_file(&path)?;
    let frames = i64_col(&df, "frame")?;
    let mut out = BTreeMap::new();
    let bad = |reason: &str| DatasetError::data(&path, reason);
    if let Ok(rgb) = df.column("thumbnail_rgb") {
        let (ws, hs) = (i64_col(&df, "width")?, i64_col(&df, "height")?);
        let rgb = rgb.binary().map_err(|_| bad("thumbnail_rgb is not binary"))?;
        for i in 0..df.height() {
            if let (Some(f), Some(b), Some(w), Some(h)) = (frames[i], rgb.get(i), ws[i], hs[i]) {
                out.insert(f, Image::Rgb(b.to_vec(), w as u32, h as u32));
            }
        }
    } else if let Ok(jpeg) = df.column("jpeg") {
        let jpeg = jpeg.binary().map_err(|_| bad("jpeg is not binary"))?;
        for i in 0..df.height() {
            if let (Some(f), Some(b)) = (frames[i], jpeg.get(i)) {
                out.insert(f, Image::Jpeg(b.to_vec()));
            }
        }
    } else {
        return Err(bad("no thumbnail_rgb or jpeg column"));
    }
    Ok(out)
}
