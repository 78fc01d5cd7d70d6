//! Kabsch (seed 003 Eq. 3): the rotation and translation that best map one point set onto
//! another in the least-squares sense, never a reflection.
//!
//! The paper writes the camera→world mapping as `P_w = (P_c − T) × R` with row vectors; here the
//! same mapping is the transform `world_from_camera` with `P_w = R·P_c + t`. Centroids are
//! subtracted, the 3×3 cross-covariance `H = Σ (a_i − ā)(b_i − b̄)ᵀ` is decomposed by SVD,
//! `R = V·diag(1, 1, sign(det(V·Uᵀ)))·Uᵀ` and `t = b̄ − R·ā`.

use crate::{GeometryError, Point3, RigidTransform};
use nalgebra::{Matrix3, Vector3};

/// Result of a Kabsch fit.
#[derive(Debug, Clone, PartialEq)]
pub struct KabschFit {
    /// Maps points of the first set onto the second (`b_from_a`).
    pub b_from_a: RigidTransform,
    /// Root-mean-square residual, metres.
    pub rms_m: f64,
    /// Per-pair residual distances, metres.
    pub residuals_m: Vec<f64>,
    /// RMS distance of the first set from its centroid along its principal axes, largest
    /// first, metres: how far the points spread along a line, across it, and out of their plane.
    pub spread_m: [f64; 3],
}

impl KabschFit {
    /// How far off the rotation can be, radians: the residual RMS over the spread across the
    /// set's main axis, over √n. Points nearly on one line leave the rotation about that line
    /// to the noise, however small the RMS.
    pub fn rotation_uncertainty_rad(&self) -> f64 {
        self.rms_m / (self.spread_m[1] * (self.residuals_m.len() as f64).sqrt())
    }

    /// The error a point `distance_m` from the pairs' centroid can have under the fit: the
    /// rotation's uncertainty swung over that distance, plus the translation's (RMS over √n).
    pub fn predicted_error_m(&self, distance_m: f64) -> f64 {
        let n = (self.residuals_m.len() as f64).sqrt();
        self.rotation_uncertainty_rad() * distance_m + self.rms_m / n
    }
}

/// Fits `b_from_a` with `points_in_b[i] ≈ b_from_a * points_in_a[i]`.
pub fn kabsch(points_in_a: &[Point3], points_in_b: &[Point3]) -> Result<KabschFit, GeometryError> {
    if points_in_a.len() != points_in_b.len() {
        return Err(GeometryError::LengthMismatch { left: points_in_a.len(), right: points_in_b.len() });
    }
    if points_in_a.len() < 3 {
        return Err(GeometryError::TooFewPoints { found: points_in_a.len(), needed: 3 });
    }
    for (what, set) in [("first point set", points_in_a), ("second point set", points_in_b)] {
        if let Some(index) = set.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(GeometryError::NonFinite { what, index });
        }
    }
    let n = points_in_a.len() as f64;
    let centroid = |set: &[Point3]| set.iter().fold(Vector3::zeros(), |acc, p| acc + p.coords) / n;
    let (ca, cb) = (centroid(points_in_a), centroid(points_in_b));
    let mut h = Matrix3::zeros();
    let mut spread_a = Matrix3::zeros();
    for (a, b) in points_in_a.iter().zip(points_in_b) {
        let (da, db) = (a.coords - ca, b.coords - cb);
        h += da * db.transpose();
        spread_a += da * da.transpose();
    }
    let spread = spread_a.symmetric_eigenvalues();
    let mut sorted = [spread[0], spread[1], spread[2]];
    sorted.sort_by(f64::total_cmp);
    if sorted[1] <= 1e-12 * sorted[2].max(f64::MIN_POSITIVE) || sorted[2] <= 1e-18 {
        return Err(GeometryError::Degenerate(format!(
            "the {} points are collinear or coincident (spread eigenvalues {:.3e}, {:.3e}, {:.3e})",
            points_in_a.len(),
            sorted[0],
            sorted[1],
            sorted[2]
        )));
    }
    let svd = h.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(GeometryError::Degenerate("SVD of the cross-covariance failed".to_string()));
    };
    let v = v_t.transpose();
    let sign = (v * u.transpose()).determinant().signum();
    let correction = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, sign));
    let rotation = v * correction * u.transpose();
    let translation = cb - rotation * ca;
    let b_from_a = RigidTransform::from_matrix_parts(rotation, translation)?;
    let residuals_m: Vec<f64> =
        points_in_a.iter().zip(points_in_b).map(|(a, b)| (b_from_a.transform_point(a) - b).norm()).collect();
    let rms_m = (residuals_m.iter().map(|r| r * r).sum::<f64>() / n).sqrt();
    let spread_m = [sorted[2], sorted[1], sorted[0]].map(|e| (e.max(0.0) / n).sqrt());
    Ok(KabschFit { b_from_a, rms_m, residuals_m, spread_m })
}
