//! Contrast-limited adaptive histogram equalization (Zuiderveld, "Contrast Limited Adaptive
//! Histogram Equalization", Graphics Gems IV, 1994), with OpenCV `createCLAHE` semantics: the
//! image is split into a grid of tiles, each tile's histogram is clipped at
//! `clip_limit · tile_area / 256` with the excess spread evenly over all bins, and each pixel is
//! mapped by bilinear interpolation between the look-up tables of the four nearest tile centres.
//!
//! Departs from OpenCV in one place: OpenCV pads the image to a multiple of the tile size by
//! reflection; here tile boundaries are `i · width / tiles_x` (tiles differ by at most one pixel)
//! and nothing is padded.

use super::ensure_not_empty;
use crate::VisionError;
use image::GrayImage;
use serde::{Deserialize, Serialize};

/// Parameters of [`clahe`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ClaheConfig {
    /// Tiles across (at least 1, at most the image width).
    pub tiles_x: u32,
    /// Tiles down (at least 1, at most the image height).
    pub tiles_y: u32,
    /// Clip limit relative to a uniform histogram (OpenCV `clipLimit`); `0` disables clipping,
    /// which gives plain adaptive histogram equalization.
    pub clip_limit: f32,
}

impl Default for ClaheConfig {
    fn default() -> Self {
        Self { tiles_x: 8, tiles_y: 8, clip_limit: 2.0 }
    }
}

/// Tile boundaries `i · len / tiles` for `i = 0..=tiles`.
fn boundaries(len: u32, tiles: u32) -> Vec<usize> {
    (0..=tiles).map(|i| (u64::from(i) * u64::from(len) / u64::from(tiles)) as usize).collect()
}

/// For each pixel along an axis: the two neighbouring tile indices and the weight of the second.
fn interpolation_axis(len: u32, tiles: u32) -> Vec<(usize, usize, f32)> {
    let tile = len as f32 / tiles as f32;
    let last = tiles as usize - 1;
    (0..len)
        .map(|p| {
            let f = (p as f32 + 0.5) / tile - 0.5;
            if f <= 0.0 {
                (0, 0, 0.0)
            } else {
                let i = f.floor() as usize;
                if i >= last { (last, last, 0.0) } else { (i, i + 1, f - i as f32) }
            }
        })
        .collect()
}

/// CLAHE of a grayscale image. Output has the input's size; a constant image stays constant
/// only up to the clip limit's redistribution (as in OpenCV).
pub fn clahe(image: &GrayImage, config: &ClaheConfig) -> Result<GrayImage, VisionError> {
    let (width, height) = image.dimensions();
    ensure_not_empty(width, height)?;
    if config.tiles_x == 0 || config.tiles_x > width {
        return Err(VisionError::InvalidParameter {
            name: "tiles_x",
            value: f64::from(config.tiles_x),
            reason: "must be in 1..=image width",
        });
    }
    if config.tiles_y == 0 || config.tiles_y > height {
        return Err(VisionError::InvalidParameter {
            name: "tiles_y",
            value: f64::from(config.tiles_y),
            reason: "must be in 1..=image height",
        });
    }
    if !config.clip_limit.is_finite() || config.clip_limit < 0.0 {
        return Err(VisionError::InvalidParameter {
            name: "clip_limit",
            value: f64::from(config.clip_limit),
            reason: "must be finite and >= 0",
        });
    }
    let (tx, ty) = (config.tiles_x as usize, config.tiles_y as usize);
    let xb = boundaries(width, config.tiles_x);
    let yb = boundaries(height, config.tiles_y);
    let w = width as usize;
    let raw: &[u8] = image.as_raw();

    // One look-up table per tile, row-major over tiles.
    let mut luts = vec![[0u8; 256]; tx * ty];
    for j in 0..ty {
        for i in 0..tx {
            let mut hist = [0u32; 256];
            for y in yb[j]..yb[j + 1] {
                for &v in &raw[y * w + xb[i]..y * w + xb[i + 1]] {
                    hist[usize::from(v)] += 1;
                }
            }
            let area = ((xb[i + 1] - xb[i]) * (yb[j + 1] - yb[j])) as u32;
            if config.clip_limit > 0.0 {
                let limit = ((config.clip_limit * area as f32 / 256.0) as u32).max(1);
                let mut excess = 0u32;
                for h in hist.iter_mut() {
                    if *h > limit {
                        excess += *h - limit;
                        *h = limit;
                    }
                }
                let batch = excess / 256;
                let residual = (excess % 256) as usize;
                for h in hist.iter_mut() {
                    *h += batch;
                }
                if let Some(step) = 256usize.checked_div(residual) {
                    for h in hist.iter_mut().step_by(step.max(1)).take(residual) {
                        *h += 1;
                    }
                }
            }
            let scale = 255.0 / area as f32;
            let mut cdf = 0u32;
            let lut = &mut luts[j * tx + i];
            for (entry, &h) in lut.iter_mut().zip(hist.iter()) {
                cdf += h;
                *entry = (cdf as f32 * scale).round().clamp(0.0, 255.0) as u8;
            }
        }
    }

    let cols = interpolation_axis(width, config.tiles_x);
    let rows = interpolation_axis(height, config.tiles_y);
    let mut out = GrayImage::new(width, height);
    let out_raw: &mut [u8] = &mut out;
    for (y, &(j1, j2, wy)) in rows.iter().enumerate() {
        let src = &raw[y * w..(y + 1) * w];
        let dst = &mut out_raw[y * w..(y + 1) * w];
        for ((d, &v), &(i1, i2, wx)) in dst.iter_mut().zip(src).zip(cols.iter()) {
            let v = usize::from(v);
            let top = f32::from(luts[j1 * tx + i1][v]) * (1.0 - wx) + f32::from(luts[j1 * tx + i2][v]) * wx;
            let bottom = f32::from(luts[j2 * tx + i1][v]) * (1.0 - wx) + f32::from(luts[j2 * tx + i2][v]) * wx;
            *d = (top * (1.0 - wy) + bottom * wy).round().clamp(0.0, 255.0) as u8;
        }
    }
    Ok(out)
}
