use thiserror::Error;

/// Errors of the geometry core; each names the offending values.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GeometryError {
    /// Fewer point pairs than an estimator needs.
    #[error("need at least {needed} point pairs, got {found}")]
    TooFewPoints {
        /// Pairs given.
        found: usize,
        /// Pairs needed.
        needed: usize,
    },
    /// Two point sets of different lengths.
    #[error("point sets differ in length: {left} vs {right}")]
    LengthMismatch {
        /// First set's length.
        left: usize,
        /// Second set's length.
        right: usize,
    },
    /// A NaN or infinite coordinate.
    #[error("non-finite value in {what} at index {index}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Where.
        index: usize,
    },
    /// Points that do not span the needed dimensions (collinear for Kabsch and planes).
    #[error("degenerate input: {0}")]
    Degenerate(String),
    /// An image buffer whose size does not match its declared dimensions.
    #[error("{what} has {found} values but {width}x{height} needs {expected}")]
    SizeMismatch {
        /// Which buffer.
        what: &'static str,
        /// Declared width.
        width: u32,
        /// Declared height.
        height: u32,
        /// Values expected.
        expected: usize,
        /// Values found.
        found: usize,
    },
    /// A camera parameter that is not usable (zero focal length, zero size).
    #[error("invalid camera: {0}")]
    InvalidCamera(String),
    /// A depth encoding or range that cannot be right (a non-positive scale, min above max).
    #[error("invalid depth: {0}")]
    InvalidDepth(String),
    /// A depth noise model figure that is negative or not finite.
    #[error("invalid depth noise model: {field} = {value}")]
    InvalidDepthNoise {
        /// Which figure.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A pose encoding with the wrong number of values or a non-unit rotation.
    #[error("invalid {format} pose: {reason}")]
    InvalidPose {
        /// Encoding name.
        format: &'static str,
        /// What is wrong.
        reason: String,
    },
}
