//! A candidate detection — a mark's homography (or similarity) with the numbers behind it — and
//! the gates that need no depth: inliers, own inliers, a convex unmirrored quadrilateral, area,
//! aspect, corner skew and inlier extent.

use super::catalog::TaughtMark;
use super::config::GateConfig;
use super::rejection::Rejection;
use sightline_geometry::RansacFit;
use sightline_vision::homography::{Correspondence, Homography, QuadCheck};
use sightline_vision::similarity::SimilarityEstimator;

/// A homography that passed the 2D gates.
#[derive(Debug, Clone)]
pub(crate) struct Hit {
    /// Index of the mark in the catalog.
    pub mark: usize,
    /// Instance number of this mark in the frame (0 first).
    pub instance: usize,
    /// Mark coordinates → detection-image pixels.
    pub homography: Homography,
    pub tentative: usize,
    pub inliers: usize,
    /// Inliers on features matched to this mark alone ([`ReferencePool`](super::references::ReferencePool)): a consensus of
    /// shared features is as much a look-alike's.
    pub own_inliers: usize,
    pub iterations: usize,
    pub quad: QuadCheck,
    pub extent: [f64; 2],
    /// The model is the similarity fallback, not the full homography.
    pub similarity: bool,
    /// A weak hit (module [`super::detect`]): its appearance must speak for it.
    pub weak: bool,
    /// For a homography hit, the least-squares similarity over its inliers: in a top view a
    /// second start for the realignment when the homography extrapolates from a cluster.
    pub inlier_similarity: Option<Homography>,
}

/// The outcome of the search for one mark: its hits and, when none, the best rejection.
#[derive(Debug, Clone)]
pub(crate) struct MarkSearch {
    pub hits: Vec<Hit>,
    pub rejection: Option<(Rejection, usize)>,
}

impl Hit {
    /// A similarity that passes [`gate_2d`] only on the similarity's lower bars: fewer inliers,
    /// or inliers spread over less of the mark, than a homography needs.
    pub(super) fn on_lower_bars(&self, gates: &GateConfig) -> bool {
        let narrow = self.extent[0].min(self.extent[1]) < gates.min_inlier_extent;
        self.similarity && (self.inliers < gates.min_inliers || narrow)
    }

    /// The hit of `fit` (a homography, or a similarity when `similarity`) over the
    /// correspondences `corr` of `mark` (`own[i]`: `corr[i]` is matched to this mark alone),
    /// the `[catalog index, instance]` given by `slot`.
    pub(super) fn new(
        mark: &TaughtMark,
        slot: [usize; 2],
        corr: &[Correspondence],
        own: &[bool],
        fit: &RansacFit<Homography>,
        similarity: bool,
    ) -> Self {
        let (w, h) = mark.size_px_f64();
        Hit {
            mark: slot[0],
            instance: slot[1],
            homography: fit.model,
            tentative: corr.len(),
            inliers: fit.inliers.len(),
            own_inliers: fit.inliers.iter().filter(|&&i| own[i]).count(),
            iterations: fit.iterations,
            quad: fit.model.check_rectangle(w, h),
            extent: inlier_extent(corr, &fit.inliers, w, h),
            similarity,
            weak: false,
            inlier_similarity: (!similarity)
                .then(|| SimilarityEstimator::fit(&fit.inliers.iter().map(|&i| &corr[i]).collect::<Vec<_>>()))
                .flatten(),
        }
    }
}

/// Fraction of the mark's width and height spanned by the inliers' reference points.
fn inlier_extent(corr: &[Correspondence], inliers: &[usize], w: f64, h: f64) -> [f64; 2] {
    let (mut x0, mut y0, mut x1, mut y1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    for &i in inliers {
        let p = corr[i].src;
        x0 = x0.min(p.x);
        y0 = y0.min(p.y);
        x1 = x1.max(p.x);
        y1 = y1.max(p.y);
    }
    if inliers.is_empty() { [0.0, 0.0] } else { [((x1 - x0) / w).clamp(0.0, 1.0), ((y1 - y0) / h).clamp(0.0, 1.0)] }
}

/// The gates that need no depth.
pub(crate) fn gate_2d(hit: &Hit, gates: &GateConfig) -> Result<(), Rejection> {
    let q = &hit.quad;
    // A similarity may pass on lower bars than a homography (module `detect`: weak hits).
    let needed = if hit.similarity { gates.min_inliers.min(gates.min_similarity_inliers) } else { gates.min_inliers };
    if hit.inliers < needed {
        return Err(Rejection::TooFewInliers { found: hit.inliers, needed });
    }
    if hit.own_inliers < gates.min_own_inliers {
        return Err(Rejection::SharedPrint { own: hit.own_inliers, needed: gates.min_own_inliers });
    }
    if !q.finite || !q.convex {
        return Err(Rejection::NotConvex);
    }
    if !q.orientation_preserved {
        return Err(Rejection::Mirrored);
    }
    let [min, max] = gates.area_ratio;
    if !(q.area_ratio >= min && q.area_ratio <= max) {
        return Err(Rejection::Area { ratio: q.area_ratio, min, max });
    }
    let aspect_error = (q.aspect_ratio / q.reference_aspect_ratio - 1.0).abs();
    if aspect_error.is_nan() || aspect_error > gates.max_aspect_error {
        return Err(Rejection::Aspect {
            found: q.aspect_ratio,
            expected: q.reference_aspect_ratio,
            tolerance: gates.max_aspect_error,
        });
    }
    if q.max_skew_deg.is_nan() || q.max_skew_deg > gates.max_skew_deg {
        return Err(Rejection::Skew { deg: q.max_skew_deg, max: gates.max_skew_deg });
    }
    let [ew, eh] = hit.extent;
    let min_extent = if hit.similarity { 0.5 * gates.min_inlier_extent } else { gates.min_inlier_extent };
    if ew < min_extent || eh < min_extent {
        return Err(Rejection::InlierExtent { width: ew, height: eh, min: min_extent });
    }
    Ok(())
}
