//! Planar mark matching in one call: descriptors matched reference → scene, then a RANSAC
//! homography `scene_from_reference` (the find-object / OpenCV "feature homography" recipe that
//! seed paper 000 runs with SURF).

use crate::VisionError;
use crate::features::Features;
use crate::homography::{Correspondence, Homography, QuadCheck, estimate_homography, refine_homography_weighted};
use crate::matching::{Match, MatchConfig, match_descriptors};
use nalgebra::Point2;
use serde::{Deserialize, Serialize};
use sightline_geometry::ransac::RansacConfig;

/// Parameters of [`match_planar`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PlanarConfig {
    /// Descriptor matching.
    pub matching: MatchConfig,
    /// RANSAC; `inlier_threshold` in scene pixels.
    pub ransac: RansacConfig,
    /// Fewest inliers accepted.
    pub min_inliers: usize,
    /// Refine the RANSAC homography by Levenberg–Marquardt on the inliers' reprojection error,
    /// each match weighted by the inverse squared scale of its keypoints' pyramid levels
    /// ([`refine_homography_weighted`]); the inlier set stays RANSAC's. Off by default: on the
    /// Oxford pairs it helps graf (0.293 → 0.264 px) and bikes 1→2 (0.714 → 0.704 px) but not
    /// bikes 1→3 (0.933 → 0.960 px), see BENCH_NOTES.md.
    pub refine: bool,
}

impl Default for PlanarConfig {
    fn default() -> Self {
        Self {
            matching: MatchConfig::default(),
            ransac: RansacConfig { inlier_threshold: 3.0, max_iterations: 2000, confidence: 0.999, seed: 0 },
            min_inliers: 10,
            refine: false,
        }
    }
}

/// A reference plane found in a scene.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarMatch {
    /// Maps reference pixels to scene pixels.
    pub scene_from_reference: Homography,
    /// Tentative matches that passed the ratio test / cross-check (before RANSAC).
    pub tentative_matches: usize,
    /// Number of RANSAC inliers.
    pub inlier_count: usize,
    /// The inlier matches (indices into the reference and scene features).
    pub inlier_matches: Vec<Match>,
    /// The inlier correspondences, reference → scene pixels.
    pub inliers: Vec<Correspondence>,
    /// RANSAC hypotheses drawn.
    pub iterations: usize,
    /// The reference image's rectangle projected into the scene, for acceptance gates.
    pub quad: QuadCheck,
}

/// Matches `reference` features against `scene` features and fits `scene_from_reference`.
///
/// Errors: [`VisionError::EmptyFeatureSet`] / [`VisionError::FeatureCountMismatch`] for bad
/// feature sets, [`VisionError::TooFewCorrespondences`] when fewer than `min_inliers` matches
/// survive, [`VisionError::Ransac`] when no homography gathers `min_inliers`.
pub fn match_planar(reference: &Features, scene: &Features, config: &PlanarConfig) -> Result<PlanarMatch, VisionError> {
    for (which, f) in [("reference", reference), ("scene", scene)] {
        if f.keypoints.len() != f.descriptors.len() {
            return Err(VisionError::FeatureCountMismatch {
                keypoints: f.keypoints.len(),
                descriptors: f.descriptors.len(),
            });
        }
        if f.is_empty() {
            return Err(VisionError::EmptyFeatureSet { which });
        }
    }
    let matches = match_descriptors(&reference.descriptors, &scene.descriptors, &config.matching)?;
    let correspondences: Vec<Correspondence> = matches
        .iter()
        .map(|m| {
            let r = reference.keypoints[m.query];
            let s = scene.keypoints[m.train];
            Correspondence {
                src: Point2::new(f64::from(r.x), f64::from(r.y)),
                dst: Point2::new(f64::from(s.x), f64::from(s.y)),
            }
        })
        .collect();
    let fit = estimate_homography(&correspondences, &config.ransac, config.min_inliers)?;
    let inliers: Vec<Correspondence> = fit.inliers.iter().map(|&i| correspondences[i]).collect();
    let model = if config.refine {
        // Keypoint positions are only as precise as their pyramid level: weight each match by
        // the inverse of its variance, taken ∝ the squared level scales of both keypoints.
        let weights: Vec<f64> = fit
            .inliers
            .iter()
            .map(|&i| {
                let (r, s) = (reference.keypoints[matches[i].query], scene.keypoints[matches[i].train]);
                let scale = |k: crate::features::KeyPoint| f64::from(k.size) / 31.0;
                1.0 / (scale(r).powi(2) + scale(s).powi(2))
            })
            .collect();
        refine_homography_weighted(&fit.model, &inliers, &weights).unwrap_or(fit.model)
    } else {
        fit.model
    };
    let quad = model.check_rectangle(f64::from(reference.width), f64::from(reference.height));
    Ok(PlanarMatch {
        scene_from_reference: model,
        tentative_matches: matches.len(),
        inlier_count: fit.inliers.len(),
        inlier_matches: fit.inliers.iter().map(|&i| matches[i]).collect(),
        inliers,
        iterations: fit.iterations,
        quad,
    })
}
