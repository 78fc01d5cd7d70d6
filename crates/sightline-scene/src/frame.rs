use serde::{Deserialize, Serialize};
use sightline_geometry::{DepthImage, PinholeCamera, RigidTransform};

/// The cameras of one capture: a color camera and, optionally, a depth camera with its pose
/// relative to the color camera (identity when depth is registered to color).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraRig {
    /// The color camera.
    pub color: PinholeCamera,
    /// The depth camera; `None` for a 2D camera.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth: Option<PinholeCamera>,
    /// `color_from_depth`: a point in the depth camera frame, expressed in the color camera frame.
    #[serde(default)]
    pub color_from_depth: RigidTransform,
}

impl CameraRig {
    /// Checks both cameras ([`PinholeCamera::validate`]); the message names `rig.color` or
    /// `rig.depth`.
    pub fn validate(&self) -> Result<(), String> {
        let cameras = [("rig.color", Some(&self.color)), ("rig.depth", self.depth.as_ref())];
        for (name, camera) in cameras.into_iter().filter_map(|(name, camera)| Some((name, camera?))) {
            camera.validate().map_err(|error| format!("{name}: {error}"))?;
        }
        Ok(())
    }

    /// A registered RGB-D camera (depth pixels coincide with color pixels).
    pub fn registered(camera: PinholeCamera) -> Self {
        Self { color: camera, depth: Some(camera), color_from_depth: RigidTransform::identity() }
    }

    /// A color-only camera.
    pub fn color_only(camera: PinholeCamera) -> Self {
        Self { color: camera, depth: None, color_from_depth: RigidTransform::identity() }
    }
}

/// One capture: color image, optional depth, the cameras and the color camera's pose in the robot
/// base frame at capture time.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Index in its sequence.
    pub index: usize,
    /// Capture time, seconds (sequence-relative or epoch).
    pub timestamp_s: f64,
    /// The color image.
    pub color: image::RgbImage,
    /// Depth in metres in the depth camera's pixels (NaN = no reading).
    pub depth: Option<DepthImage>,
    /// The cameras.
    pub rig: CameraRig,
    /// `base_from_camera` for the color camera.
    pub base_from_camera: RigidTransform,
}

impl Frame {
    /// `base_from_depth_camera` (= `base_from_camera * color_from_depth`).
    pub fn base_from_depth_camera(&self) -> RigidTransform {
        self.base_from_camera * self.rig.color_from_depth
    }
}
