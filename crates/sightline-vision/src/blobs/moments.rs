//! Region moments of a blob and the ellipse with the same second moments, in scikit-image's
//! `regionprops` convention, with the conversion to MATLAB's `regionprops`.
//!
//! From the raw sums `N = Σ1`, `Σx`, `Σy`, `Σx²`, `Σy²`, `Σxy` over the blob's pixel centres
//! (kept exactly in integers, so the result does not depend on where in the image the blob is):
//!
//! * centroid `(x̄, ȳ) = (Σx / N, Σy / N)`;
//! * normalised central moments `σxx = Σ(x − x̄)² / N`, `σyy`, `σxy` likewise;
//! * the eigenvalues `λ1 ≥ λ2` of `[[σxx, σxy], [σxy, σyy]]`; the major and minor axis lengths
//!   `4·√λ1` and `4·√λ2` (the ellipse with the region's second moments), eccentricity
//!   `√(1 − λ2 / λ1)`;
//! * orientation `θ = ½·atan2(2σxy, σyy − σxx)` (scikit-image: the angle between the row axis —
//!   image *down* — and the major axis, in `[−π/2, π/2]`, positive towards +x; when
//!   `σxx = σyy` it is `+π/4` for `σxy > 0` and `−π/4` otherwise, as scikit-image's
//!   `orientation`). The major axis points along `(sin θ, cos θ)` in `(x, y)`.
//!
//! # Conventions, side by side
//!
//! | | scikit-image ([`Blob`]) | MATLAB ([`MatlabRegionProps`]) |
//! | --- | --- | --- |
//! | pixel centres | integers, first pixel `(0, 0)` (also this crate's) | integers, first pixel `(1, 1)` |
//! | centroid | `(row, col)` (here stored as `x` = col, `y` = row) | `[x y]`, each +1 |
//! | bounding box | `(min_row, min_col, max_row, max_col)`, max exclusive ([`Rect`]) | `[x y w h]`, corner at the pixel edge `min + 0.5` |
//! | second moments | `σ` as above | `σ + 1/12` (each pixel a unit square, not a point) |
//! | axis lengths | `4·√λ` | `4·√(λ + 1/12)` |
//! | orientation | `θ` rad from the row axis (down), `[−π/2, π/2]` | degrees from the x axis, counter-clockwise *as displayed* (y up), `(−90°, 90°]` |
//!
//! so MATLAB's orientation is `θ − 90°` brought into `(−90°, 90°]` (the axis has no sign). For a
//! region with `σxx = σyy` and `σxy = 0` (a disc) neither has an orientation: scikit-image says
//! `−π/4`, MATLAB `0°`; [`Blob::to_matlab`] returns MATLAB's `0°` there. The belt simulator's
//! `orientation_deg` ground truth is in MATLAB's convention.

use crate::preprocess::Rect;
use std::f64::consts::FRAC_PI_4;

/// Exact raw moment sums of a set of pixel centres; [`MomentSums::add_run`] adds a horizontal
/// run in O(1) with the closed forms of `Σx` and `Σx²` over consecutive integers.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct MomentSums {
    count: u64,
    sum_x: u64,
    sum_y: u64,
    sum_xx: u128,
    sum_yy: u128,
    sum_xy: u128,
    min_x: u32,
    min_y: u32,
    max_x: u32,
    max_y: u32,
}

/// `Σ_{i=0}^{m−1} i²`.
fn sum_squares_below(m: u64) -> u128 {
    let m = u128::from(m);
    if m == 0 { 0 } else { (m - 1) * m * (2 * m - 1) / 6 }
}

impl MomentSums {
    /// Adds the pixels `x0..x1` of row `y` (`x0 < x1`).
    pub(crate) fn add_run(&mut self, y: u32, x0: u32, x1: u32) {
        let n = u64::from(x1 - x0);
        let sum_x = (u64::from(x0) + u64::from(x1) - 1) * n / 2;
        let sum_xx = sum_squares_below(u64::from(x1)) - sum_squares_below(u64::from(x0));
        let yy = u64::from(y);
        if self.count == 0 {
            (self.min_x, self.min_y, self.max_x, self.max_y) = (x0, y, x1 - 1, y);
        } else {
            self.min_x = self.min_x.min(x0);
            self.max_x = self.max_x.max(x1 - 1);
            self.min_y = self.min_y.min(y);
            self.max_y = self.max_y.max(y);
        }
        self.count += n;
        self.sum_x += sum_x;
        self.sum_y += n * yy;
        self.sum_xx += sum_xx;
        self.sum_yy += u128::from(n) * u128::from(yy * yy);
        self.sum_xy += u128::from(sum_x) * u128::from(yy);
    }

    /// The blob's properties; `None` for an empty set.
    pub(crate) fn to_blob(self, label: u32) -> Option<Blob> {
        if self.count == 0 {
            return None;
        }
        let n = i128::from(self.count);
        let (sx, sy) = (i128::from(self.sum_x), i128::from(self.sum_y));
        // N²·σ exactly in i128: coordinates are below 2^20 and N below 2^40 (`label_components`
        // refuses larger images), so every product stays below 2^120.
        let central = |sum_sq: u128, a: i128, b: i128| (sum_sq as i128) * n - a * b;
        let n2 = (self.count as f64) * (self.count as f64);
        let sigma_xx = central(self.sum_xx, sx, sx) as f64 / n2;
        let sigma_yy = central(self.sum_yy, sy, sy) as f64 / n2;
        let sigma_xy = central(self.sum_xy, sx, sy) as f64 / n2;
        let (lambda_major, lambda_minor) = eigenvalues(sigma_xx, sigma_yy, sigma_xy);
        let orientation_rad = if sigma_yy == sigma_xx {
            if sigma_xy > 0.0 { FRAC_PI_4 } else { -FRAC_PI_4 }
        } else {
            0.5 * (2.0 * sigma_xy).atan2(sigma_yy - sigma_xx)
        };
        Some(Blob {
            label,
            area: self.count,
            centroid_x: self.sum_x as f64 / self.count as f64,
            centroid_y: self.sum_y as f64 / self.count as f64,
            bbox: Rect {
                x: self.min_x,
                y: self.min_y,
                width: self.max_x - self.min_x + 1,
                height: self.max_y - self.min_y + 1,
            },
            sigma_xx,
            sigma_yy,
            sigma_xy,
            orientation_rad,
            major_axis_length: 4.0 * lambda_major.sqrt(),
            minor_axis_length: 4.0 * lambda_minor.sqrt(),
            eccentricity: eccentricity(lambda_major, lambda_minor),
        })
    }
}

/// Eigenvalues `(λ1, λ2)`, `λ1 ≥ λ2 ≥ 0`, of the symmetric `[[a, c], [c, b]]` (clamped at 0
/// against rounding).
fn eigenvalues(a: f64, b: f64, c: f64) -> (f64, f64) {
    let mean = 0.5 * (a + b);
    let radius = (0.25 * (a - b) * (a - b) + c * c).sqrt();
    ((mean + radius).max(0.0), (mean - radius).max(0.0))
}

/// `√(1 − λ2 / λ1)`, 0 for a single pixel (`λ1 = 0`).
fn eccentricity(lambda_major: f64, lambda_minor: f64) -> f64 {
    if lambda_major > 0.0 { (1.0 - lambda_minor / lambda_major).max(0.0).sqrt() } else { 0.0 }
}

/// One connected region with its moments, in scikit-image's `regionprops` convention (module
/// documentation); coordinates in pixels of the image it was found in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blob {
    /// Label, from 1, in raster order of the region's first pixel (scikit-image's `label`
    /// numbering; after a split, in the order the pieces were produced).
    pub label: u32,
    /// Number of pixels.
    pub area: u64,
    /// Centroid column (scikit-image `centroid[1]`), px.
    pub centroid_x: f64,
    /// Centroid row (scikit-image `centroid[0]`), px.
    pub centroid_y: f64,
    /// Bounding box: columns `x..x + width`, rows `y..y + height` (scikit-image `bbox`).
    pub bbox: Rect,
    /// `Σ(x − x̄)² / N`, px².
    pub sigma_xx: f64,
    /// `Σ(y − ȳ)² / N`, px².
    pub sigma_yy: f64,
    /// `Σ(x − x̄)(y − ȳ) / N`, px².
    pub sigma_xy: f64,
    /// Angle from the row axis (image down) to the major axis, positive towards +x, radians in
    /// `[−π/2, π/2]` (scikit-image `orientation`).
    pub orientation_rad: f64,
    /// `4·√λ1`, px (scikit-image `axis_major_length`).
    pub major_axis_length: f64,
    /// `4·√λ2`, px (scikit-image `axis_minor_length`).
    pub minor_axis_length: f64,
    /// `√(1 − λ2 / λ1)` (scikit-image `eccentricity`).
    pub eccentricity: f64,
}

/// The same region in MATLAB's `regionprops` convention (module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatlabRegionProps {
    /// `Area`, pixels.
    pub area: u64,
    /// `Centroid` `[x y]`, 1-based.
    pub centroid: [f64; 2],
    /// `BoundingBox` `[x y width height]`, corner at the pixel edge (1-based pixel centres).
    pub bounding_box: [f64; 4],
    /// `MajorAxisLength`, px.
    pub major_axis_length: f64,
    /// `MinorAxisLength`, px.
    pub minor_axis_length: f64,
    /// `Eccentricity`.
    pub eccentricity: f64,
    /// `Orientation`: degrees from the x axis to the major axis, counter-clockwise as displayed,
    /// in `(−90°, 90°]`.
    pub orientation_deg: f64,
}

impl Blob {
    /// Unit vector `(x, y)` along the major axis: `(sin θ, cos θ)`.
    pub fn major_axis_direction(&self) -> [f64; 2] {
        let (s, c) = self.orientation_rad.sin_cos();
        [s, c]
    }

    /// The properties as MATLAB's `regionprops` reports them for the same pixels.
    pub fn to_matlab(&self) -> MatlabRegionProps {
        const PIXEL_SQUARE: f64 = 1.0 / 12.0;
        let (xx, yy) = (self.sigma_xx + PIXEL_SQUARE, self.sigma_yy + PIXEL_SQUARE);
        let (lambda_major, lambda_minor) = eigenvalues(xx, yy, self.sigma_xy);
        let orientation_deg = if self.sigma_xx == self.sigma_yy && self.sigma_xy == 0.0 {
            0.0
        } else {
            let deg = self.orientation_rad.to_degrees() - 90.0;
            if deg <= -90.0 { deg + 180.0 } else { deg }
        };
        MatlabRegionProps {
            area: self.area,
            centroid: [self.centroid_x + 1.0, self.centroid_y + 1.0],
            bounding_box: [
                f64::from(self.bbox.x) + 0.5,
                f64::from(self.bbox.y) + 0.5,
                f64::from(self.bbox.width),
                f64::from(self.bbox.height),
            ],
            major_axis_length: 4.0 * lambda_major.sqrt(),
            minor_axis_length: 4.0 * lambda_minor.sqrt(),
            eccentricity: eccentricity(lambda_major, lambda_minor),
            orientation_deg,
        }
    }
}
