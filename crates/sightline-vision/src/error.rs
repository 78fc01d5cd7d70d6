//! The one error type of the crate.

use sightline_geometry::ransac::RansacError;

/// Why a vision stage could not produce its result. Every variant carries the offending values.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VisionError {
    /// The image has no pixels.
    #[error("image is empty ({width}x{height})")]
    EmptyImage {
        /// Width of the image, px.
        width: u32,
        /// Height of the image, px.
        height: u32,
    },
    /// The image is smaller than a stage needs (e.g. the 31 px descriptor patch plus its border).
    #[error("image {width}x{height} is smaller than the minimum {min_width}x{min_height}")]
    ImageTooSmall {
        /// Width of the image, px.
        width: u32,
        /// Height of the image, px.
        height: u32,
        /// Smallest width accepted, px.
        min_width: u32,
        /// Smallest height accepted, px.
        min_height: u32,
    },
    /// A parameter is outside its valid range.
    #[error("invalid parameter {name} = {value}: {reason}")]
    InvalidParameter {
        /// Name of the parameter.
        name: &'static str,
        /// Its value, as given.
        value: f64,
        /// What the valid range is.
        reason: &'static str,
    },
    /// A region of interest does not lie inside the image.
    #[error("ROI x={x} y={y} {width}x{height} is not inside the {image_width}x{image_height} image")]
    RoiOutOfBounds {
        /// Left column of the ROI.
        x: u32,
        /// Top row of the ROI.
        y: u32,
        /// Width of the ROI.
        width: u32,
        /// Height of the ROI.
        height: u32,
        /// Width of the image.
        image_width: u32,
        /// Height of the image.
        image_height: u32,
    },
    /// A polygon mask has fewer than 3 vertices or no area inside the image.
    #[error("polygon with {vertices} vertices covers no pixel of the {image_width}x{image_height} image")]
    EmptyPolygon {
        /// Number of vertices given.
        vertices: usize,
        /// Width of the image.
        image_width: u32,
        /// Height of the image.
        image_height: u32,
    },
    /// A step needs a grayscale image but got a colour one, or the other way round.
    #[error("step {step} needs a {expected} image")]
    WrongImageKind {
        /// The step that refused the image.
        step: &'static str,
        /// The kind it needs (`"gray"` or `"rgb"`).
        expected: &'static str,
    },
    /// No keypoint passed the detector on this image.
    #[error("no features found on the {width}x{height} image (FAST threshold {fast_threshold})")]
    NoFeatures {
        /// Width of the image.
        width: u32,
        /// Height of the image.
        height: u32,
        /// The FAST threshold used.
        fast_threshold: u8,
    },
    /// A feature set handed to matching has no descriptors.
    #[error("the {which} feature set is empty")]
    EmptyFeatureSet {
        /// `"reference"`/`"scene"` or `"query"`/`"train"`.
        which: &'static str,
    },
    /// Keypoints and descriptors of a feature set disagree in number.
    #[error("feature set has {keypoints} keypoints but {descriptors} descriptors")]
    FeatureCountMismatch {
        /// Number of keypoints.
        keypoints: usize,
        /// Number of descriptors.
        descriptors: usize,
    },
    /// Fewer correspondences than a homography needs.
    #[error("{found} correspondences, at least {needed} needed")]
    TooFewCorrespondences {
        /// Correspondences available.
        found: usize,
        /// Correspondences needed.
        needed: usize,
    },
    /// The homography could not be computed from these points (collinear, coincident…).
    #[error("degenerate point configuration: no homography from {points} correspondences")]
    DegenerateHomography {
        /// Correspondences used.
        points: usize,
    },
    /// A point to be read lies outside the image (or within one pixel of its right or bottom
    /// edge, where a bilinear read has no neighbour).
    #[error("point ({x}, {y}) is outside the {width}x{height} image")]
    PointOutsideImage {
        /// Column of the point, px.
        x: f64,
        /// Row of the point, px.
        y: f64,
        /// Width of the image.
        width: u32,
        /// Height of the image.
        height: u32,
    },
    /// The robust estimator found no acceptable model.
    #[error(transparent)]
    Ransac(#[from] RansacError),
}
