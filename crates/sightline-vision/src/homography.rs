//! Plane-to-plane homographies: normalized DLT (Hartley & Zisserman, *Multiple View Geometry*,
//! 2nd ed., Alg. 4.2, with the isotropic normalisation of §4.4.4), a RANSAC [`Estimator`] for
//! the workspace's one seeded engine, and geometric sanity checks of a projected rectangle that
//! later stages use as acceptance gates.
//!
//! * Minimal fit (4 points): the normalized 8x8 system with `h₃₃ = 1`, after rejecting samples
//!   with three collinear points or with a change of orientation between the two images (a
//!   planar target seen by a camera is never mirrored; OpenCV's RANSAC makes the same check).
//! * Least squares (N ≥ 4 points): the right singular vector of the normalized 2N×9 system.
//! * Residual: forward reprojection error `‖H·src − dst‖` in destination pixels, as OpenCV's
//!   `findHomography` uses for RANSAC.
//! * Refinement ([`refine_homography`]): Levenberg–Marquardt on that error over the inliers,
//!   which the algebraic least squares does not minimise.
//!
//! Coordinates are pixels with pixel centres at integers.

use crate::VisionError;
use nalgebra::{DMatrix, Matrix3, Point2, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};
use sightline_geometry::ransac::{Estimator, RansacConfig, RansacFit, ransac};

/// One point correspondence: `src` in the source (reference) image, `dst` in the destination
/// (scene) image.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Correspondence {
    /// Point in the source image, px.
    pub src: Point2<f64>,
    /// Point in the destination image, px.
    pub dst: Point2<f64>,
}

/// A homography mapping source pixels to destination pixels (`dst_from_src`), scaled so that
/// `h₃₃ = 1` whenever that entry is not ~0 (otherwise to unit Frobenius norm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Homography {
    /// The 3x3 matrix acting on homogeneous column vectors `(x, y, 1)ᵀ`.
    pub matrix: Matrix3<f64>,
}

impl Homography {
    /// Wraps and normalises a matrix; `None` if it is singular or not finite.
    pub fn from_matrix(matrix: Matrix3<f64>) -> Option<Self> {
        if !matrix.iter().all(|v| v.is_finite()) {
            return None;
        }
        let norm = matrix.norm();
        if norm <= 0.0 || matrix.determinant().abs() <= 1e-12 * norm * norm * norm {
            return None;
        }
        let m = if matrix[(2, 2)].abs() > 1e-9 * norm { matrix / matrix[(2, 2)] } else { matrix / norm };
        Some(Self { matrix: m })
    }

    /// The identity.
    pub fn identity() -> Self {
        Self { matrix: Matrix3::identity() }
    }

    /// Maps a point; `None` when it maps to (near) infinity.
    pub fn project(&self, p: Point2<f64>) -> Option<Point2<f64>> {
        let v = self.matrix * Vector3::new(p.x, p.y, 1.0);
        if v.z.abs() < 1e-12 {
            return None;
        }
        Some(Point2::new(v.x / v.z, v.y / v.z))
    }

    /// The inverse mapping (`src_from_dst`).
    pub fn inverse(&self) -> Option<Self> {
        self.matrix.try_inverse().and_then(Self::from_matrix)
    }

    /// Mean distance between the images of `points` under `self` and under `other`
    /// (`f64::INFINITY` if a point maps to infinity under either). With the 4 corners of the
    /// reference image this is the usual "corner error" against a ground-truth homography.
    pub fn mean_transfer_difference(&self, other: &Homography, points: &[Point2<f64>]) -> f64 {
        if points.is_empty() {
            return 0.0;
        }
        let mut sum = 0.0;
        for &p in points {
            match (self.project(p), other.project(p)) {
                (Some(a), Some(b)) => sum += (a - b).norm(),
                _ => return f64::INFINITY,
            }
        }
        sum / points.len() as f64
    }

    /// Projects the rectangle `(0,0) (w,0) (w,h) (0,h)` of the source image and measures the
    /// quadrilateral, see [`QuadCheck`].
    pub fn check_rectangle(&self, width: f64, height: f64) -> QuadCheck {
        let corners = rectangle_corners(width, height);
        let projected = corners.map(|c| self.project(c));
        let reference_area = width * height;
        let reference_aspect = if height != 0.0 { width / height } else { f64::INFINITY };
        let Some(quad) = projected.iter().copied().collect::<Option<Vec<_>>>() else {
            return QuadCheck {
                corners: [Point2::new(f64::NAN, f64::NAN); 4],
                finite: false,
                convex: false,
                orientation_preserved: false,
                area: f64::NAN,
                area_ratio: f64::NAN,
                aspect_ratio: f64::NAN,
                reference_aspect_ratio: reference_aspect,
                max_skew_deg: f64::NAN,
            };
        };
        let q = [quad[0], quad[1], quad[2], quad[3]];
        let finite = q.iter().all(|p| p.x.is_finite() && p.y.is_finite());
        // Signed shoelace area and turn directions (image axes: y down, so the reference
        // rectangle in this order has positive signed area).
        let signed_area = 0.5 * (0..4).map(|i| q[i].x * q[(i + 1) % 4].y - q[(i + 1) % 4].x * q[i].y).sum::<f64>();
        let turns: Vec<f64> = (0..4)
            .map(|i| {
                let a = q[(i + 3) % 4];
                let b = q[i];
                let c = q[(i + 1) % 4];
                (b.x - a.x) * (c.y - b.y) - (b.y - a.y) * (c.x - b.x)
            })
            .collect();
        let convex = finite && (turns.iter().all(|&t| t > 0.0) || turns.iter().all(|&t| t < 0.0));
        let side = |i: usize| (q[(i + 1) % 4] - q[i]).norm();
        let top_bottom = 0.5 * (side(0) + side(2));
        let left_right = 0.5 * (side(1) + side(3));
        let max_skew_deg = (0..4)
            .map(|i| {
                let u = q[(i + 3) % 4] - q[i];
                let v = q[(i + 1) % 4] - q[i];
                let cos = u.dot(&v) / (u.norm() * v.norm());
                (cos.clamp(-1.0, 1.0).acos().to_degrees() - 90.0).abs()
            })
            .fold(0.0f64, f64::max);
        let area = signed_area.abs();
        QuadCheck {
            corners: q,
            finite,
            convex,
            orientation_preserved: signed_area * reference_area > 0.0,
            area,
            area_ratio: area / reference_area.abs(),
            aspect_ratio: if left_right > 0.0 { top_bottom / left_right } else { f64::INFINITY },
            reference_aspect_ratio: reference_aspect,
            max_skew_deg,
        }
    }
}

/// The corners `(0,0) (w,0) (w,h) (0,h)` of a `w × h` reference rectangle.
pub fn rectangle_corners(width: f64, height: f64) -> [Point2<f64>; 4] {
    [Point2::new(0.0, 0.0), Point2::new(width, 0.0), Point2::new(width, height), Point2::new(0.0, height)]
}

/// Measures of a reference rectangle projected by a homography, for acceptance gates
/// (a caller rejects, e.g., a non-convex quadrilateral or one skewed by more than 30°, and
/// reports which number failed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QuadCheck {
    /// Projected corners, in the order `(0,0) (w,0) (w,h) (0,h)`.
    pub corners: [Point2<f64>; 4],
    /// All corners are finite (none maps to infinity).
    pub finite: bool,
    /// The quadrilateral is strictly convex.
    pub convex: bool,
    /// Not mirrored: the signed area keeps the reference's sign.
    pub orientation_preserved: bool,
    /// Area, px².
    pub area: f64,
    /// Area relative to the reference rectangle's (the square of the mean scale).
    pub area_ratio: f64,
    /// Mean length of the top and bottom sides over mean length of the left and right sides.
    pub aspect_ratio: f64,
    /// The reference rectangle's `width / height`, to compare `aspect_ratio` with.
    pub reference_aspect_ratio: f64,
    /// Largest deviation of a corner angle from 90°, degrees.
    pub max_skew_deg: f64,
}

/// Isotropic (Hartley) normalisation: centroid to the origin, mean distance √2.
fn normalization(points: impl Iterator<Item = Point2<f64>> + Clone) -> Option<Matrix3<f64>> {
    let n = points.clone().count() as f64;
    let (sx, sy) = points.clone().fold((0.0, 0.0), |(sx, sy), p| (sx + p.x, sy + p.y));
    let (cx, cy) = (sx / n, sy / n);
    let mean_dist = points.map(|p| ((p.x - cx).powi(2) + (p.y - cy).powi(2)).sqrt()).sum::<f64>() / n;
    if !(mean_dist.is_finite() && mean_dist > 1e-12) {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / mean_dist;
    Some(Matrix3::new(s, 0.0, -s * cx, 0.0, s, -s * cy, 0.0, 0.0, 1.0))
}

/// Whether normalized points span the plane: the smaller eigenvalue of their 2x2 scatter
/// matrix must not vanish (all points on one line, or coincident, give no homography).
fn spans_plane(t: &Matrix3<f64>, points: impl Iterator<Item = Point2<f64>>) -> bool {
    let (mut sxx, mut syy, mut sxy, mut n) = (0.0, 0.0, 0.0, 0.0);
    for p in points {
        let q = apply(t, p);
        sxx += q.x * q.x;
        syy += q.y * q.y;
        sxy += q.x * q.y;
        n += 1.0;
    }
    let (a, b, c) = (sxx / n, syy / n, sxy / n);
    let smaller = 0.5 * (a + b) - (0.25 * (a - b).powi(2) + c * c).sqrt();
    smaller > 1e-9
}

fn apply(t: &Matrix3<f64>, p: Point2<f64>) -> Point2<f64> {
    Point2::new(t[(0, 0)] * p.x + t[(0, 2)], t[(1, 1)] * p.y + t[(1, 2)])
}

/// Twice the signed area of triangle `abc`.
fn cross(a: Point2<f64>, b: Point2<f64>, c: Point2<f64>) -> f64 {
    (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
}

/// Normalized DLT from 4 or more correspondences.
///
/// Errors: [`VisionError::TooFewCorrespondences`] below 4; [`VisionError::DegenerateHomography`]
/// when the points do not determine a homography (coincident or collinear points, non-finite
/// values).
pub fn dlt(correspondences: &[Correspondence]) -> Result<Homography, VisionError> {
    let refs: Vec<&Correspondence> = correspondences.iter().collect();
    dlt_refs(&refs)
}

fn dlt_refs(c: &[&Correspondence]) -> Result<Homography, VisionError> {
    let n = c.len();
    if n < 4 {
        return Err(VisionError::TooFewCorrespondences { found: n, needed: 4 });
    }
    let degenerate = VisionError::DegenerateHomography { points: n };
    let ts = normalization(c.iter().map(|k| k.src)).ok_or(degenerate.clone())?;
    let td = normalization(c.iter().map(|k| k.dst)).ok_or(degenerate.clone())?;
    if !spans_plane(&ts, c.iter().map(|k| k.src)) || !spans_plane(&td, c.iter().map(|k| k.dst)) {
        return Err(degenerate);
    }
    let hn = if n == 4 {
        let mut a = SMatrix::<f64, 8, 8>::zeros();
        let mut b = SVector::<f64, 8>::zeros();
        for (i, k) in c.iter().enumerate() {
            let s = apply(&ts, k.src);
            let d = apply(&td, k.dst);
            let r = 2 * i;
            a.fixed_view_mut::<1, 8>(r, 0).copy_from_slice(&[s.x, s.y, 1.0, 0.0, 0.0, 0.0, -d.x * s.x, -d.x * s.y]);
            a.fixed_view_mut::<1, 8>(r + 1, 0).copy_from_slice(&[0.0, 0.0, 0.0, s.x, s.y, 1.0, -d.y * s.x, -d.y * s.y]);
            b[r] = d.x;
            b[r + 1] = d.y;
        }
        let h = a.lu().solve(&b).ok_or(degenerate.clone())?;
        Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0)
    } else {
        let mut a = DMatrix::<f64>::zeros(2 * n, 9);
        for (i, k) in c.iter().enumerate() {
            let s = apply(&ts, k.src);
            let d = apply(&td, k.dst);
            let r = 2 * i;
            let rows = [
                [s.x, s.y, 1.0, 0.0, 0.0, 0.0, -d.x * s.x, -d.x * s.y, -d.x],
                [0.0, 0.0, 0.0, s.x, s.y, 1.0, -d.y * s.x, -d.y * s.y, -d.y],
            ];
            for (dr, row) in rows.iter().enumerate() {
                for (col, &v) in row.iter().enumerate() {
                    a[(r + dr, col)] = v;
                }
            }
        }
        // The null vector of A: last right singular vector (smallest singular value).
        let svd = a.svd(false, true);
        let v_t = svd.v_t.ok_or(degenerate.clone())?;
        let (imin, _) = svd.singular_values.argmin();
        let h = v_t.row(imin);
        Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8])
    };
    let td_inv = td.try_inverse().ok_or(degenerate.clone())?;
    Homography::from_matrix(td_inv * hn * ts).ok_or(degenerate)
}

/// The homography model for [`sightline_geometry::ransac::ransac`]; residual in pixels.
#[derive(Debug, Clone, Copy, Default)]
pub struct HomographyEstimator;

impl HomographyEstimator {
    /// A minimal sample is usable when no three points are collinear in either image and the
    /// orientation of every triangle is the same in both (no mirroring).
    fn sample_ok(sample: &[&Correspondence]) -> bool {
        const TRIANGLES: [[usize; 3]; 4] = [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]];
        let span = |pts: [Point2<f64>; 4]| {
            let (mut lo, mut hi) = (pts[0], pts[0]);
            for p in pts {
                lo = Point2::new(lo.x.min(p.x), lo.y.min(p.y));
                hi = Point2::new(hi.x.max(p.x), hi.y.max(p.y));
            }
            (hi - lo).norm()
        };
        let src = [sample[0].src, sample[1].src, sample[2].src, sample[3].src];
        let dst = [sample[0].dst, sample[1].dst, sample[2].dst, sample[3].dst];
        let (es, ed) = (1e-6 * span(src).powi(2), 1e-6 * span(dst).powi(2));
        TRIANGLES.iter().all(|&[i, j, k]| {
            let a = cross(src[i], src[j], src[k]);
            let b = cross(dst[i], dst[j], dst[k]);
            a.abs() > es && b.abs() > ed && (a > 0.0) == (b > 0.0)
        })
    }
}

impl Estimator for HomographyEstimator {
    type Datum = Correspondence;
    type Model = Homography;
    const MIN_SAMPLES: usize = 4;

    fn fit_minimal(&self, sample: &[&Correspondence]) -> Option<Homography> {
        if sample.len() != 4 || !Self::sample_ok(sample) {
            return None;
        }
        dlt_refs(sample).ok()
    }

    fn fit_least_squares(&self, inliers: &[&Correspondence]) -> Option<Homography> {
        dlt_refs(inliers).ok()
    }

    fn residual(&self, model: &Homography, datum: &Correspondence) -> f64 {
        let m = &model.matrix;
        let (x, y) = (datum.src.x, datum.src.y);
        let w = m[(2, 0)] * x + m[(2, 1)] * y + m[(2, 2)];
        if w.abs() < 1e-12 {
            return f64::INFINITY;
        }
        let u = (m[(0, 0)] * x + m[(0, 1)] * y + m[(0, 2)]) / w;
        let v = (m[(1, 0)] * x + m[(1, 1)] * y + m[(1, 2)]) / w;
        ((u - datum.dst.x).powi(2) + (v - datum.dst.y).powi(2)).sqrt()
    }
}

/// Robust homography from correspondences with the workspace's seeded RANSAC
/// (`config.inlier_threshold` in destination pixels; OpenCV's default is 3 px).
///
/// Errors: [`VisionError::TooFewCorrespondences`] below 4 (or below `min_inliers`);
/// [`VisionError::Ransac`] when no model gathers `min_inliers`.
pub fn estimate_homography(
    correspondences: &[Correspondence],
    config: &RansacConfig,
    min_inliers: usize,
) -> Result<RansacFit<Homography>, VisionError> {
    let needed = min_inliers.max(HomographyEstimator::MIN_SAMPLES);
    if correspondences.len() < needed {
        return Err(VisionError::TooFewCorrespondences { found: correspondences.len(), needed });
    }
    if !(config.inlier_threshold.is_finite() && config.inlier_threshold > 0.0) {
        return Err(VisionError::InvalidParameter {
            name: "inlier_threshold",
            value: config.inlier_threshold,
            reason: "must be finite and > 0 px",
        });
    }
    Ok(ransac(&HomographyEstimator, correspondences, config, needed)?)
}

/// Stopping rules of [`refine_homography`].
const REFINE_MAX_ITERATIONS: usize = 30;

/// Sum of squared reprojection errors of the normalized homography `h` (8 parameters,
/// `h₃₃ = 1`) on normalized points, with its Gauss–Newton normal equations `JᵀJ` and `Jᵀr`
/// when `normal` is given. `None` when a point maps to (near) infinity.
fn reprojection_cost(
    h: &SVector<f64, 8>,
    points: &[(Point2<f64>, Point2<f64>, f64)],
    mut normal: Option<(&mut SMatrix<f64, 8, 8>, &mut SVector<f64, 8>)>,
) -> Option<f64> {
    if let Some((jtj, jtr)) = normal.as_mut() {
        jtj.fill(0.0);
        jtr.fill(0.0);
    }
    let mut cost = 0.0;
    for &(s, d, weight) in points {
        let w = h[6] * s.x + h[7] * s.y + 1.0;
        if !(w.is_finite() && w.abs() > 1e-12) {
            return None;
        }
        let iw = 1.0 / w;
        let u = (h[0] * s.x + h[1] * s.y + h[2]) * iw;
        let v = (h[3] * s.x + h[4] * s.y + h[5]) * iw;
        let (ru, rv) = (u - d.x, v - d.y);
        cost += weight * (ru * ru + rv * rv);
        if let Some((jtj, jtr)) = normal.as_mut() {
            let (x, y) = (s.x * iw, s.y * iw);
            let ju = SVector::<f64, 8>::from([x, y, iw, 0.0, 0.0, 0.0, -u * x, -u * y]);
            let jv = SVector::<f64, 8>::from([0.0, 0.0, 0.0, x, y, iw, -v * x, -v * y]);
            **jtj += (ju * ju.transpose() + jv * jv.transpose()) * weight;
            **jtr += (ju * ru + jv * rv) * weight;
        }
    }
    Some(cost)
}

/// Nonlinear refinement of a homography: Levenberg–Marquardt on the sum of squared forward
/// reprojection errors `Σ ‖H·src − dst‖²` (destination pixels, the residual RANSAC scores),
/// over the 8 parameters of `H` with `h₃₃ = 1` in Hartley-normalized coordinates (so that the
/// parameters are of comparable size), as OpenCV's `findHomography` does after RANSAC.
/// Start from `initial` (e.g. the RANSAC model) and give it its inliers only.
///
/// Never returns a model with a larger error than `initial` (steps that do not lower the cost
/// are rejected). Errors: [`VisionError::TooFewCorrespondences`] below 4;
/// [`VisionError::DegenerateHomography`] when the points cannot be normalized or `initial`
/// sends one to infinity.
pub fn refine_homography(initial: &Homography, correspondences: &[Correspondence]) -> Result<Homography, VisionError> {
    refine_homography_weighted(initial, correspondences, &[])
}

/// [`refine_homography`] minimising `Σ wᵢ‖H·srcᵢ − dstᵢ‖²` (weights ≥ 0, e.g. the inverse
/// variance of each match's localisation; an empty slice means all 1).
///
/// Errors: as [`refine_homography`], and [`VisionError::InvalidParameter`] when `weights` is
/// neither empty nor one finite non-negative value per correspondence.
pub fn refine_homography_weighted(
    initial: &Homography,
    correspondences: &[Correspondence],
    weights: &[f64],
) -> Result<Homography, VisionError> {
    let n = correspondences.len();
    if !(weights.is_empty() || weights.len() == n) {
        return Err(VisionError::InvalidParameter {
            name: "weights",
            value: weights.len() as f64,
            reason: "must be empty or one per correspondence",
        });
    }
    if let Some(&bad) = weights.iter().find(|w| !(w.is_finite() && **w >= 0.0)) {
        return Err(VisionError::InvalidParameter { name: "weights", value: bad, reason: "must be finite and >= 0" });
    }
    if n < 4 {
        return Err(VisionError::TooFewCorrespondences { found: n, needed: 4 });
    }
    let degenerate = VisionError::DegenerateHomography { points: n };
    let ts = normalization(correspondences.iter().map(|k| k.src)).ok_or(degenerate.clone())?;
    let td = normalization(correspondences.iter().map(|k| k.dst)).ok_or(degenerate.clone())?;
    let ts_inv = ts.try_inverse().ok_or(degenerate.clone())?;
    let td_inv = td.try_inverse().ok_or(degenerate.clone())?;
    let hn = td * initial.matrix * ts_inv;
    if !(hn.norm().is_finite() && hn[(2, 2)].abs() > 1e-9 * hn.norm()) {
        // h₃₃ = 0 in normalized coordinates (the centroid maps to infinity): keep the start.
        return Ok(*initial);
    }
    let hn = hn / hn[(2, 2)];
    let points: Vec<(Point2<f64>, Point2<f64>, f64)> = correspondences
        .iter()
        .enumerate()
        .map(|(i, k)| (apply(&ts, k.src), apply(&td, k.dst), weights.get(i).copied().unwrap_or(1.0)))
        .collect();
    let mut h = SVector::<f64, 8>::from([
        hn[(0, 0)],
        hn[(0, 1)],
        hn[(0, 2)],
        hn[(1, 0)],
        hn[(1, 1)],
        hn[(1, 2)],
        hn[(2, 0)],
        hn[(2, 1)],
    ]);
    let mut jtj = SMatrix::<f64, 8, 8>::zeros();
    let mut jtr = SVector::<f64, 8>::zeros();
    let mut cost = reprojection_cost(&h, &points, Some((&mut jtj, &mut jtr))).ok_or(degenerate.clone())?;
    let mut lambda = 1e-3;
    for _ in 0..REFINE_MAX_ITERATIONS {
        let mut accepted = false;
        // Raise the damping until a step lowers the cost (or give up).
        for _ in 0..10 {
            let mut a = jtj;
            for i in 0..8 {
                a[(i, i)] += lambda * jtj[(i, i)].max(1e-12);
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&(-jtr))) else {
                lambda *= 10.0;
                continue;
            };
            let candidate = h + step;
            match reprojection_cost(&candidate, &points, None) {
                Some(c) if c.is_finite() && c < cost => {
                    let relative = (cost - c) / cost.max(f64::MIN_POSITIVE);
                    h = candidate;
                    cost = reprojection_cost(&h, &points, Some((&mut jtj, &mut jtr))).ok_or(degenerate.clone())?;
                    lambda = (lambda * 0.1).max(1e-12);
                    accepted = relative > 1e-12;
                    break;
                }
                _ => lambda *= 10.0,
            }
        }
        if !accepted {
            break;
        }
    }
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0);
    Ok(Homography::from_matrix(td_inv * hn * ts).unwrap_or(*initial))
}

#[cfg(test)]
mod tests;
