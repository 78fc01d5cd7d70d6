//! Back-projection of a depth image into an organized point cloud (seed 003 Eq. 2):
//! `P_c(u, v) = d(u, v) · [(u − c_x)/f_x, (v − c_y)/f_y, 1]ᵀ`, with distortion removed from the
//! ray through each pixel. The rays are computed once per camera ([`BackProjector`]); each frame
//! then costs one multiply per coordinate, parallel over rows, with no per-pixel allocation.

use crate::{DepthImage, GeometryError, PinholeCamera, RigidTransform};
use nalgebra::Point3;
use rayon::prelude::*;

/// A point per depth pixel, row-major, with a validity mask; invalid points are NaN.
#[derive(Debug, Clone, PartialEq)]
pub struct OrganizedCloud {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Points in the frame the cloud was expressed in (camera, unless transformed).
    pub points: Vec<Point3<f32>>,
    /// True where the depth was valid.
    pub valid: Vec<bool>,
}

impl OrganizedCloud {
    /// Iterator over the valid points.
    pub fn valid_points(&self) -> impl Iterator<Item = &Point3<f32>> + '_ {
        self.points.iter().zip(&self.valid).filter(|(_, v)| **v).map(|(p, _)| p)
    }

    /// Number of valid points.
    pub fn valid_count(&self) -> usize {
        self.valid.iter().filter(|v| **v).count()
    }

    /// Point at a pixel, `None` when invalid or outside.
    pub fn get(&self, u: u32, v: u32) -> Option<Point3<f32>> {
        if u >= self.width || v >= self.height {
            return None;
        }
        let i = v as usize * self.width as usize + u as usize;
        self.valid[i].then_some(self.points[i])
    }

    /// Re-expresses every point with `to_from_cloud` (e.g. `base_from_camera`).
    pub fn transform(&mut self, to_from_cloud: &RigidTransform) {
        let m = to_from_cloud.to_matrix().cast::<f32>();
        self.points.par_iter_mut().zip(self.valid.par_iter()).for_each(|(p, valid)| {
            if *valid {
                *p = m.transform_point(p);
            }
        });
    }
}

/// Precomputed normalized rays of a camera, for repeated back-projection.
#[derive(Debug, Clone)]
pub struct BackProjector {
    camera: PinholeCamera,
    rays: Vec<(f32, f32)>,
}

impl BackProjector {
    /// Computes the undistorted ray of every pixel.
    pub fn new(camera: &PinholeCamera) -> Self {
        let rays = (0..camera.height)
            .flat_map(|v| (0..camera.width).map(move |u| (u, v)))
            .map(|(u, v)| {
                let (x, y) = camera.normalized(&crate::Pixel::new(u as f64, v as f64));
                (x as f32, y as f32)
            })
            .collect();
        Self { camera: *camera, rays }
    }

    /// The camera this projector was built for.
    pub fn camera(&self) -> &PinholeCamera {
        &self.camera
    }

    /// The undistorted normalized ray `(x, y)` (at z = 1) of every pixel, row-major.
    pub fn rays(&self) -> &[(f32, f32)] {
        &self.rays
    }

    /// Back-projects one depth image (which must have the camera's size) into `out`, reusing its
    /// buffers.
    pub fn project_into(&self, depth: &DepthImage, out: &mut OrganizedCloud) -> Result<(), GeometryError> {
        if depth.width() != self.camera.width || depth.height() != self.camera.height {
            return Err(GeometryError::SizeMismatch {
                what: "depth image for this camera",
                width: self.camera.width,
                height: self.camera.height,
                expected: self.camera.pixel_count(),
                found: depth.as_slice().len(),
            });
        }
        let n = self.rays.len();
        out.width = self.camera.width;
        out.height = self.camera.height;
        out.points.resize(n, Point3::origin());
        out.valid.resize(n, false);
        const CHUNK: usize = 4096;
        out.points
            .par_chunks_mut(CHUNK)
            .zip(out.valid.par_chunks_mut(CHUNK))
            .zip(depth.as_slice().par_chunks(CHUNK).zip(self.rays.par_chunks(CHUNK)))
            .for_each(|((points, valid), (zs, rays))| {
                for (((p, ok), &z), &(x, y)) in points.iter_mut().zip(valid.iter_mut()).zip(zs).zip(rays) {
                    *ok = !z.is_nan();
                    *p = Point3::new(x * z, y * z, z);
                }
            });
        Ok(())
    }

    /// Back-projects one depth image into a new cloud.
    pub fn project(&self, depth: &DepthImage) -> Result<OrganizedCloud, GeometryError> {
        let mut out = OrganizedCloud { width: 0, height: 0, points: Vec::new(), valid: Vec::new() };
        self.project_into(depth, &mut out)?;
        Ok(out)
    }
}

/// Back-projects a depth image with `camera` (one-off; keep a [`BackProjector`] for streams).
pub fn back_project(depth: &DepthImage, camera: &PinholeCamera) -> Result<OrganizedCloud, GeometryError> {
    BackProjector::new(camera).project(depth)
}
