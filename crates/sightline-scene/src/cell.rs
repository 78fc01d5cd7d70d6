//! The cell file (TOML): which cameras a robot cell has, their calibration, and where the
//! camera sits in the robot base frame. `sightline calibrate` writes it; every tool reads it.

use crate::{CameraRig, SceneError};
use serde::{Deserialize, Serialize};
use sightline_geometry::{PoseFormat, RigidTransform};
use std::path::Path;

/// A robot cell's vision setup.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cell {
    /// Name of the cell (used in topics and reports).
    pub name: String,
    /// The pose encoding the cell's robot controller wants.
    #[serde(default = "default_pose_format")]
    pub pose_format: PoseFormat,
    /// `base_from_camera` of the color camera.
    pub base_from_camera: RigidTransform,
    /// RMS residual of the calibration that produced `base_from_camera`, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration_rms_m: Option<f64>,
    /// The cameras; optional for a cell that only records its calibration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rig: Option<CameraRig>,
}

fn default_pose_format() -> PoseFormat {
    PoseFormat::Abb
}

impl Cell {
    /// Reads a cell file; unknown keys are errors.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, SceneError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| SceneError::io(path, e))?;
        let cell: Self = toml::from_str(&text).map_err(|e| SceneError::parse(path, e))?;
        cell.rig.as_ref().map_or(Ok(()), CameraRig::validate).map_err(|e| SceneError::parse(path, e))?;
        if let Some(rms) = cell.calibration_rms_m.filter(|rms| !(rms.is_finite() && *rms >= 0.0)) {
            return Err(SceneError::parse(path, format!("calibration_rms_m = {rms} (needs a finite figure ≥ 0)")));
        }
        Ok(cell)
    }

    /// Writes the cell file.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), SceneError> {
        let path = path.as_ref();
        let text = toml::to_string_pretty(self).map_err(|e| SceneError::parse(path, e))?;
        std::fs::write(path, text).map_err(|e| SceneError::io(path, e))
    }
}
