//! Depth sensor encodings and depth images in metres.
//!
//! * Kinect v1 raw 11-bit disparity → metres by seed 003 Eq. 1,
//!   `d_m = 0.1236 · tan(d_k / 2842.5 + 1.1863)`, and its inverse
//!   `d_k = 2842.5 · (atan(d_m / 0.1236) − 1.1863)` ([`crate::depth_noise::KinectV1Noise`] holds
//!   the formulas).
//! * NYU Depth v2 raw disparity: `d_m = 351.3 / (1092.5 − raw)`.
//! * Scaled unsigned 16-bit (TUM: 1/5000 m per unit; BOP and Kinect v2: millimetres).
//! * SUN RGB-D's bit-rotated millimetres: `mm = (v >> 3) | (v << 13)`.
//!
//! Raw 0, the 11-bit saturation value 2047, non-finite results and depths outside the sensor's
//! valid range are *invalid* — stored as NaN in [`DepthImage`] and reported as `None` — never 0 m.

use crate::GeometryError;
use crate::depth_noise::KinectV1Noise;
use serde::{Deserialize, Serialize};

/// How a 16-bit depth sample encodes distance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DepthEncoding {
    /// Kinect v1 raw 11-bit disparity (seed 003 Eq. 1).
    KinectV1Raw,
    /// NYU Depth v2 raw disparity, `351.3 / (1092.5 − raw)`.
    NyuDisparity,
    /// Linear: `metres = value × metres_per_unit` (TUM 0.0002, millimetres 0.001).
    Scaled {
        /// Metres per count.
        metres_per_unit: f64,
    },
    /// SUN RGB-D bit-rotated millimetres.
    SunBitRotatedMm,
}

/// Raw Kinect v1 value that marks "no reading".
pub const KINECT_V1_INVALID: u16 = 2047;

impl DepthEncoding {
    /// Millimetres, as BOP depth PNGs and the Kinect v2 SDK store them.
    pub const MILLIMETRES: Self = Self::Scaled { metres_per_unit: 0.001 };
    /// TUM RGB-D: 5000 counts per metre.
    pub const TUM: Self = Self::Scaled { metres_per_unit: 1.0 / 5000.0 };

    /// Checks the encoding's figure: a scaled encoding needs a finite, positive count between a
    /// micrometre and a metre (TUM uses 0.2 mm, Kinect v2 1 mm).
    pub fn validate(&self) -> Result<(), GeometryError> {
        match *self {
            Self::Scaled { metres_per_unit } if !(1e-6..=1.0).contains(&metres_per_unit) => {
                Err(GeometryError::InvalidDepth(format!(
                    "metres_per_unit = {metres_per_unit} (a depth count is 1e-6 to 1 m)"
                )))
            }
            _ => Ok(()),
        }
    }

    /// Distance in metres for a raw value, `None` when the value means "no reading".
    pub fn decode(&self, raw: u16) -> Option<f64> {
        if raw == 0 {
            return None;
        }
        let metres = match *self {
            Self::KinectV1Raw => {
                if raw >= KINECT_V1_INVALID {
                    return None;
                }
                KinectV1Noise::depth_m(raw as f64)
            }
            Self::NyuDisparity => {
                if raw >= KINECT_V1_INVALID {
                    return None;
                }
                351.3 / (1092.5 - raw as f64)
            }
            Self::Scaled { metres_per_unit } => raw as f64 * metres_per_unit,
            Self::SunBitRotatedMm => raw.rotate_right(3) as f64 * 0.001,
        };
        (metres.is_finite() && metres > 0.0).then_some(metres)
    }

    /// Raw value for a distance (the inverse of [`DepthEncoding::decode`], rounded to the nearest
    /// count); `None` when the distance cannot be encoded.
    pub fn encode(&self, metres: f64) -> Option<u16> {
        if !(metres.is_finite() && metres > 0.0) {
            return None;
        }
        let raw = match *self {
            Self::KinectV1Raw => KinectV1Noise::disparity(metres),
            Self::NyuDisparity => 1092.5 - 351.3 / metres,
            Self::Scaled { metres_per_unit } => metres / metres_per_unit,
            Self::SunBitRotatedMm => {
                let mm = (metres * 1000.0).round();
                return (1.0..=8191.0).contains(&mm).then(|| (mm as u16).rotate_left(3));
            }
        };
        let rounded = raw.round();
        let limit = match self {
            Self::KinectV1Raw | Self::NyuDisparity => KINECT_V1_INVALID as f64 - 1.0,
            _ => u16::MAX as f64,
        };
        (rounded >= 1.0 && rounded <= limit).then_some(rounded as u16)
    }
}

/// The distances a sensor measures reliably; readings outside are invalid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthRange {
    /// Nearest valid distance, metres.
    pub min_m: f64,
    /// Farthest valid distance, metres.
    pub max_m: f64,
}

impl DepthRange {
    /// Kinect v1 (structured light) operating range, 0.8–4 m (Microsoft's default mode).
    pub const KINECT_V1: Self = Self { min_m: 0.8, max_m: 4.0 };
    /// Kinect v2 (time of flight): nothing below 0.5 m, up to 4.5 m.
    pub const KINECT_V2: Self = Self { min_m: 0.5, max_m: 4.5 };
    /// Any positive distance.
    pub const ANY: Self = Self { min_m: f64::MIN_POSITIVE, max_m: f64::MAX };

    /// Checks the range: not NaN, `0 ≤ min_m < max_m`.
    pub fn validate(&self) -> Result<(), GeometryError> {
        if self.min_m >= 0.0 && self.max_m > self.min_m {
            Ok(())
        } else {
            Err(GeometryError::InvalidDepth(format!(
                "depth_range min_m = {} max_m = {} (needs 0 ≤ min_m < max_m)",
                self.min_m, self.max_m
            )))
        }
    }

    /// True when `metres` lies inside the range.
    pub fn contains(&self, metres: f64) -> bool {
        metres >= self.min_m && metres <= self.max_m
    }
}

/// A depth image in metres along the optical axis; NaN marks invalid pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    width: u32,
    height: u32,
    metres: Vec<f32>,
}

/// `SizeMismatch` unless `found` values fill a `width` × `height` image.
fn check_size(what: &'static str, width: u32, height: u32, found: usize) -> Result<(), GeometryError> {
    let expected = width as usize * height as usize;
    if found == expected { Ok(()) } else { Err(GeometryError::SizeMismatch { what, width, height, expected, found }) }
}

impl DepthImage {
    /// Wraps depths in metres (NaN or non-positive = invalid), checking the size.
    pub fn new(width: u32, height: u32, mut metres: Vec<f32>) -> Result<Self, GeometryError> {
        check_size("depth image", width, height, metres.len())?;
        for value in &mut metres {
            if !(value.is_finite() && *value > 0.0) {
                *value = f32::NAN;
            }
        }
        Ok(Self { width, height, metres })
    }

    /// Decodes raw 16-bit samples; values outside `range` become invalid.
    pub fn from_raw(
        width: u32,
        height: u32,
        raw: &[u16],
        encoding: DepthEncoding,
        range: DepthRange,
    ) -> Result<Self, GeometryError> {
        check_size("raw depth image", width, height, raw.len())?;
        let metres = raw
            .iter()
            .map(|&r| match encoding.decode(r) {
                Some(m) if range.contains(m) => m as f32,
                _ => f32::NAN,
            })
            .collect();
        Ok(Self { width, height, metres })
    }

    /// Encodes back to raw 16-bit samples (invalid → 0).
    pub fn to_raw(&self, encoding: DepthEncoding) -> Vec<u16> {
        self.metres.iter().map(|&m| if m.is_nan() { 0 } else { encoding.encode(m as f64).unwrap_or(0) }).collect()
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Row-major depths (NaN = invalid).
    pub fn as_slice(&self) -> &[f32] {
        &self.metres
    }

    /// Mutable row-major depths (NaN = invalid).
    pub fn as_mut_slice(&mut self) -> &mut [f32] {
        &mut self.metres
    }

    /// Depth at a pixel, `None` when invalid or outside the image.
    pub fn get(&self, u: u32, v: u32) -> Option<f32> {
        if u >= self.width || v >= self.height {
            return None;
        }
        let z = self.metres[v as usize * self.width as usize + u as usize];
        (!z.is_nan()).then_some(z)
    }

    /// Fraction of pixels without a valid reading.
    pub fn invalid_fraction(&self) -> f64 {
        let invalid = self.metres.iter().filter(|z| z.is_nan()).count();
        invalid as f64 / self.metres.len().max(1) as f64
    }

    /// Valid depths, sorted, for statistics.
    pub fn sorted_valid(&self) -> Vec<f32> {
        let mut valid: Vec<f32> = self.metres.iter().copied().filter(|z| !z.is_nan()).collect();
        valid.sort_by(f32::total_cmp);
        valid
    }
}
