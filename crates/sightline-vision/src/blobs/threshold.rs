//! Body segmentation of a grey image into a binary mask (255 = object): a fixed or Otsu global
//! threshold, an adaptive local-mean threshold for uneven lighting, and a 3×3 closing to fill
//! pinholes and close hairline gaps. The coloured band is segmented by
//! [`crate::preprocess::segment_hsv`] (seed paper 002 reads the pose from the blue band).
//!
//! * Otsu (scikit-image `threshold_otsu` on an 8-bit image, which OpenCV's `THRESH_OTSU` matches):
//!   the level `t` maximising the between-class variance `w0(t)·w1(t)·(μ0(t) − μ1(t))²` of the
//!   classes `≤ t` and `> t`, the first such level on ties; the object is `> t`
//!   ([`Foreground::Brighter`]) or `≤ t` ([`Foreground::Darker`]).
//! * Adaptive mean (OpenCV `adaptiveThreshold` with `ADAPTIVE_THRESH_MEAN_C`, `C = −offset`):
//!   a pixel is object when it is brighter than the mean of its `(2r + 1)²` window by more than
//!   `offset` grey levels (darker by more than `offset` for [`Foreground::Darker`]). The window is
//!   clipped at the image border (OpenCV replicates the edge pixels instead: the two differ only
//!   within `r` of the border). Computed from an integral image, O(1) per pixel.
//! * Closing with a 3×3 square (scikit-image `closing(…, footprint_rectangle((3, 3)))`, OpenCV
//!   `morphologyEx(MORPH_CLOSE)`): dilation then erosion, both separable. Pixels outside the image
//!   are left out of the max and min, which for a 3×3 window equals OpenCV's replicated and
//!   scikit-image's reflected border.

use crate::VisionError;
use crate::preprocess::ensure_not_empty;
use image::GrayImage;
use serde::{Deserialize, Serialize};

/// Whether objects are brighter or darker than their background.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Foreground {
    /// Objects are the bright pixels.
    #[default]
    Brighter,
    /// Objects are the dark pixels.
    Darker,
}

/// The adaptive threshold's window and margin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdaptiveMean {
    /// Window half-size `r`, px: the window is `(2r + 1)²`. Make it larger than the objects'
    /// half-width, or their middle falls below their own mean.
    pub radius: u32,
    /// Margin over the local mean, grey levels (may be negative).
    pub offset: i32,
    /// Object polarity.
    pub foreground: Foreground,
}

/// Histogram of grey levels (four interleaved partial histograms, so that runs of one grey
/// level do not serialise on one counter).
fn histogram(image: &GrayImage) -> [u64; 256] {
    let mut partial = [[0u32; 256]; 4];
    let mut hist = [0u64; 256];
    // Flush before a u32 counter could overflow.
    for block in image.as_raw().chunks(1 << 30) {
        let mut quads = block.chunks_exact(4);
        for q in &mut quads {
            for (p, &v) in partial.iter_mut().zip(q) {
                p[usize::from(v)] += 1;
            }
        }
        for &v in quads.remainder() {
            partial[0][usize::from(v)] += 1;
        }
        for p in &mut partial {
            for (h, n) in hist.iter_mut().zip(p.iter_mut()) {
                *h += u64::from(std::mem::take(n));
            }
        }
    }
    hist
}

/// Otsu's level (module documentation): the object is `> level` when brighter.
///
/// Fails on an empty image; a constant image gives its one grey level.
pub fn otsu_level(image: &GrayImage) -> Result<u8, VisionError> {
    ensure_not_empty(image.width(), image.height())?;
    let hist = histogram(image);
    let total: f64 = hist.iter().sum::<u64>() as f64;
    let total_sum: f64 = hist.iter().enumerate().map(|(v, &n)| v as f64 * n as f64).sum();
    let (mut below, mut below_sum) = (0.0f64, 0.0f64);
    let mut best = (f64::NEG_INFINITY, 0u8);
    let first = hist.iter().position(|&n| n > 0).unwrap_or(0);
    let last = hist.iter().rposition(|&n| n > 0).unwrap_or(0);
    if first == last {
        return Ok(first as u8);
    }
    // Levels from the darkest to one below the brightest present, as scikit-image's histogram
    // over the image's range.
    for (level, &n) in hist.iter().enumerate().take(last).skip(first) {
        below += n as f64;
        below_sum += level as f64 * n as f64;
        let above = total - below;
        let difference = below_sum / below - (total_sum - below_sum) / above;
        let between = below * above * difference * difference;
        if between > best.0 {
            best = (between, level as u8);
        }
    }
    Ok(best.1)
}

/// Binary mask of the pixels `> level` ([`Foreground::Brighter`]) or `≤ level`
/// ([`Foreground::Darker`]).
pub fn threshold(image: &GrayImage, level: u8, foreground: Foreground) -> Result<GrayImage, VisionError> {
    ensure_not_empty(image.width(), image.height())?;
    let mut out = image.clone();
    let raw: &mut [u8] = &mut out;
    match foreground {
        Foreground::Brighter => raw.iter_mut().for_each(|v| *v = if *v > level { 255 } else { 0 }),
        Foreground::Darker => raw.iter_mut().for_each(|v| *v = if *v > level { 0 } else { 255 }),
    }
    Ok(out)
}

/// Binary mask of the adaptive local-mean threshold (module documentation).
///
/// Fails on an empty image or a radius of 0.
pub fn adaptive_mean_threshold(image: &GrayImage, config: &AdaptiveMean) -> Result<GrayImage, VisionError> {
    let (width, height) = image.dimensions();
    ensure_not_empty(width, height)?;
    if config.radius == 0 {
        return Err(VisionError::InvalidParameter { name: "radius", value: 0.0, reason: "must be at least 1 px" });
    }
    let (w, h, r) = (width as usize, height as usize, config.radius as usize);
    // integral[(y) * (w + 1) + x] = sum of the pixels above and left of (x, y), exclusive.
    let stride = w + 1;
    let mut integral = vec![0u64; stride * (h + 1)];
    for (y, row) in image.as_raw().chunks_exact(w).enumerate() {
        let mut row_sum = 0u64;
        for (x, &v) in row.iter().enumerate() {
            row_sum += u64::from(v);
            integral[(y + 1) * stride + x + 1] = integral[y * stride + x + 1] + row_sum;
        }
    }
    let mut out = GrayImage::new(width, height);
    let offset = i64::from(config.offset);
    for (y, (row_out, row_in)) in out.chunks_exact_mut(w).zip(image.as_raw().chunks_exact(w)).enumerate() {
        let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
        for (x, (o, &v)) in row_out.iter_mut().zip(row_in).enumerate() {
            let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
            let sum = integral[y1 * stride + x1] + integral[y0 * stride + x0]
                - integral[y0 * stride + x1]
                - integral[y1 * stride + x0];
            let n = ((y1 - y0) * (x1 - x0)) as i64;
            // v − mean > offset, in integers: v·n − sum > offset·n.
            let excess = i64::from(v) * n - sum as i64;
            let object = match config.foreground {
                Foreground::Brighter => excess > offset * n,
                Foreground::Darker => -excess > offset * n,
            };
            *o = if object { 255 } else { 0 };
        }
    }
    Ok(out)
}

/// A separable 3×3 filter of `pick` (`u8::max` to dilate, `u8::min` to erode) over the in-image
/// pixels; generic so that each filter compiles to its own vectorised loops.
fn filter_3x3(mask: &GrayImage, pick: impl Fn(u8, u8) -> u8 + Copy) -> GrayImage {
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    let src = mask.as_raw();
    let mut rows = vec![0u8; w * h];
    for (out, row) in rows.chunks_exact_mut(w).zip(src.chunks_exact(w)) {
        if w == 1 {
            out[0] = row[0];
            continue;
        }
        out[0] = pick(row[0], row[1]);
        out[w - 1] = pick(row[w - 2], row[w - 1]);
        let neighbours = row[..w - 2].iter().zip(&row[1..w - 1]).zip(&row[2..]);
        for (o, ((&left, &centre), &right)) in out[1..w - 1].iter_mut().zip(neighbours) {
            *o = pick(pick(left, centre), right);
        }
    }
    let mut out = GrayImage::new(mask.width(), mask.height());
    let raw: &mut [u8] = &mut out;
    for (y, dst) in raw.chunks_exact_mut(w).enumerate() {
        dst.copy_from_slice(&rows[y * w..(y + 1) * w]);
        for neighbour in [y.checked_sub(1), (y + 1 < h).then_some(y + 1)].into_iter().flatten() {
            for (d, &n) in dst.iter_mut().zip(&rows[neighbour * w..(neighbour + 1) * w]) {
                *d = pick(*d, n);
            }
        }
    }
    out
}

/// Closing with a 3×3 square: dilation then erosion (module documentation).
pub fn close_3x3(mask: &GrayImage) -> Result<GrayImage, VisionError> {
    ensure_not_empty(mask.width(), mask.height())?;
    Ok(filter_3x3(&filter_3x3(mask, u8::max), u8::min))
}
