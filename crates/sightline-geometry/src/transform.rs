//! Rigid transforms between named frames.
//!
//! A `RigidTransform` named `a_from_b` maps a point expressed in frame b to frame a:
//! `point_in_a = a_from_b * point_in_b`, and composes as `a_from_c = a_from_b * b_from_c`.
//! Serialized as `{ "rotation": [9 numbers, row-major], "translation": [x, y, z] }` (metres).

use crate::{GeometryError, Point3, Vector3};
use nalgebra::{Isometry3, Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::ops::Mul;

/// A proper rigid motion (rotation with det = +1, then translation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidTransform(pub Isometry3<f64>);

impl RigidTransform {
    /// The identity.
    pub fn identity() -> Self {
        Self(Isometry3::identity())
    }

    /// From a unit quaternion and a translation.
    pub fn from_parts(rotation: UnitQuaternion<f64>, translation: Vector3) -> Self {
        Self(Isometry3::from_parts(Translation3::from(translation), rotation))
    }

    /// From a rotation matrix (checked orthonormal with det +1 to 1e-6) and a translation.
    pub fn from_matrix_parts(rotation: Matrix3<f64>, translation: Vector3) -> Result<Self, GeometryError> {
        if rotation.iter().chain(translation.iter()).any(|v| !v.is_finite()) {
            return Err(GeometryError::NonFinite { what: "rigid transform", index: 0 });
        }
        let orthogonality = (rotation.transpose() * rotation - Matrix3::identity()).abs().max();
        if orthogonality > 1e-6 || (rotation.determinant() - 1.0).abs() > 1e-6 {
            return Err(GeometryError::Degenerate(format!(
                "rotation is not orthonormal with det +1 (|RᵀR − I| = {orthogonality:.2e}, det = {:.6})",
                rotation.determinant()
            )));
        }
        let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rotation));
        Ok(Self::from_parts(rotation, translation))
    }

    /// A pure translation.
    pub fn from_translation(translation: Vector3) -> Self {
        Self::from_parts(UnitQuaternion::identity(), translation)
    }

    /// A camera pose looking from `eye` towards `target`, with image "up" close to `up`.
    /// The result is `world_from_camera` for a camera with x right, y down, z forward.
    pub fn look_at(eye: Point3, target: Point3, up: Vector3) -> Result<Self, GeometryError> {
        let z = (target - eye)
            .try_normalize(1e-12)
            .ok_or_else(|| GeometryError::Degenerate("look_at: eye and target coincide".to_string()))?;
        let x = z
            .cross(&up)
            .try_normalize(1e-12)
            .ok_or_else(|| GeometryError::Degenerate("look_at: view direction parallel to up".to_string()))?;
        let y = z.cross(&x);
        Self::from_matrix_parts(Matrix3::from_columns(&[x, y, z]), eye.coords)
    }

    /// The rotation as a unit quaternion.
    pub fn rotation(&self) -> UnitQuaternion<f64> {
        self.0.rotation
    }

    /// The rotation as a matrix.
    pub fn rotation_matrix(&self) -> Matrix3<f64> {
        self.0.rotation.to_rotation_matrix().into_inner()
    }

    /// The translation.
    pub fn translation(&self) -> Vector3 {
        self.0.translation.vector
    }

    /// 4×4 homogeneous matrix.
    pub fn to_matrix(&self) -> Matrix4<f64> {
        self.0.to_homogeneous()
    }

    /// The inverse (`b_from_a` for `a_from_b`).
    pub fn inverse(&self) -> Self {
        Self(self.0.inverse())
    }

    /// Applies the transform to a point.
    pub fn transform_point(&self, point: &Point3) -> Point3 {
        self.0.transform_point(point)
    }

    /// Rotates a direction (no translation).
    pub fn transform_vector(&self, vector: &Vector3) -> Vector3 {
        self.0.transform_vector(vector)
    }

    /// Rotation angle between two transforms, radians, and translation distance, metres.
    pub fn distance_to(&self, other: &Self) -> (f64, f64) {
        (self.0.rotation.angle_to(&other.0.rotation), (self.translation() - other.translation()).norm())
    }
}

impl Default for RigidTransform {
    fn default() -> Self {
        Self::identity()
    }
}

impl Mul for RigidTransform {
    type Output = RigidTransform;
    fn mul(self, rhs: RigidTransform) -> RigidTransform {
        RigidTransform(self.0 * rhs.0)
    }
}

impl Mul<Point3> for RigidTransform {
    type Output = Point3;
    fn mul(self, rhs: Point3) -> Point3 {
        self.transform_point(&rhs)
    }
}

impl Mul<&Point3> for &RigidTransform {
    type Output = Point3;
    fn mul(self, rhs: &Point3) -> Point3 {
        self.transform_point(rhs)
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RigidTransformRepr {
    rotation: [f64; 9],
    translation: [f64; 3],
}

impl Serialize for RigidTransform {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let r = self.rotation_matrix();
        let mut rotation = [0.0; 9];
        for row in 0..3 {
            for col in 0..3 {
                rotation[row * 3 + col] = r[(row, col)];
            }
        }
        let t = self.translation();
        RigidTransformRepr { rotation, translation: [t.x, t.y, t.z] }.serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for RigidTransform {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let repr = RigidTransformRepr::deserialize(deserializer)?;
        let rotation = Matrix3::from_row_slice(&repr.rotation);
        RigidTransform::from_matrix_parts(rotation, Vector3::from(repr.translation)).map_err(serde::de::Error::custom)
    }
}
