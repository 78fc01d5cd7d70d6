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

/// The prefilter of [`DepthRegistration::with_projector_in`]: whether a depth point may land
/// in the window, by its ray against the window's normalized bounds (which hold the window with
/// two pixels to spare), for a chunk of pixels at a time in a branch-free loop that the compiler
/// vectorizes. The same test point by point, with its early exits, was 2.7 ms of a 512×424 frame
/// on the 2.0 GHz Xeon of BENCHMARKS.md, most of it in mispredicted branches. The bounds are
/// widened by a hair more so that rounding cannot shed a point the test keeps; the projection
/// and the window check decide for the points kept.
struct NearWindow {
    rows: [[f32; 4]; 3],
    bounds: [f32; 4],
}

impl NearWindow {
    /// Pixels per chunk.
    const CHUNK: usize = 64;

    fn new(m: &nalgebra::Matrix4<f32>, bounds: [f64; 4]) -> Self {
        let row = |i: usize| [m[(i, 0)], m[(i, 1)], m[(i, 2)], m[(i, 3)]];
        // 1e-4 of the normalized coordinate is a tenth of a pixel: far above f32 rounding.
        let widen = 1e-4;
        let bounds = [bounds[0] - widen, bounds[1] + widen, bounds[2] - widen, bounds[3] + widen].map(|v| v as f32);
        Self { rows: [row(0), row(1), row(2)], bounds }
    }

    /// `keep[k]` = 1 when pixel `k` of the chunk (depth `zs[k]`, ray `rays[k]`) lies in front of
    /// the color camera within the widened bounds, 0 otherwise (NaN depth included).
    #[inline]
    fn mark(&self, zs: &[f32], rays: &[(f32, f32)], keep: &mut [u8; Self::CHUNK]) {
        let [r0, r1, r2] = self.rows;
        let [xa, xb, ya, yb] = self.bounds;
        for ((keep, &z), &(rx, ry)) in keep.iter_mut().zip(zs).zip(rays) {
            let (x, y) = (rx * z, ry * z);
            let qx = r0[0] * x + r0[1] * y + r0[2] * z + r0[3];
            let qy = r1[0] * x + r1[1] * y + r1[2] * z + r1[3];
            let qz = r2[0] * x + r2[1] * y + r2[2] * z + r2[3];
            let inside = (qz > 0.0) & (qx >= xa * qz) & (qx <= xb * qz) & (qy >= ya * qz) & (qy <= yb * qz);
            *keep = u8::from(inside);
        }
    }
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
            // no distortion polynomial) sheds them, a chunk at a time, before the exact projection
            // and the window check decide.
            let m = color_from_depth.to_matrix().cast::<f32>();
            let near = NearWindow::new(&m, normalized_bounds(color_camera, window));
            let mut keep = [0u8; NearWindow::CHUNK];
            let chunks = depth.as_slice().chunks(NearWindow::CHUNK).zip(projector.rays().chunks(NearWindow::CHUNK));
            for (zs, rays) in chunks {
                near.mark(zs, rays, &mut keep);
                for (k, _) in keep[..zs.len()].iter().enumerate().filter(|(_, keep)| **keep != 0) {
                    let (z, (rx, ry)) = (zs[k], rays[k]);
                    let q = m.transform_point(&nalgebra::Point3::new(rx * z, ry * z, z));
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

    /// Median z (color camera frame) of the valid samples around `pixel` ([`crate::median_in_place`]).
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
        crate::median_in_place(&mut samples[..count])
            .ok_or_else(|| NoDepth { pixel: *pixel, reason: self.why_empty(pixel) })
    }

    fn why_empty(&self, pixel: &Pixel) -> NoDepthReason {
        let seen = VIEW_TEST_DEPTHS_M.iter().any(|&z| {
            let in_depth = self.depth_from_color.transform_point(&self.color_camera.unproject(pixel, z));
            self.depth_camera.project(&in_depth).is_some_and(|px| self.depth_camera.contains(&px))
        });
        if seen { NoDepthReason::InvalidDepth } else { NoDepthReason::OutsideDepthView }
    }
}

#[cfg(test)]
mod tests {
    use super::NearWindow;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The prefilter keeps every point whose ray lies within the bounds in front of the camera,
    /// computed as a point transform — points aimed at the bounds' edges, under random poses —
    /// and sheds most of the others.
    #[test]
    fn the_prefilter_keeps_every_point_of_the_exact_test() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut exact_kept, mut shed) = (0, 0);
        for _ in 0..200 {
            let rotation = nalgebra::UnitQuaternion::from_euler_angles(
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
                rng.random_range(-3.1..3.1),
            );
            let translation = nalgebra::Vector3::new(
                rng.random_range(-0.1..0.1),
                rng.random_range(-0.1..0.1),
                rng.random_range(-0.1..0.1),
            );
            let pose = nalgebra::Isometry3::from_parts(translation.into(), rotation);
            let m = pose.to_homogeneous().cast::<f32>();
            let (xa, ya) = (rng.random_range(-0.8..0.5), rng.random_range(-0.6..0.4));
            let bounds = [xa, xa + rng.random_range(0.01..0.5), ya, ya + rng.random_range(0.01..0.4)];
            let near = NearWindow::new(&m, bounds);
            let [xa, xb, ya, yb] = bounds.map(|v| v as f32);
            let inverse = pose.inverse();
            let (mut zs, mut rays) = (Vec::new(), Vec::new());
            for k in 0..NearWindow::CHUNK {
                // A color-frame point on or near an edge of the bounds, taken to the depth frame.
                let z = rng.random_range(0.3..6.0);
                let (mut x, mut y) = (rng.random_range(bounds[0]..bounds[1]), rng.random_range(bounds[2]..bounds[3]));
                // Within rounding of an edge, or well off the top edge.
                let nudge = rng.random_range(-1e-6..1e-6);
                match k % 4 {
                    0 => x = bounds[0] + nudge,
                    1 => x = bounds[1] + nudge,
                    2 => y = bounds[2] + nudge,
                    _ => y = bounds[3] + rng.random_range(-0.3..0.3),
                }
                let p = inverse.transform_point(&nalgebra::Point3::new(x * z, y * z, z));
                let depth = if k % 29 == 0 { f64::NAN } else { p.z };
                zs.push(depth as f32);
                rays.push(((p.x / p.z) as f32, (p.y / p.z) as f32));
            }
            let mut keep = [0u8; NearWindow::CHUNK];
            near.mark(&zs, &rays, &mut keep);
            for ((&z, &(rx, ry)), &kept) in zs.iter().zip(&rays).zip(&keep) {
                let q = m.transform_point(&nalgebra::Point3::new(rx * z, ry * z, z));
                if q.z > 0.0 && q.x >= xa * q.z && q.x <= xb * q.z && q.y >= ya * q.z && q.y <= yb * q.z {
                    assert_eq!(kept, 1, "shed a point within the bounds: q = {q:?}, bounds {bounds:?}");
                    exact_kept += 1;
                } else {
                    shed += usize::from(kept == 0);
                }
            }
        }
        assert!(exact_kept > 1000 && shed > 1000, "{exact_kept} kept, {shed} shed");
    }
}
