//! Geometry core of sightline: camera and depth models, rigid transforms with named frames,
//! Kabsch calibration, plane fitting, one seeded RANSAC engine, rays and robot pose encodings.
//!
//! Conventions (see `docs/FORMAT.md`): metres and radians inside; transforms are named
//! `a_from_b` (`base_from_camera * point_in_camera`); pixel centres sit at integer coordinates
//! (OpenCV's convention). This crate knows nothing of images or sockets.
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod camera;
pub mod cloud;
pub mod depth;
pub mod depth_noise;
mod error;
pub mod kabsch;
pub mod median;
pub mod plane;
pub mod polygon;
pub mod ransac;
pub mod registration;
pub mod robot_pose;
pub mod tool_frame;
pub mod transform;

pub use camera::{Distortion, PinholeCamera, UndistortMap};
pub use cloud::{OrganizedCloud, back_project};
pub use depth::{DepthEncoding, DepthImage};
pub use depth_noise::{DepthNoiseModel, KinectV1Noise};
pub use error::GeometryError;
pub use kabsch::{KabschFit, kabsch};
pub use median::median_in_place;
pub use plane::{Plane, PlaneEstimator, PlaneFit, Ray, fit_plane};
pub use ransac::{Estimator, RansacConfig, RansacError, RansacFit, ransac};
pub use registration::{DepthRegistration, NoDepth, NoDepthReason, PixelWindow};
pub use robot_pose::{PoseFormat, RobotPose};
pub use tool_frame::tool_frame;
pub use transform::RigidTransform;

/// 3D point, metres.
pub type Point3 = nalgebra::Point3<f64>;
/// 3D vector, metres.
pub type Vector3 = nalgebra::Vector3<f64>;
/// 2D pixel position (x right, y down; integer coordinates at pixel centres).
pub type Pixel = nalgebra::Point2<f64>;
