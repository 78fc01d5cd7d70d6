//! RGB → HSV conversion and hue-band colour segmentation to a binary mask.
//!
//! Follows seed paper 000, Fig. 16: red lid marks are isolated by converting to HSV (robust
//! against strong lighting) and keeping pixels whose hue lies in a red band, then binarised for
//! the feature stage. Red wraps around hue 0°, so [`HsvSegmentation::red`] has two bands,
//! `[0°, 10°]` and `[340°, 360°)`. Hue is in degrees `[0, 360)`, saturation and value in `[0, 1]`
//! (OpenCV's 8-bit HSV halves the hue to `0..180` and scales S, V to `0..255`: divide its
//! thresholds accordingly). imageproc has no HSV, hence this module.

use super::ensure_not_empty;
use crate::VisionError;
use image::{GrayImage, RgbImage};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// A colour in HSV: hue in degrees `[0, 360)`, saturation and value in `[0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hsv {
    /// Hue, degrees in `[0, 360)`; 0 for greys.
    pub h: f32,
    /// Saturation `(max − min) / max`, 0 for greys and black.
    pub s: f32,
    /// Value `max(R, G, B) / 255`.
    pub v: f32,
}

/// Converts one 8-bit RGB colour to HSV (the hexcone model, as OpenCV `COLOR_RGB2HSV_FULL`
/// before quantisation).
pub fn rgb_to_hsv(rgb: [u8; 3]) -> Hsv {
    let [r, g, b] = rgb.map(f32::from);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let delta = max - min;
    let v = max / 255.0;
    if max <= 0.0 {
        return Hsv { h: 0.0, s: 0.0, v };
    }
    let s = delta / max;
    if delta <= 0.0 {
        return Hsv { h: 0.0, s, v };
    }
    let h = if max == r {
        60.0 * (g - b) / delta
    } else if max == g {
        60.0 * (b - r) / delta + 120.0
    } else {
        60.0 * (r - g) / delta + 240.0
    };
    let h = if h < 0.0 { h + 360.0 } else { h };
    Hsv { h: if h >= 360.0 { h - 360.0 } else { h }, s, v }
}

/// A closed hue interval `[min_deg, max_deg]` with `0 ≤ min_deg ≤ max_deg ≤ 360`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HueBand {
    /// Lower hue bound, degrees.
    pub min_deg: f32,
    /// Upper hue bound, degrees.
    pub max_deg: f32,
}

/// Which pixels [`segment_hsv`] keeps: hue in any band, saturation and value at least the minima.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HsvSegmentation {
    /// Accepted hue bands (a pixel in any of them passes).
    pub hue_bands: Vec<HueBand>,
    /// Minimum saturation in `[0, 1]` (rejects greys and washed-out highlights).
    pub min_saturation: f32,
    /// Minimum value in `[0, 1]` (rejects dark pixels whose hue is noise).
    pub min_value: f32,
}

impl HsvSegmentation {
    /// Red marks: hue in `[0°, 10°] ∪ [340°, 360°]`, S ≥ 0.4, V ≥ 0.2 (OpenCV 8-bit equivalents:
    /// H ≤ 5 or H ≥ 170, S ≥ 102, V ≥ 51).
    pub fn red() -> Self {
        Self {
            hue_bands: vec![HueBand { min_deg: 0.0, max_deg: 10.0 }, HueBand { min_deg: 340.0, max_deg: 360.0 }],
            min_saturation: 0.4,
            min_value: 0.2,
        }
    }

    /// Whether one colour passes.
    pub fn accepts(&self, hsv: Hsv) -> bool {
        hsv.s >= self.min_saturation
            && hsv.v >= self.min_value
            && self.hue_bands.iter().any(|b| hsv.h >= b.min_deg && hsv.h <= b.max_deg)
    }

    fn validate(&self) -> Result<(), VisionError> {
        for b in &self.hue_bands {
            for value in [b.min_deg, b.max_deg] {
                if !(0.0..=360.0).contains(&value) {
                    return Err(VisionError::InvalidParameter {
                        name: "hue_band",
                        value: f64::from(value),
                        reason: "hue bounds must be in [0, 360] degrees",
                    });
                }
            }
            if b.min_deg > b.max_deg {
                return Err(VisionError::InvalidParameter {
                    name: "hue_band.min_deg",
                    value: f64::from(b.min_deg),
                    reason: "must not exceed max_deg (split a wrapping band in two)",
                });
            }
        }
        for (name, value) in [("min_saturation", self.min_saturation), ("min_value", self.min_value)] {
            if !(0.0..=1.0).contains(&value) {
                return Err(VisionError::InvalidParameter {
                    name,
                    value: f64::from(value),
                    reason: "must be in [0, 1]",
                });
            }
        }
        Ok(())
    }
}

impl Default for HsvSegmentation {
    fn default() -> Self {
        Self::red()
    }
}

/// Binary mask (255 = accepted, 0 = rejected) of the pixels that `segmentation` accepts.
pub fn segment_hsv(image: &RgbImage, segmentation: &HsvSegmentation) -> Result<GrayImage, VisionError> {
    let (width, height) = image.dimensions();
    ensure_not_empty(width, height)?;
    segmentation.validate()?;
    let mut out = GrayImage::new(width, height);
    let w = width as usize;
    let src: &[u8] = image.as_raw();
    let dst: &mut [u8] = &mut out;
    dst.par_chunks_mut(w).zip(src.par_chunks(3 * w)).for_each(|(row_out, row_in)| {
        for (o, px) in row_out.iter_mut().zip(row_in.chunks_exact(3)) {
            let hsv = rgb_to_hsv([px[0], px[1], px[2]]);
            *o = if segmentation.accepts(hsv) { 255 } else { 0 };
        }
    });
    Ok(out)
}
