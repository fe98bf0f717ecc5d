//! Camera frames in the dataset: JPEG header checks, and thumbnails made by DCT-domain
//! scaled decoding (jpeg-decoder's `scale`: 1/2, 1/4 or 1/8 of the size straight from the
//! coefficients) followed by a small box filter to the exact size, instead of a full
//! decode plus resize.

use jpeg_decoder::{Decoder, PixelFormat};

/// Width and height from the JPEG headers.
pub fn jpeg_size(bytes: &[u8]) -> Result<(u32, u32), String> {
    let mut d = Decoder::new(bytes);
    d.read_info().map_err(|e| e.to_string())?;
    let info = d.info().ok_or("no frame header")?;
    Ok((info.width.into(), info.height.into()))
}

fn to_rgb(pixels: Vec<u8>, format: PixelFormat) -> Result<Vec<u8>, String> {
    match format {
        PixelFormat::RGB24 => Ok(pixels),
        PixelFormat::L8 => Ok(pixels.iter().flat_map(|&l| [l, l, l]).collect()),
        other => Err(format!("unsupported pixel format {other:?}")),
    }
}

/// Decodes `bytes` at the smallest DCT scale that is at least `w`x`h`, then box-filters to
/// exactly `w`x`h` RGB.
pub fn thumbnail(bytes: &[u8], w: u32, h: u32) -> Result<Vec<u8>, String> {
    let mut d = Decoder::new(bytes);
    let (sw, sh) = d.scale(w as u16, h as u16).map_err(|e| e.to_string())?;
    let pixels = d.decode().map_err(|e| e.to_string())?;
    let format = d.info().ok_or("no frame header")?.pixel_format;
    Ok(resize_box(&to_rgb(pixels, format)?, sw.into(), sh.into(), w, h))
}

/// The reference path: full-size decode, then the same box filter.
pub fn thumbnail_full_decode(bytes: &[u8], w: u32, h: u32) -> Result<Vec<u8>, String> {
    let mut d = Decoder::new(bytes);
    let pixels = d.decode().map_err(|e| e.to_string())?;
    let info = d.info().ok_or("no frame header")?;
    Ok(resize_box(&to_rgb(pixels, info.pixel_format)?, info.width.into(), info.height.into(), w, h))
}

/// Area-averaging resize of packed RGB.
pub fn resize_box(src: &[u8], sw: u32, sh: u32, dw: u32, dh: u32) -> Vec<u8> {
    let (sw, sh, dw, dh) = (sw as usize, sh as usize, dw as usize, dh as usize);
    let mut out = vec![0u8; dw * dh * 3];
    for y in 0..dh {
        let (y0, y1) = (y * sh / dh, ((y + 1) * sh / dh).max(y * sh / dh + 1).min(sh));
        for x in 0..dw {
            let (x0, x1) = (x * sw / dw, ((x + 1) * sw / dw).max(x * sw / dw + 1).min(sw));
            let mut acc = [0u32; 3];
            for yy in y0..y1 {
                for xx in x0..x1 {
                    let p = (yy * sw + xx) * 3;
                    for c in 0..3 {
                        acc[c] += u32::from(src[p + c]);
                    }
                }
            }
            let n = ((y1 - y0) * (x1 - x0)) as u32;
            for c in 0..3 {
                out[(y * dw + x) * 3 + c] = ((acc[c] + n / 2) / n) as u8;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn jpeg(w: u32, h: u32) -> Vec<u8> {
        let rgb: Vec<u8> = (0..w * h).flat_map(|i| [(i % w * 255 / w) as u8, (i / w * 255 / h) as u8, 128]).collect();
        let mut out = Vec::new();
        let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 90);
        image::ImageEncoder::write_image(enc, &rgb, w, h, image::ExtendedColorType::Rgb8).unwrap();
        out
    }

    #[test]
    fn scaled_decode_matches_full_decode_plus_resize() {
        let j = jpeg(512, 256);
        assert_eq!(jpeg_size(&j).unwrap(), (512, 256));
        let fast = thumbnail(&j, 64, 32).unwrap();
        let slow = thumbnail_full_decode(&j, 64, 32).unwrap();
        assert_eq!(fast.len(), 64 * 32 * 3);
        let mad = fast.iter().zip(&slow).map(|(a, b)| (i32::from(*a) - i32::from(*b)).abs()).sum::<i32>() as f64 / fast.len() as f64;
        assert!(mad < 3.0, "mean abs difference {mad}");
        // The gradient survives: left is darker than right in red.
        assert!(fast[0] < fast[(63) * 3]);
        assert!(jpeg_size(b"not a jpeg").is_err());
    }
}
