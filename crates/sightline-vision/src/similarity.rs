//! A similarity (rotation, uniform scale, translation) as a homography, fitted to point
//! correspondences by least squares (Umeyama's method in the complex plane) and as a RANSAC
//! estimator: the model of a planar target seen straight on, with 4 degrees of freedom (2 points
//! a sample) where a homography has 8. Generic vision: correspondences in, homography out.

use crate::homography::{Correspondence, Homography, rectangle_corners};
use sightline_geometry::Estimator;

/// A similarity (rotation, uniform scale, translation) as a homography, estimated from point
/// correspondences: the model of a planar target lying parallel to the image plane (a mark in a
/// top view). Also where the full homography of a partly hidden target is ill-conditioned.
#[derive(Debug, Clone, Copy, Default)]
pub struct SimilarityEstimator;

impl SimilarityEstimator {
    /// The similarity nearest `homography` over the corners of a `size` (w, h) reference: where a
    /// target lying parallel to the image plane must lie.
    pub fn nearest(homography: &Homography, size: (f64, f64)) -> Option<Homography> {
        let pairs: Vec<Correspondence> = rectangle_corners(size.0, size.1)
            .iter()
            .map(|&src| Some(Correspondence { src, dst: homography.project(src)? }))
            .collect::<Option<_>>()?;
        Self::fit(&pairs.iter().collect::<Vec<_>>())
    }

    /// Least squares (Umeyama in the complex plane): `q = s·p + t`, s complex; `None` for fewer
    /// than 2 points or all sources at one place.
    pub fn fit(points: &[&Correspondence]) -> Option<Homography> {
        let n = points.len() as f64;
        if points.len() < 2 {
            return None;
        }
        let (mut ps, mut qs) = ((0.0, 0.0), (0.0, 0.0));
        for c in points {
            ps = (ps.0 + c.src.x, ps.1 + c.src.y);
            qs = (qs.0 + c.dst.x, qs.1 + c.dst.y);
        }
        let (pm, qm) = ((ps.0 / n, ps.1 / n), (qs.0 / n, qs.1 / n));
        let (mut re, mut im, mut norm) = (0.0, 0.0, 0.0);
        for c in points {
            let (px, py) = (c.src.x - pm.0, c.src.y - pm.1);
            let (qx, qy) = (c.dst.x - qm.0, c.dst.y - qm.1);
            // conj(p) · q
            re += px * qx + py * qy;
            im += px * qy - py * qx;
            norm += px * px + py * py;
        }
        if norm <= 1e-12 {
            return None;
        }
        let (a, b) = (re / norm, im / norm);
        let tx = qm.0 - (a * pm.0 - b * pm.1);
        let ty = qm.1 - (b * pm.0 + a * pm.1);
        Homography::from_matrix(nalgebra::Matrix3::new(a, -b, tx, b, a, ty, 0.0, 0.0, 1.0))
    }
}

impl Estimator for SimilarityEstimator {
    type Datum = Correspondence;
    type Model = Homography;
    const MIN_SAMPLES: usize = 2;

    fn fit_minimal(&self, sample: &[&Correspondence]) -> Option<Homography> {
        if (sample[0].src - sample[1].src).norm() < 1.0 {
            return None;
        }
        Self::fit(sample)
    }

    fn fit_least_squares(&self, inliers: &[&Correspondence]) -> Option<Homography> {
        Self::fit(inliers)
    }

    fn residual(&self, model: &Homography, datum: &Correspondence) -> f64 {
        model.project(datum.src).map_or(f64::INFINITY, |p| (p - datum.dst).norm())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Point2};

    /// Scale 1.5, a 30° turn and a shift (10, −4).
    fn truth() -> Homography {
        let (sin, cos) = 30f64.to_radians().sin_cos();
        Homography::from_matrix(Matrix3::new(1.5 * cos, -1.5 * sin, 10.0, 1.5 * sin, 1.5 * cos, -4.0, 0.0, 0.0, 1.0))
            .expect("similarity")
    }

    fn pair(h: &Homography, x: f64, y: f64) -> Correspondence {
        let src = Point2::new(x, y);
        Correspondence { src, dst: h.project(src).expect("finite") }
    }

    #[test]
    fn least_squares_recovers_a_similarity_exactly() {
        let h = truth();
        let pairs: Vec<Correspondence> =
            [(0.0, 0.0), (40.0, 5.0), (12.0, 30.0), (33.0, 27.0)].iter().map(|&(x, y)| pair(&h, x, y)).collect();
        let fitted = SimilarityEstimator::fit(&pairs.iter().collect::<Vec<_>>()).expect("fit");
        assert!((fitted.matrix - h.matrix).abs().max() < 1e-12, "{}", fitted.matrix);
        for c in &pairs {
            assert!(SimilarityEstimator.residual(&fitted, c) < 1e-9);
        }
        // One point, or two at one place, fix nothing.
        assert!(SimilarityEstimator::fit(&[&pairs[0]]).is_none());
        assert!(SimilarityEstimator.fit_minimal(&[&pairs[0], &pair(&h, 0.2, 0.0)]).is_none());
    }

    /// The nearest similarity of a similarity is itself; of a homography with perspective, one
    /// whose corners lie between (each nearer the homography's than a pixel here).
    #[test]
    fn the_nearest_similarity_of_a_similarity_is_itself() {
        let h = truth();
        let nearest = SimilarityEstimator::nearest(&h, (120.0, 80.0)).expect("nearest");
        assert!((nearest.matrix - h.matrix).abs().max() < 1e-12);
        let skewed = Homography::from_matrix(h.matrix * Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1e-4, 0.0, 1.0))
            .expect("homography");
        let nearest = SimilarityEstimator::nearest(&skewed, (120.0, 80.0)).expect("nearest");
        let m = nearest.matrix / nearest.matrix[(2, 2)];
        assert!(
            m[(2, 0)].abs() < 1e-12 && (m[(0, 0)] - m[(1, 1)]).abs() < 1e-12 && (m[(0, 1)] + m[(1, 0)]).abs() < 1e-12
        );
    }
}
