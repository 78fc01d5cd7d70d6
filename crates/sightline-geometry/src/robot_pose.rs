//! Robot pose encodings, as controllers want them at the edge of the system.
//!
//! | format | position | orientation |
//! | --- | --- | --- |
//! | ABB RAPID `robtarget` | mm | quaternion `q1..q4 = w x y z` |
//! | KUKA KRL `E6POS` | mm | `A B C` degrees, `R = Rz(A)·Ry(B)·Rx(C)` |
//! | FANUC | mm | `W P R` degrees, `R = Rz(R)·Ry(P)·Rx(W)` (fixed axes x, y, z) |
//! | Universal Robots | m | rotation vector (axis × angle, radians) |
//! | ROS `geometry_msgs/Pose` | m | quaternion `x y z w` |

use crate::{GeometryError, RigidTransform, Vector3};
use nalgebra::{Quaternion, Rotation3, UnitQuaternion};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A pose encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PoseFormat {
    /// ABB: mm, quaternion w x y z.
    Abb,
    /// KUKA: mm, A B C degrees (Z-Y-X).
    Kuka,
    /// FANUC: mm, W P R degrees.
    Fanuc,
    /// Universal Robots: m, rotation vector.
    Ur,
    /// ROS: m, quaternion x y z w.
    Ros,
}

impl PoseFormat {
    /// Every format.
    pub const ALL: [PoseFormat; 5] = [Self::Abb, Self::Kuka, Self::Fanuc, Self::Ur, Self::Ros];

    /// Lower-case name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Abb => "abb",
            Self::Kuka => "kuka",
            Self::Fanuc => "fanuc",
            Self::Ur => "ur",
            Self::Ros => "ros",
        }
    }

    /// Number of values in the encoding.
    pub fn value_count(&self) -> usize {
        match self {
            Self::Abb | Self::Ros => 7,
            Self::Kuka | Self::Fanuc | Self::Ur => 6,
        }
    }

    /// Encodes `base_from_tool`.
    pub fn encode(&self, pose: &RigidTransform) -> RobotPose {
        let t = pose.translation();
        let q = pose.rotation();
        let values = match self {
            Self::Abb => {
                let mm = t * 1000.0;
                vec![mm.x, mm.y, mm.z, q.w, q.i, q.j, q.k]
            }
            Self::Kuka | Self::Fanuc => {
                let mm = t * 1000.0;
                let (roll, pitch, yaw) = q.euler_angles();
                let [roll, pitch, yaw] = [roll, pitch, yaw].map(f64::to_degrees);
                if *self == Self::Kuka {
                    vec![mm.x, mm.y, mm.z, yaw, pitch, roll]
                } else {
                    vec![mm.x, mm.y, mm.z, roll, pitch, yaw]
                }
            }
            Self::Ur => {
                let r = q.scaled_axis();
                vec![t.x, t.y, t.z, r.x, r.y, r.z]
            }
            Self::Ros => vec![t.x, t.y, t.z, q.i, q.j, q.k, q.w],
        };
        RobotPose { format: *self, values }
    }

    /// Decodes values of this format into `base_from_tool`.
    pub fn decode(&self, values: &[f64]) -> Result<RigidTransform, GeometryError> {
        let invalid = |reason: String| GeometryError::InvalidPose { format: self.name(), reason };
        if values.len() != self.value_count() {
            return Err(invalid(format!("expected {} values, got {}", self.value_count(), values.len())));
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(invalid(format!("value {i} is not finite")));
        }
        let unit_quaternion = |w: f64, x: f64, y: f64, z: f64| {
            let q = Quaternion::new(w, x, y, z);
            let norm = q.norm();
            if (norm - 1.0).abs() > 1e-3 {
                return Err(invalid(format!("quaternion norm {norm:.6} is not 1")));
            }
            Ok(UnitQuaternion::from_quaternion(q))
        };
        let v = values;
        let (translation, rotation) = match self {
            Self::Abb => (Vector3::new(v[0], v[1], v[2]) / 1000.0, unit_quaternion(v[3], v[4], v[5], v[6])?),
            Self::Kuka => (
                Vector3::new(v[0], v[1], v[2]) / 1000.0,
                UnitQuaternion::from_euler_angles(v[5].to_radians(), v[4].to_radians(), v[3].to_radians()),
            ),
            Self::Fanuc => (
                Vector3::new(v[0], v[1], v[2]) / 1000.0,
                UnitQuaternion::from_euler_angles(v[3].to_radians(), v[4].to_radians(), v[5].to_radians()),
            ),
            Self::Ur => (
                Vector3::new(v[0], v[1], v[2]),
                UnitQuaternion::from_rotation_matrix(&Rotation3::from_scaled_axis(Vector3::new(v[3], v[4], v[5]))),
            ),
            Self::Ros => (Vector3::new(v[0], v[1], v[2]), unit_quaternion(v[6], v[3], v[4], v[5])?),
        };
        Ok(RigidTransform::from_parts(rotation, translation))
    }
}

impl fmt::Display for PoseFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for PoseFormat {
    type Err = GeometryError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL.into_iter().find(|f| f.name().eq_ignore_ascii_case(s)).ok_or_else(|| GeometryError::InvalidPose {
            format: "unknown",
            reason: format!("unknown pose format {s:?} (expected abb, kuka, fanuc, ur or ros)"),
        })
    }
}

/// Pose values in one controller's encoding.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotPose {
    /// The encoding.
    pub format: PoseFormat,
    /// The values, in the order of the table in this module's doc.
    pub values: Vec<f64>,
}

impl fmt::Display for RobotPose {
    /// Space-separated values: mm and quaternions to 0.01 mm / 1e-6, metres to 1e-5.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let decimals = |i: usize| match (self.format, i) {
            (PoseFormat::Abb | PoseFormat::Kuka | PoseFormat::Fanuc, 0..=2) => 2,
            (PoseFormat::Kuka | PoseFormat::Fanuc, _) => 4,
            (PoseFormat::Ur | PoseFormat::Ros, 0..=2) => 5,
            _ => 6,
        };
        for (i, v) in self.values.iter().enumerate() {
            if i > 0 {
                f.write_str(" ")?;
            }
            write!(f, "{:.*}", decimals(i), v)?;
        }
        Ok(())
    }
}
