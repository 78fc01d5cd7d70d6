//! Why a candidate is not a detection: the verdict of each gate of recognition and localization
//! (seed 000's recognition step and this application's gates on top of it), with the numbers
//! that decided.

use serde::{Deserialize, Serialize};
use std::fmt;

/// Why a candidate is not a detection. Every variant carries the numbers that decided.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "gate", rename_all = "snake_case")]
pub enum Rejection {
    /// The detection image gave no keypoints.
    NoSceneFeatures {
        /// What the feature stage said.
        message: String,
    },
    /// Too few descriptor matches to try a homography.
    TooFewMatches {
        /// Matches found.
        found: usize,
        /// Matches needed.
        needed: usize,
    },
    /// No homography gathered enough inliers.
    TooFewInliers {
        /// Best consensus found (0 when RANSAC found no model at all).
        found: usize,
        /// Inliers needed.
        needed: usize,
    },
    /// A weak hit (a similarity that passed on lower bars than a homography's) whose
    /// appearance agrees over too few cells.
    TooFewAgreeing {
        /// Cells that agree.
        agreeing: usize,
        /// Cells that must.
        needed: usize,
    },
    /// Too few inliers are features matched to this mark alone: the rest are shared with its
    /// look-alikes (the same name or digits printed at the same place), so the consensus is as
    /// much theirs.
    SharedPrint {
        /// Inliers on this mark's own features.
        own: usize,
        /// Own inliers needed.
        needed: usize,
    },
    /// The projected mark is not a convex quadrilateral (or maps to infinity).
    NotConvex,
    /// The projected mark is mirrored.
    Mirrored,
    /// The projected mark's area is implausible for its size.
    Area {
        /// Projected area over the reference's area.
        ratio: f64,
        /// Smallest accepted.
        min: f64,
        /// Largest accepted.
        max: f64,
    },
    /// The projected mark's aspect ratio differs from the reference's.
    Aspect {
        /// Projected aspect.
        found: f64,
        /// Reference aspect.
        expected: f64,
        /// Largest relative error accepted.
        tolerance: f64,
    },
    /// A corner angle of the projected mark is too far from 90°.
    Skew {
        /// Largest deviation, degrees.
        deg: f64,
        /// Largest accepted, degrees.
        max: f64,
    },
    /// The inliers cover too little of the mark.
    InlierExtent {
        /// Fraction of the width covered.
        width: f64,
        /// Fraction of the height covered.
        height: f64,
        /// Smallest accepted.
        min: f64,
    },
    /// At its measured depth the mark has the wrong physical size.
    PhysicalSize {
        /// Measured width, mm.
        width_mm: f64,
        /// Measured height, mm.
        height_mm: f64,
        /// Catalog width, mm.
        expected_width_mm: f64,
        /// Catalog height, mm.
        expected_height_mm: f64,
        /// Largest relative error accepted.
        tolerance: f64,
    },
    /// Where the mark is seen, it does not look like its reference (module `verify`).
    Appearance {
        /// Cells that correlate with the reference.
        agreeing: usize,
        /// Textured cells that do not, and are not hidden.
        contradicting: usize,
        /// Contradicting cells excused: something nearer than the mark stands there.
        hidden: usize,
        /// Largest fraction of contradicting cells accepted.
        max_fraction: f64,
    },
    /// Another detection with more inliers covers the same place.
    Overlap {
        /// The stronger detection, `kind:id`.
        stronger: String,
        /// Its inliers.
        stronger_inliers: usize,
    },
}

impl fmt::Display for Rejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Rejection::NoSceneFeatures { message } => write!(f, "no keypoints in the detection image ({message})"),
            Rejection::TooFewMatches { found, needed } => {
                write!(f, "{found} descriptor matches, at least {needed} needed")
            }
            Rejection::TooFewInliers { found, needed } => {
                write!(f, "{found} homography inliers, at least {needed} needed")
            }
            Rejection::SharedPrint { own, needed } => write!(
                f,
                "{own} inliers on the mark's own features, at least {needed} needed (the rest are shared with look-alike marks)"
            ),
            Rejection::NotConvex => write!(f, "projected mark is not a convex quadrilateral"),
            Rejection::Mirrored => write!(f, "projected mark is mirrored"),
            Rejection::Area { ratio, min, max } => {
                write!(f, "projected area ratio {ratio:.2} outside [{min:.2}, {max:.2}]")
            }
            Rejection::Aspect { found, expected, tolerance } => write!(
                f,
                "projected aspect {found:.2} vs reference {expected:.2} (error {:.0} % > {:.0} %)",
                100.0 * (found / expected - 1.0).abs(),
                100.0 * tolerance
            ),
            Rejection::Skew { deg, max } => write!(f, "corner skew {deg:.1} deg > {max:.1} deg"),
            Rejection::InlierExtent { width, height, min } => write!(
                f,
                "inliers cover {:.0} % x {:.0} % of the mark, at least {:.0} % needed",
                100.0 * width,
                100.0 * height,
                100.0 * min
            ),
            Rejection::PhysicalSize { width_mm, height_mm, expected_width_mm, expected_height_mm, tolerance } => {
                write!(
                    f,
                    "measured size {width_mm:.1} x {height_mm:.1} mm vs {expected_width_mm:.1} x {expected_height_mm:.1} mm (tolerance {:.0} %)",
                    100.0 * tolerance
                )
            }
            Rejection::TooFewAgreeing { agreeing, needed } => write!(
                f,
                "a weak hit (a similarity on lower bars than a homography's), so at least {needed} cells must agree; {agreeing} do"
            ),
            Rejection::Appearance { agreeing, contradicting, hidden, max_fraction } => write!(
                f,
                "looks unlike its reference: {contradicting} cells contradict, {agreeing} agree ({hidden} hidden excused), at most {:.0} % may contradict",
                100.0 * max_fraction
            ),
            Rejection::Overlap { stronger, stronger_inliers } => {
                write!(f, "overlaps {stronger} with {stronger_inliers} inliers")
            }
        }
    }
}
