//! Localization (seed 000 §4.3): the mark's centre in the colour image, mapped colour → depth →
//! camera space, then into the robot base frame.
//!
//! The paper takes the centroid of the bounding box's corners and one depth lookup. Here the
//! centre is the mark centre `(W/2, H/2)` through the homography (exact under perspective; the
//! corners' centroid is off by up to a few pixels on a slanted mark — kept for comparison in
//! the details), and depth comes from a plane fitted (seeded RANSAC) to a grid of
//! window-median depth samples inside the mark: the centre ray cut with that plane averages
//! ~100 Kinect readings instead of trusting one, and the plane gives the mark's normal, hence
//! the grasp orientation. The paper's single lookup (window median at the centre) is reported
//! as `median_offset_mm`.

use super::config::DepthConfig;
use super::rectify::DetectionSpace;
use nalgebra::Point3 as P3;
use sightline_geometry::{
    DepthRegistration, NoDepth, NoDepthReason, PinholeCamera, Pixel, Plane, PlaneEstimator, Point3, RansacConfig, Ray,
    Vector3, fit_plane, ransac,
};
use sightline_vision::homography::Homography;

/// The mark in the colour image.
#[derive(Debug, Clone)]
pub(crate) struct ImageMark {
    /// Corners (mark's top-left, top-right, bottom-right, bottom-left), colour px.
    pub corners: [Pixel; 4],
    /// The mark centre through the homography, colour px.
    pub centre: Pixel,
    /// The paper's centre: centroid of the corners, colour px.
    pub centroid: Pixel,
}

/// Maps a point in mark coordinates to the colour image.
pub(crate) fn mark_to_color(h: &Homography, space: &DetectionSpace, x: f64, y: f64) -> Option<Pixel> {
    let p = h.project(nalgebra::Point2::new(x, y))?;
    space.to_color(p.x, p.y)
}

/// Corners, centre and corner centroid in the colour image; `None` if a point maps to infinity.
pub(crate) fn image_mark(h: &Homography, space: &DetectionSpace, w: f64, hgt: f64) -> Option<ImageMark> {
    let c = [(0.0, 0.0), (w, 0.0), (w, hgt), (0.0, hgt)];
    let mut corners = [Pixel::origin(); 4];
    for (slot, (x, y)) in corners.iter_mut().zip(c) {
        *slot = mark_to_color(h, space, x, y)?;
    }
    let centre = mark_to_color(h, space, w / 2.0, hgt / 2.0)?;
    let centroid =
        Pixel::new(corners.iter().map(|p| p.x).sum::<f64>() / 4.0, corners.iter().map(|p| p.y).sum::<f64>() / 4.0);
    Some(ImageMark { corners, centre, centroid })
}

/// The mark in 3D, colour camera frame.
#[derive(Debug, Clone)]
pub(crate) struct SpaceMark {
    /// Centre: centre ray ∩ plane.
    pub centre: Point3,
    /// Unit normal of the mark, pointing towards the camera.
    pub normal: Vector3,
    /// The mark's plane (normal towards the camera).
    pub plane: Plane,
    /// The mark's +x direction (reference image's rows), unit, in its plane.
    pub x_axis: Vector3,
    /// Corners: corner rays ∩ plane.
    pub corners: [Point3; 4],
    /// The paper's estimate: corner centroid ray ∩ plane.
    pub centroid: Point3,
    /// The paper's single lookup: window median at the centre pixel (if any reading).
    pub median: Option<Point3>,
    /// RMS distance of the plane inliers, metres.
    pub plane_rms_m: f64,
    /// Depth samples in the grid / plane inliers.
    pub samples: usize,
    /// Plane inliers.
    pub plane_inliers: usize,
}

impl SpaceMark {
    /// Mean of the top and bottom edges, and of the left and right edges, metres.
    pub fn size_m(&self) -> (f64, f64) {
        let c = &self.corners;
        let w = 0.5 * ((c[1] - c[0]).norm() + (c[2] - c[3]).norm());
        let h = 0.5 * ((c[3] - c[0]).norm() + (c[2] - c[1]).norm());
        (w, h)
    }
}

/// Measures the mark in 3D from the registered depth.
#[allow(clippy::too_many_arguments)] // one call site; the inputs are distinct stages' outputs
pub(crate) fn space_mark(
    h: &Homography,
    space: &DetectionSpace,
    size_px: (f64, f64),
    image: &ImageMark,
    registration: &DepthRegistration,
    camera: &PinholeCamera,
    config: &DepthConfig,
    seed: u64,
) -> Result<SpaceMark, NoDepth> {
    let (w, hgt) = size_px;
    let [gx, gy] = config.plane_grid.map(|g| g.max(2));
    let mut points: Vec<P3<f32>> = Vec::with_capacity((gx * gy) as usize);
    let mut last_reason = NoDepthReason::InvalidDepth;
    for j in 0..gy {
        for i in 0..gx {
            let fx = 0.5 + config.plane_extent * ((f64::from(i) + 0.5) / f64::from(gx) - 0.5);
            let fy = 0.5 + config.plane_extent * ((f64::from(j) + 0.5) / f64::from(gy) - 0.5);
            let Some(px) = mark_to_color(h, space, fx * w, fy * hgt) else { continue };
            match registration.point_at(&px, 2) {
                Ok(p) => points.push(p.cast::<f32>()),
                Err(e) => last_reason = e.reason,
            }
        }
    }
    let no_depth = |reason| NoDepth { pixel: image.centre, reason };
    if points.len() < config.min_plane_points.max(3) {
        return Err(no_depth(last_reason));
    }
    let ransac_config =
        RansacConfig { inlier_threshold: config.plane_inlier_m, max_iterations: 200, confidence: 0.999, seed };
    let fit = ransac(&PlaneEstimator, &points, &ransac_config, config.min_plane_points.max(3))
        .map_err(|_| no_depth(NoDepthReason::InvalidDepth))?;
    let inlier_points: Vec<Point3> = fit.inliers.iter().map(|&i| points[i].cast::<f64>()).collect();
    let refined = fit_plane(inlier_points.iter().copied()).map_err(|_| no_depth(NoDepthReason::InvalidDepth))?;
    let origin = Point3::origin();
    let plane: Plane = refined.plane.oriented_towards(&origin);
    let cut = |px: &Pixel| -> Result<Point3, NoDepth> {
        Ray::new(origin, camera.ray_direction(px))
            .ok()
            .and_then(|r| r.intersect_plane(&plane))
            .ok_or(NoDepth { pixel: *px, reason: NoDepthReason::InvalidDepth })
    };
    let centre = cut(&image.centre)?;
    let corners = [cut(&image.corners[0])?, cut(&image.corners[1])?, cut(&image.corners[2])?, cut(&image.corners[3])?];
    let centroid = cut(&image.centroid)?;
    let x_raw = 0.5 * ((corners[1] - corners[0]) + (corners[2] - corners[3]));
    let x_in_plane = x_raw - plane.normal * x_raw.dot(&plane.normal);
    let x_axis = x_in_plane.try_normalize(1e-9).ok_or(no_depth(NoDepthReason::InvalidDepth))?;
    let median = registration.point_at(&image.centre, config.window_radius_px).ok();
    Ok(SpaceMark {
        centre,
        normal: plane.normal,
        plane,
        x_axis,
        corners,
        centroid,
        median,
        plane_rms_m: refined.rms_m,
        samples: points.len(),
        plane_inliers: fit.inliers.len(),
    })
}
