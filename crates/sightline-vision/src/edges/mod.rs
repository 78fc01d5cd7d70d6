//! Edges, line segments and contours for the door head scan (seed 001 §V-A, Fig. 4): Canny edge
//! detection ([`canny`]), straight segments with length, score and angle and the door frame
//! as the two strongest near-vertical ones ([`segments`]), and border following with the shape
//! features of the fuzzy labeller ([`contours`]).
//!
//! The flow of a head scan frame: [`canny()`] → [`detect_segments`] → [`door_frame_lines`];
//! a mask of the segments on the door → [`find_contours`] → [`shape_features`].

pub mod canny;
pub mod contours;
pub mod segments;
#[cfg(test)]
mod tests;

pub use canny::{CannyConfig, CannyEdges, CannyThresholds, canny};
pub use contours::{BorderKind, Contour, ShapeFeatures, find_contours, shape_features};
pub use segments::{DoorFrame, LineSegment, SegmentConfig, detect_segments, door_frame_lines, near_vertical};
