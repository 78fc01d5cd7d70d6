//! The 3D point behind a *color* pixel of an unregistered RGB-D pair (Kinect V2: 1920×1080
//! color, 512×424 depth, different fields of view).
//!
//! Every valid depth pixel is back-projected, moved into the color camera with
//! `color_from_depth`, and splatted into a color-sized z-buffer (nearest surface wins). A query
//! takes the median of the valid z-buffer samples in a small window around the pixel, so a single
//! dropout or a flying pixel does not decide the answer; with no sample it says why
//! ([`NoDepthReason`]): the pixel is outside the depth camera's view, or inside it where the
//! sensor gave no reading.

use crate::cloud::BackProjector;
use crate::{DepthImage, GeometryError, PinholeCamera, Pixel, Point3, RigidTransform};
use serde::{Deserialize, Serialize};

/// Why no 3D point could be given for a color pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoDepthReason {
    /// The pixel lies outside the color image.
    OutsideColorImage,
    /// The depth camera does not see this pixel's ray (outside its field of view).
    OutsideDepthView,
    /// The depth camera sees it but had no valid reading in the window (dropout, absorbing or
    /// specular surface, out of range).
    InvalidDepth,
    /// The frame carries no depth image at all.
    NoDepthImage,
    /// The pixel lies outside the window the depth was registered for
    /// ([`DepthRegistration::with_projector_in`]).
    OutsideRegisteredWindow,
}

/// A rectangle of color pixels `[x0, y0, x1, y1)`.
pub type PixelWindow = [u32; 4];

/// No depth for a pixel, and why.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[error("no depth at color pixel ({:.1}, {:.1}): {reason:?}", pixel.x, pixel.y)]
pub struct NoDepth {
    /// The queried pixel.
    pub pixel: Pixel,
    /// Why.
    pub reason: NoDepthReason,
}

/// Depth splatted into the color camera, ready for per-pixel queries.
#[derive(Debug, Clone)]
pub struct DepthRegistration {
    color_camera: PinholeCamera,
    depth_camera: PinholeCamera,
    depth_from_color: RigidTransform,
    /// The color pixels registered, `[x0, y0, x1, y1)`.
    window: PixelWindow,
    /// z in the color camera frame per color pixel of the window, row by row, NaN where
    /// nothing landed.
    z_in_color: Vec<f32>,
}

/// Bounds `[x_min, x_max, y_min, y_max]` of the undistorted normalized coordinates of the color
/// pixels in `window`, widened by two pixels: the extremes of a smooth lens map lie on the
/// window's edge, sampled every 4 pixels.
fn normalized_bounds(camera: &PinholeCamera, window: PixelWindow) -> [f64; 4] {
    let [x0, y0, x1, y1] = window.map(|v| f64::from(v) - 0.5);
    let edge = |a: f64, b: f64| {
        let steps = ((b - a) / 4.0).ceil().max(1.0) as usize;
        (0..=steps).map(move |i| a + (b - a) * i as f64 / steps as f64)
    };
    let boundary = edge(x0, x1)
        .flat_map(|x| [Pixel::new(x, y0), Pixel::new(x, y1)])
        .chain(edge(y0, y1).flat_map(|y| [Pixel::new(x0, y), Pixel::new(x1, y)]));
    let mut b = [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY];
    for p in boundary {
        let (x, y) = camera.normalized(&p);
        b = [b[0].min(x), b[1].max(x), b[2].min(y), b[3].max(y)];
    }
    let (mx, my) = (2.0 / camera.fx, 2.0 / camera.fy);
    [b[0] - mx, b[1] + mx, b[2] - my, b[3] + my]
}

/// Distances at which a color ray is tested against the depth camera's view.
const VIEW_TEST_DEPTHS_M: [f64; 5] = [0.5, 1.0, 2.0, 4.0, 8.0];

impl DepthRegistration {
    /// Splats `depth` (seen by `depth_camera`) into `color_camera`.
    pub fn new(
        depth: &DepthImage,
        depth_camera: &PinholeCamera,
        color_camera: &PinholeCamera,
        color_from_depth: &RigidTransform,
    ) -> Result<Self, GeometryError> {
        depth_camera.validate()?;
        Self::with_projector(depth, &BackProjector::new(depth_camera), color_camera, color_from_depth)
    }

    /// As [`DepthRegistration::new`], reusing the depth camera's precomputed rays: a stream of
    /// frames from one sensor pays the per-pixel undistortion once, not per frame.
    pub fn with_projector(
        depth: &DepthImage,
        projector: &BackProjector,
        color_camera: &PinholeCamera,
        color_from_depth: &RigidTransform,
    ) -> Result<Self, GeometryError> {
        let all = [0, 0, color_camera.width, color_camera.height];
        Self::with_projector_in(depth, projector, color_camera, color_from_depth, all)
    }

    /// As [`DepthRegistration::with_projector`] for the color pixels of `window` only (clipped
    /// to the image): when only a few regions are queried (the marks found in a frame) the
    /// z-buffer is that much smaller. Queries outside give
    /// [`NoDepthReason::OutsideRegisteredWindow`].
    pub fn with_projector_in(
        depth: &DepthImage,
        projector: &BackProjector,
        color_camera: &PinholeCamera,
        color_from_depth: &RigidTransform,
        window: PixelWindow,
    ) -> Result<Self, GeometryError> {
        let depth_camera = projector.camera();
        depth_camera.validate()?;
        color_camera.validate()?;
        if depth.width() != depth_camera.width || depth.height() != depth_camera.height {
            return Err(GeometryError::SizeMismatch {
                what: "depth image for the depth camera",
                width: depth_camera.width,
                height: depth_camera.height,
                expected: depth_camera.pixel_count(),
                found: depth.as_slice().len(),
            });
        }
        let x1 = window[2].min(color_camera.width);
        let y1 = window[3].min(color_camera.height);
        let window = [window[0].min(x1), window[1].min(y1), x1, y1];
        let (x0, y0) = (f64::from(window[0]), f64::from(window[1]));
        let (ww, wh) = ((window[2] - window[0]) as usize, (window[3] - window[1]) as usize);
        let mut z_in_color = vec![f32::NAN; ww * wh];
        if ww > 0 && wh > 0 {
            // Most points land outside a small window: a test on the undistorted ray (no division,
            // no distortion polynomial) sheds them before the exact projection.
            let [xa, xb, ya, yb] = normalized_bounds(color_camera, window).map(|v| v as f32);
            let m = color_from_depth.to_matrix().cast::<f32>();
            for (&z, &(rx, ry)) in depth.as_slice().iter().zip(projector.rays()) {
                let q = m.transform_point(&nalgebra::Point3::new(rx * z, ry * z, z));
                // False for NaN depth as well.
                if !(q.z > 0.0 && q.x >= xa * q.z && q.x <= xb * q.z && q.y >= ya * q.z && q.y <= yb * q.z) {
                    continue;
                }
                let Some(px) = color_camera.project(&q.cast::<f64>()) else { continue };
                // Nearest pixel, as `round`, without the libm call.
                let (u, v) = (px.x - x0 + 0.5, px.y - y0 + 0.5);
                if !(u >= 0.0 && v >= 0.0 && u < ww as f64 && v < wh as f64) {
                    continue;
                }
                let slot = &mut z_in_color[v as usize * ww + u as usize];
                if slot.is_nan() || q.z < *slot {
                    *slot = q.z;
                }
            }
        }
        Ok(Self {
            color_camera: *color_camera,
            depth_camera: *depth_camera,
            depth_from_color: color_from_depth.inverse(),
            window,
            z_in_color,
        })
    }

    /// The color camera.
    pub fn color_camera(&self) -> &PinholeCamera {
        &self.color_camera
    }

    /// The 3D point (color camera frame) behind `pixel`: the median z of valid samples within
    /// `radius` pixels (a (2r+1)² window, r ≤ 10), unprojected through the color camera.
    pub fn point_at(&self, pixel: &Pixel, radius: u32) -> Result<Point3, NoDepth> {
        let z = self.median_z(pixel, radius)?;
        Ok(self.color_camera.unproject(pixel, z as f64))
    }

    /// Median z (color camera frame) of valid samples around `pixel`.
    pub fn median_z(&self, pixel: &Pixel, radius: u32) -> Result<f32, NoDepth> {
        if !self.color_camera.contains(pixel) {
            return Err(NoDepth { pixel: *pixel, reason: NoDepthReason::OutsideColorImage });
        }
        let [x0, y0, x1, y1] = self.window.map(i64::from);
        let (cu, cv) = (pixel.x.round() as i64, pixel.y.round() as i64);
        if cu < x0 || cv < y0 || cu >= x1 || cv >= y1 {
            return Err(NoDepth { pixel: *pixel, reason: NoDepthReason::OutsideRegisteredWindow });
        }
        let r = radius.min(10) as i64;
        let w = x1 - x0;
        let mut samples = [0f32; 441];
        let mut count = 0;
        for v in (cv - r).max(y0)..=(cv + r).min(y1 - 1) {
            for u in (cu - r).max(x0)..=(cu + r).min(x1 - 1) {
                let z = self.z_in_color[((v - y0) * w + (u - x0)) as usize];
                if !z.is_nan() {
                    samples[count] = z;
                    count += 1;
                }
            }
        }
        if count == 0 {
            return Err(NoDepth { pixel: *pixel, reason: self.why_empty(pixel) });
        }
        let valid = &mut samples[..count];
        let mid = count / 2;
        let (_, median, _) = valid.select_nth_unstable_by(mid, f32::total_cmp);
        Ok(*median)
    }

    fn why_empty(&self, pixel: &Pixel) -> NoDepthReason {
        let seen = VIEW_TEST_DEPTHS_M.iter().any(|&z| {
            let in_depth = self.depth_from_color.transform_point(&self.color_camera.unproject(pixel, z));
            self.depth_camera.project(&in_depth).is_some_and(|px| self.depth_camera.contains(&px))
        });
        if seen { NoDepthReason::InvalidDepth } else { NoDepthReason::OutsideDepthView }
    }
}
