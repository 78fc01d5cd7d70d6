//! The contrast profile along a blob's major axis, seed paper 002 Eq. 3.1:
//! `DIFF_k = |C_MP^k − C_CP|`, the absolute difference between the contrast value `C_MP^k` of
//! the k-th middle point and `C_CP` of the centroid. The paper reads the contrast in the blue
//! band of the RGB image; here it is any grey image the caller chooses (the blue channel, the HSV
//! band mask, a grey frame).
//!
//! The middle points divide the major axis (length `L`, through the centroid `c` along the unit
//! vector `u` of [`Blob::major_axis_direction`]) into `k` equal parts and sit at their middles:
//! `MP_i = c + ((2i + 1) / k − 1) · (L / 2) · u`, `i = 0 … k − 1`, ordered from the `−u` end to
//! the `+u` end (for odd `k` the middle one is the centroid). Values are read bilinearly at the
//! points (pixel centres at integer coordinates). `L` is the equivalent ellipse's axis
//! ([`Blob::major_axis_length`]), which for a bar-shaped object is `2/√3 ≈ 1.155` times the
//! bar's length: from `k ≥ 8` the outermost points fall just beyond the bar's ends.

use super::moments::Blob;
use crate::VisionError;
use crate::photometric::bilinear;
use image::GrayImage;

/// The contrast at the centroid and at the `k` middle points, and Eq. 3.1's differences.
#[derive(Debug, Clone, PartialEq)]
pub struct ContrastProfile {
    /// `C_CP`: the contrast value at the centroid.
    pub centroid_value: f64,
    /// The middle points `(x, y)`, px, from the `−u` end to the `+u` end of the major axis.
    pub points: Vec<[f64; 2]>,
    /// `C_MP^k` at each point.
    pub values: Vec<f64>,
    /// `DIFF_k = |C_MP^k − C_CP|` at each point.
    pub diffs: Vec<f64>,
}

impl ContrastProfile {
    /// Index of the largest `DIFF_k` (the first on ties): where the paper puts the point of
    /// interest.
    pub fn strongest(&self) -> Option<usize> {
        self.diffs
            .iter()
            .enumerate()
            .fold(None, |best: Option<(usize, f64)>, (i, &d)| match best {
                Some((_, b)) if b >= d => best,
                _ => Some((i, d)),
            })
            .map(|(i, _)| i)
    }
}

/// Reads the contrast profile of `blob` on `image` at `k` middle points (module documentation).
///
/// Fails when `k` is 0 or when a point falls outside the image (bilinear reads need the pixel
/// to its right and below: keep blobs off the last row and column, e.g. with
/// [`super::BlobFilter::drop_border`]).
pub fn contrast_profile(image: &GrayImage, blob: &Blob, k: usize) -> Result<ContrastProfile, VisionError> {
    if k == 0 {
        return Err(VisionError::InvalidParameter { name: "k", value: 0.0, reason: "needs at least one middle point" });
    }
    let read = |x: f64, y: f64| {
        bilinear(image, x, y).ok_or(VisionError::PointOutsideImage {
            x,
            y,
            width: image.width(),
            height: image.height(),
        })
    };
    let centroid_value = read(blob.centroid_x, blob.centroid_y)?;
    let [ux, uy] = blob.major_axis_direction();
    let half = 0.5 * blob.major_axis_length;
    let points: Vec<[f64; 2]> = (0..k)
        .map(|i| {
            let t = ((2 * i + 1) as f64 / k as f64 - 1.0) * half;
            [blob.centroid_x + t * ux, blob.centroid_y + t * uy]
        })
        .collect();
    let values = points.iter().map(|&[x, y]| read(x, y)).collect::<Result<Vec<_>, _>>()?;
    let diffs = values.iter().map(|v| (v - centroid_value).abs()).collect();
    Ok(ContrastProfile { centroid_value, points, values, diffs })
}
