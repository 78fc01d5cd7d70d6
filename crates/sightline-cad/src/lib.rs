//! CAD meshes for the belt application (seed 002): STL in and out, the closed solid's centre of
//! mass, its convex hull, and the part's stable resting poses with the height of its point of
//! interest in each, ranked by how likely a dropped part ends in them.
//!
//! Units are the mesh's own (an STL has none): heights come out in them, tolerances are relative
//! to the mesh's bounding-box diagonal.
#![deny(missing_docs)]
#![forbid(unsafe_code)]

mod error;
pub mod hull;
pub mod mesh;
pub mod poses;

pub use error::CadError;
pub use hull::{ConvexHull, Facet, convex_hull_2d};
pub use mesh::{MassProperties, Mesh};
pub use poses::{COPLANAR_TOLERANCE, ClassOptions, PoseClass, RestingPose, StablePoses, stable_poses};
