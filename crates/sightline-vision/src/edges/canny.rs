//! Canny edge detection (Canny, PAMI 1986) on grey images: the first step of the door head scan
//! (seed 001 §V-A, Fig. 4).
//!
//! Stages, each a pass over the image in integer arithmetic, rows in parallel (rayon):
//! 1. Gaussian smoothing, separable, with the kernel of `imageproc::filter::gaussian_blur_f32`
//!    (radius `⌈2σ⌉`) in 8-bit fixed point per pass; the result keeps 4 fractional bits
//!    (1/16 grey level) where imageproc truncates each pass to whole levels.
//! 2. Sobel gradients `gx`, `gy` (separable `[1 2 1] ⊗ [-1 0 1]`), squared magnitude
//!    `gx² + gy²` (no square root) and the direction sector (0°, 45°, 90°, 135°, boundaries at
//!    22.5° + k·45° as imageproc's, compared with `tan 22.5°` in fixed point instead of `atan2`).
//! 3. Non-maximum suppression along the sector; ties keep the first pixel of a plateau
//!    (OpenCV's rule: strictly above the neighbour before, at least the one after), so an ideal
//!    step gives a one-pixel line where imageproc, keeping every tie, gives two.
//! 4. Hysteresis: pixels at or above `high` seed edges that grow through 8-connected pixels at
//!    or above `low` (imageproc follows only 6 of the 8 neighbours).
//!
//! Thresholds are in imageproc's units, the Sobel magnitude of the smoothed 8-bit image
//! (at most `2·√5·255 ≈ 1140.4`), so the two can be compared value for value. Border pixels are
//! never edges (as imageproc's). [`CannyThresholds::Auto`] picks them from the gradient
//! histogram as MATLAB's `edge(I, 'canny')` does: `high` leaves a given fraction of the pixels
//! below it (MATLAB: 0.7), `low = ratio · high` (MATLAB: 0.4).

use crate::VisionError;
use image::GrayImage;
use rayon::prelude::*;

/// Fractional bits the smoothed image keeps (values in 1/16 grey level).
const BLUR_FRACTION_BITS: u32 = 4;
/// Fixed-point scale of one smoothing kernel (its weights sum to this).
const KERNEL_ONE: u32 = 256;
/// `tan 22.5° = √2 − 1` in 15-bit fixed point: the sector boundaries of step 2.
const TAN_22_5_Q15: i64 = 13_573;
/// Rows per rayon task: enough work per task to pay for the scheduling.
const ROWS_PER_TASK: usize = 16;

/// How the hysteresis thresholds are chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CannyThresholds {
    /// Given thresholds, Sobel magnitude units (module doc); `low ≤ high`.
    Fixed {
        /// Pixels at or above this continue an edge.
        low: f32,
        /// Pixels at or above this start an edge.
        high: f32,
    },
    /// From the histogram of the gradient magnitude over the whole image (MATLAB's rule).
    Auto {
        /// Fraction of pixels whose magnitude lies below `high`, in `(0, 1)`; MATLAB uses 0.7.
        non_edge_fraction: f32,
        /// `low / high`, in `(0, 1]`; MATLAB uses 0.4.
        low_ratio: f32,
    },
}

/// Parameters of [`canny`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CannyConfig {
    /// Standard deviation of the Gaussian, px, in `(0, 16]`. Default 1.4, imageproc's value
    /// (and the usual textbook one).
    pub sigma: f32,
    /// Hysteresis thresholds.
    pub thresholds: CannyThresholds,
}

impl Default for CannyConfig {
    /// σ = 1.4 and MATLAB's automatic thresholds (0.7, 0.4): nothing tuned to a scene.
    fn default() -> Self {
        Self { sigma: 1.4, thresholds: CannyThresholds::Auto { non_edge_fraction: 0.7, low_ratio: 0.4 } }
    }
}

/// The output of [`canny`]: the edge map and the thresholds that made it.
#[derive(Debug, Clone, PartialEq)]
pub struct CannyEdges {
    /// Edge pixels 255, the others 0 (imageproc's convention).
    pub edges: GrayImage,
    /// The low threshold used, Sobel magnitude units.
    pub low: f32,
    /// The high threshold used, Sobel magnitude units.
    pub high: f32,
}

/// Canny edges of `image` (module doc). Errors: an empty image, one smaller than 3×3, or a
/// parameter outside its range.
pub fn canny(image: &GrayImage, config: &CannyConfig) -> Result<CannyEdges, VisionError> {
    let (width, height) = image.dimensions();
    if width == 0 || height == 0 {
        return Err(VisionError::EmptyImage { width, height });
    }
    if width < 3 || height < 3 {
        return Err(VisionError::ImageTooSmall { width, height, min_width: 3, min_height: 3 });
    }
    validate(config)?;
    let (w, h) = (width as usize, height as usize);
    let kernel = gaussian_kernel_q8(config.sigma);
    let blurred = gaussian_blur(image.as_raw(), w, h, &kernel);
    let (magnitude_sq, sectors) = sobel(&blurred, w, h);
    let (low, high) = match config.thresholds {
        CannyThresholds::Fixed { low, high } => (low, high),
        CannyThresholds::Auto { non_edge_fraction, low_ratio } => {
            let high = magnitude_quantile(&magnitude_sq, non_edge_fraction);
            (low_ratio * high, high)
        }
    };
    let classes =
        non_maximum_suppression(&magnitude_sq, &sectors, w, h, squared_threshold(low), squared_threshold(high));
    let edges = hysteresis(classes, w, h);
    let edges = GrayImage::from_raw(width, height, edges).ok_or(VisionError::EmptyImage { width, height })?;
    Ok(CannyEdges { edges, low, high })
}

fn validate(config: &CannyConfig) -> Result<(), VisionError> {
    let invalid =
        |name, value: f32, reason| Err(VisionError::InvalidParameter { name, value: f64::from(value), reason });
    if !(config.sigma > 0.0 && config.sigma <= 16.0) {
        return invalid("sigma", config.sigma, "must be in (0, 16] px");
    }
    match config.thresholds {
        CannyThresholds::Fixed { low, high } => {
            if !(low >= 0.0 && low.is_finite()) {
                return invalid("low", low, "must be finite and >= 0");
            }
            if !(high >= low && high.is_finite()) {
                return invalid("high", high, "must be finite and >= low");
            }
        }
        CannyThresholds::Auto { non_edge_fraction, low_ratio } => {
            if !(non_edge_fraction > 0.0 && non_edge_fraction < 1.0) {
                return invalid("non_edge_fraction", non_edge_fraction, "must be in (0, 1)");
            }
            if !(low_ratio > 0.0 && low_ratio <= 1.0) {
                return invalid("low_ratio", low_ratio, "must be in (0, 1]");
            }
        }
    }
    Ok(())
}

/// imageproc's Gaussian kernel (radius `⌈2σ⌉`, normalized samples of the density) rounded to
/// weights summing to [`KERNEL_ONE`]; the rounding remainder goes to the centre weight.
fn gaussian_kernel_q8(sigma: f32) -> Vec<u32> {
    let radius = (2.0 * sigma).ceil() as usize;
    let density: Vec<f64> = (0..=2 * radius)
        .map(|i| {
            let d = i as f64 - radius as f64;
            (-d * d / (2.0 * f64::from(sigma) * f64::from(sigma))).exp()
        })
        .collect();
    let total: f64 = density.iter().sum();
    let mut kernel: Vec<u32> = density.iter().map(|v| (v / total * f64::from(KERNEL_ONE)).round() as u32).collect();
    let side: u32 = kernel.iter().enumerate().filter(|&(i, _)| i != radius).map(|(_, w)| w).sum();
    kernel[radius] = KERNEL_ONE - side;
    kernel
}

/// Separable Gaussian with replicated borders: 8-bit input, output in 1/16 grey level.
fn gaussian_blur(pixels: &[u8], w: usize, h: usize, kernel: &[u32]) -> Vec<u16> {
    let radius = kernel.len() / 2;
    // Horizontal pass: sums of weights × levels are at most 255 · 256, a u16.
    let mut horizontal = vec![0u16; w * h];
    horizontal.par_chunks_mut(w * ROWS_PER_TASK).enumerate().for_each(|(chunk, out_rows)| {
        let mut padded = vec![0u8; w + 2 * radius];
        for (r, out) in out_rows.chunks_exact_mut(w).enumerate() {
            let row = &pixels[(chunk * ROWS_PER_TASK + r) * w..][..w];
            padded[..radius].fill(row[0]);
            padded[radius..radius + w].copy_from_slice(row);
            padded[radius + w..].fill(row[w - 1]);
            out.fill(0);
            for (k, &weight) in kernel.iter().enumerate() {
                let weight = weight as u16;
                for (o, &p) in out.iter_mut().zip(&padded[k..k + w]) {
                    *o += weight * u16::from(p);
                }
            }
        }
    });
    // Vertical pass: u32 sums, rounded to 1/16 level.
    let shift = 16 - BLUR_FRACTION_BITS;
    let mut blurred = vec![0u16; w * h];
    blurred.par_chunks_mut(w * ROWS_PER_TASK).enumerate().for_each(|(chunk, out_rows)| {
        let mut acc = vec![0u32; w];
        for (r, out) in out_rows.chunks_exact_mut(w).enumerate() {
            let y = chunk * ROWS_PER_TASK + r;
            acc.fill(1 << (shift - 1));
            for (k, &weight) in kernel.iter().enumerate() {
                let source = (y + k).saturating_sub(radius).min(h - 1);
                for (a, &p) in acc.iter_mut().zip(&horizontal[source * w..][..w]) {
                    *a += weight * u32::from(p);
                }
            }
            for (o, &a) in out.iter_mut().zip(&acc) {
                *o = (a >> shift) as u16;
            }
        }
    });
    blurred
}

/// Sobel gradient of the smoothed image (replicated borders): squared magnitude, in
/// (1/16 level)², and direction sector per pixel (0: horizontal gradient, 1: 45°, 2: vertical,
/// 3: 135°, angles in image axes, y down).
fn sobel(blurred: &[u16], w: usize, h: usize) -> (Vec<u32>, Vec<u8>) {
    let mut magnitude_sq = vec![0u32; w * h];
    let mut sectors = vec![0u8; w * h];
    magnitude_sq.par_chunks_mut(w * ROWS_PER_TASK).zip(sectors.par_chunks_mut(w * ROWS_PER_TASK)).enumerate().for_each(
        |(chunk, (mag_rows, sector_rows))| {
            // Column sums [1 2 1]ᵀ and differences [-1 0 1]ᵀ of the row, padded by one column each side.
            let mut smooth = vec![0i32; w + 2];
            let mut diff = vec![0i32; w + 2];
            for (r, (mag, sector)) in mag_rows.chunks_exact_mut(w).zip(sector_rows.chunks_exact_mut(w)).enumerate() {
                let y = chunk * ROWS_PER_TASK + r;
                let above = &blurred[y.saturating_sub(1) * w..][..w];
                let centre = &blurred[y * w..][..w];
                let below = &blurred[(y + 1).min(h - 1) * w..][..w];
                for x in 0..w {
                    let (a, c, b) = (i32::from(above[x]), i32::from(centre[x]), i32::from(below[x]));
                    smooth[x + 1] = a + 2 * c + b;
                    diff[x + 1] = b - a;
                }
                (smooth[0], diff[0]) = (smooth[1], diff[1]);
                (smooth[w + 1], diff[w + 1]) = (smooth[w], diff[w]);
                for x in 0..w {
                    let gx = smooth[x + 2] - smooth[x];
                    let gy = diff[x] + 2 * diff[x + 1] + diff[x + 2];
                    mag[x] = (gx * gx + gy * gy) as u32;
                    sector[x] = direction_sector(gx, gy);
                }
            }
        },
    );
    (magnitude_sq, sectors)
}

/// The 45° sector of the gradient direction, as imageproc rounds `atan2(gy, gx)` modulo 180°:
/// 0 below 22.5°, 1 below 67.5°, 2 below 112.5°, 3 below 157.5°, then 0 again.
#[inline]
fn direction_sector(gx: i32, gy: i32) -> u8 {
    let (ax, ay) = (i64::from(gx.abs()), i64::from(gy.abs()));
    if ay << 15 < ax * TAN_22_5_Q15 {
        0
    } else if ay * TAN_22_5_Q15 >= ax << 15 {
        2
    } else if (gx > 0) == (gy > 0) {
        1
    } else {
        3
    }
}

/// A threshold in Sobel magnitude units as the least squared magnitude, in the smoothed
/// image's (1/16 level)², that reaches it.
fn squared_threshold(threshold: f32) -> u64 {
    let scale = f64::from(1u32 << BLUR_FRACTION_BITS);
    (f64::from(threshold) * scale).powi(2).ceil() as u64
}

/// The magnitude (Sobel units) below which `fraction` of the pixels lie, from a histogram at
/// the smoothed image's resolution (1/16 unit).
fn magnitude_quantile(magnitude_sq: &[u32], fraction: f32) -> f32 {
    let bin = |m2: u32| f64::from(m2).sqrt() as usize;
    let bins = bin(magnitude_sq.iter().copied().max().unwrap_or(0)) + 2;
    let mut histogram = vec![0u32; bins];
    for &m2 in magnitude_sq {
        histogram[bin(m2)] += 1;
    }
    let wanted = (f64::from(fraction) * magnitude_sq.len() as f64).ceil() as u64;
    let mut below = 0u64;
    for (value, &count) in histogram.iter().enumerate() {
        below += u64::from(count);
        if below >= wanted {
            return (value + 1) as f32 / (1u32 << BLUR_FRACTION_BITS) as f32;
        }
    }
    (bins as f32) / (1u32 << BLUR_FRACTION_BITS) as f32
}

/// Pixel classes after non-maximum suppression.
const NOT_EDGE: u8 = 0;
const WEAK: u8 = 1;
const STRONG: u8 = 2;
const EDGE: u8 = 255;

/// Keeps the local maxima across the edge and classifies them against the squared
/// thresholds; border pixels are [`NOT_EDGE`].
fn non_maximum_suppression(magnitude_sq: &[u32], sectors: &[u8], w: usize, h: usize, low: u64, high: u64) -> Vec<u8> {
    let mut classes = vec![NOT_EDGE; w * h];
    classes.par_chunks_mut(w).enumerate().skip(1).take(h - 2).for_each(|(y, out)| {
        let row = y * w;
        for (x, class) in out.iter_mut().enumerate().take(w - 1).skip(1) {
            let i = row + x;
            let m = magnitude_sq[i];
            if u64::from(m) < low {
                continue;
            }
            // The neighbour before (strictly below m) and after (at most m) across the edge.
            let (before, after) = match sectors[i] {
                0 => (i - 1, i + 1),
                1 => (i - w - 1, i + w + 1),
                2 => (i - w, i + w),
                _ => (i - w + 1, i + w - 1),
            };
            if m > magnitude_sq[before] && m >= magnitude_sq[after] {
                *class = if u64::from(m) >= high { STRONG } else { WEAK };
            }
        }
    });
    classes
}

/// Grows edges from the strong pixels through 8-connected weak ones; returns 0/255 pixels.
fn hysteresis(mut classes: Vec<u8>, w: usize, h: usize) -> Vec<u8> {
    let mut stack = Vec::new();
    for start in w..w * (h - 1) {
        if classes[start] != STRONG {
            continue;
        }
        classes[start] = EDGE;
        stack.push(start);
        while let Some(i) = stack.pop() {
            for n in [i - w - 1, i - w, i - w + 1, i - 1, i + 1, i + w - 1, i + w, i + w + 1] {
                if classes[n] == WEAK || classes[n] == STRONG {
                    classes[n] = EDGE;
                    stack.push(n);
                }
            }
        }
    }
    for c in &mut classes {
        if *c != EDGE {
            *c = 0;
        }
    }
    classes
}
