//! Tool frame on a part (seed 003 Eq. 4–5): with the part normal `z_n` and the world x axis
//! `x_w` as reference, `y_n = z_n × x_w` and `x_n = y_n × z_n`; `[x_n y_n z_n]` is the tool's
//! orientation in the world (base) frame, returned as a unit quaternion.

use crate::{GeometryError, Point3, RigidTransform, Vector3};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion};

/// Orientation whose z axis is `normal` and whose x axis is as close as possible to `reference_x`.
pub fn tool_frame(normal: &Vector3, reference_x: &Vector3) -> Result<UnitQuaternion<f64>, GeometryError> {
    let z_n = normal
        .try_normalize(1e-12)
        .ok_or_else(|| GeometryError::Degenerate("tool frame: normal has zero length".to_string()))?;
    let y_n = z_n.cross(reference_x).try_normalize(1e-9).ok_or_else(|| {
        GeometryError::Degenerate(format!("tool frame: normal {z_n:?} is parallel to the reference axis"))
    })?;
    let x_n = y_n.cross(&z_n);
    let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x_n, y_n, z_n]));
    Ok(UnitQuaternion::from_rotation_matrix(&rotation))
}

/// `base_from_tool` at `position` with the tool frame of [`tool_frame`].
pub fn tool_pose(position: &Point3, normal: &Vector3, reference_x: &Vector3) -> Result<RigidTransform, GeometryError> {
    Ok(RigidTransform::from_parts(tool_frame(normal, reference_x)?, position.coords))
}
