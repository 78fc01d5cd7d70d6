//! Image processing for sightline: preprocessing and colour segmentation, ORB keypoints and
//! descriptors, Hamming matching, and RANSAC homographies for planar marks.
//!
//! Conventions (see the workspace DESIGN.md):
//! * pixel centres are at integer coordinates (OpenCV's convention): the top-left pixel covers
//!   `[-0.5, 0.5]²` and keypoint `(0.0, 0.0)` is its centre;
//! * every random choice takes an explicit seed ([`RansacConfig::seed`]);
//! * every failure says why, with the offending values ([`VisionError`]).
//!
//! The flow for a planar mark is
//! [`preprocess`] → [`features::detect_and_compute`] → [`matching::match_descriptors`] →
//! [`homography::estimate_homography`] → [`homography::refine_homography`] →
//! [`homography::Homography::check_rectangle`], or in one call [`match_planar`].
//!
//! [`RansacConfig::seed`]: sightline_geometry::ransac::RansacConfig

#![deny(missing_docs)]

mod error;
pub mod features;
pub mod homography;
pub mod matching;
mod planar;
pub mod preprocess;
pub mod remap;
pub mod synthetic;

pub use error::VisionError;
pub use planar::{PlanarConfig, PlanarMatch, match_planar};
