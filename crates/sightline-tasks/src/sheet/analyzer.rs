//! The per-part analysis (seed 003 §3.3) and the tool frame (Eq. 4–5): [`SheetAnalyzer`] takes a
//! median-filtered depth frame to one [`PartResult`] per part of the layout, as follows.
//!
//! For each part of the layout:
//! 1. **Region in the depth map.** The paper's circle around the part's known centre (radius
//!    `radius_factor` × half the smaller side), cut to the part's material: the outline from the
//!    layout ([`Part::outline`]: rectangle, disc, L or DXF contour) inset by `edge_margin_m`. On
//!    the sheet plane (`z = sheet_z_m` in the base frame) it is mapped into the depth image once
//!    per camera pose: a pixel belongs to the part when its ray (Eq. 2 inverted, then Eq. 3
//!    `base_from_camera`) meets the sheet plane inside the region. This is the paper's "known
//!    positions mapped onto the depth map" (no image detection). For a rectangle or disc the
//!    region is the circle; an L's centre lies in its removed quadrant, so its region is the
//!    inner parts of both arms (not the cut-out, the sheet or the slats below it). The largest
//!    circle in the material ([`Part::measuring_circle`]) is drawn in the Fig. 6b picture.
//!    Module [`super::footprint`].
//! 2. **Points.** The frame is back-projected once (Eq. 2, sightline-geometry's `BackProjector`)
//!    and cropped to the world-frame ROI; each part takes the valid points of its pixel list.
//! 3. **Plane.** Seeded RANSAC with the SVD plane fit (sightline-geometry's `PlaneEstimator`)
//!    sheds support-slat, edge and mixed points; its inlier threshold follows the Kinect v1 noise
//!    at the points' depth unless set. *Departure from the paper:* the reported normal is then
//!    refit on the inliers by least squares in disparity space, `1/z = a·x/z + b·y/z + c`
//!    (so `a x + b y + c z = 1`, normal `∝ (a, b, c)`). Kinect v1 noise lies along the viewing
//!    ray with a σ that grows with z², i.e. is near-constant in `1/z`; the SVD (total least
//!    squares) treats it as isotropic and tilts the normal towards the ray by
//!    ≈ σ²/(r²/4)·sin 2α/2 — about 1° for a 4 cm circle at 1.7 m. The SVD tilt is kept in the
//!    report (`tilt_svd_deg`) so both candidates are visible (module [`super::plane`]). These
//!    least squares take each inlier at the frames' temporal mean depth when the caller gives the
//!    mean: the median chooses the points (robust to a stray reading), the mean measures them
//!    (finer than one raw count), wherever it lies within one raw count of the median (else the
//!    median's depth stands). *Second departure:* the plane is refit once over the whole part —
//!    the points within the threshold of it whose place on it, turned flat about its horizontal
//!    line through the part centre, lies `edge_margin_m` inside the outline — when that holds more
//!    points than the circle: tilt precision grows with the spread of the points.
//! 4. **Tilt.** The angle between the part normal `z_n` (oriented upwards) and the sheet normal
//!    `z_w` (base z); the 2D direction of tilt is the angle of the normal's projection on the
//!    sheet's xOy plane (the direction the part slopes down to), degrees from base x.
//! 5. **Verdict for a part in its cut-out.** `not_visible` when the footprint lies mostly outside
//!    the image or behind the camera. The footprint's points are a part at sheet level when they
//!    hold a plane no steeper than `max_tilt_deg` (a part cannot stand on an edge in its own
//!    cut-out; steeper planes there are the slats, vertical plates), not entirely more than
//!    `fallen_depth_m` below the sheet, and passing the part's centre within
//!    `max_centre_offset_m` of the sheet plus what sliding in the cut-out allows (else it is the
//!    slats' tooth flanks or the floor). Then `aligned` below `aligned_max_deg` (the paper: 5°)
//!    and `tilted` above.
//! 6. **Empty cut-out: fallen, absent, or fallen or absent.** Otherwise the cut-out is empty and
//!    the part fell onto the floor (`floor_depth_m` below the sheet) or is gone. A part that fell
//!    lies flat on the floor up to `fall_slide_m` off straight below its cut-out and turned by any
//!    angle, its top `thickness_m` above the floor. The depth pixels whose ray meets that plane
//!    around the cut-out, at floor level (within the Kinect v1 threshold), give heights above the
//!    floor, and [`landing`] searches every place the part could lie for the one whose
//!    points stand highest above bare floor, scored against the standard error of their mean.
//!    `fallen` when the best place scores at least `fallen_min_score`, `absent` when every place
//!    is in view and scores at most `absent_max_score`, else `fallen_or_absent` with the numbers:
//!    the sensor cannot tell, and says so rather than guess. All three are red in Fig. 6b and
//!    never pickable, which is the paper's decision ("absent or fallen piece").
//!    *Departures from the paper*, which only tells a part in its place from one that is not:
//!    - A 3 mm part at 1.5–2.1 m is under one raw count of the Kinect v1 (≈ 8 mm there), so the
//!      heights come from the frames' temporal mean, which resolves finer steps than the
//!      median's raw counts (noise is added before the rounding).
//!    - Three frames are not enough: half the noise is shared over the 9×9 correlation window,
//!      so the mean height of a few hundred points still errs by ≈ 0.8 mm, against a 1.5 mm
//!      margin. An empty cut-out is therefore judged on the mean of `second_look_frames` (30,
//!      1 s at 30 fps): the report of the first 3 frames asks for the second look
//!      ([`SheetConfig::wants_second_look`]) and the caller hands over that many frames. A part
//!      whose tilt reads near the 5° line asks for it too; the planes then measure on that mean.
//!    - Searching the places rather than measuring straight below the cut-out: a part that slid
//!      20 mm shows bare floor over part of its footprint, which pulled its mean height below the
//!      threshold.
//!
//!    On the confusion sheets of seeds 1–6, the best place of every picked part scored at most
//!    +0.69 on 15 frames. Every fallen part with at least 10 % of its top in view scored at least
//!    +1.81, except two that show only 30–35 points (+0.42, +0.62). On 3 frames the picked parts
//!    reached +1.3. Hence `fallen_min_score` = 1.5, chosen on seeds 1–6 and checked on 7 and 8.
//!    Those two parts read +1.55 and +2.45 mm at their true places on 15 frames, so the second
//!    look takes 30: on seeds 1–10 the picked parts then scored at most +0.32 and every fallen
//!    part with 10 % of its top in view at least +1.98.
//! 7. **Tool frame** (Eq. 4–5): `y_n = z_n × x_w`, `x_n = y_n × z_n`, at the point of the fitted
//!    plane above the part's centre; for a tilted part also an approach pose `approach_distance_m`
//!    out along `z_n`. The tool z axis is the part's outward normal (pointing up).

use super::config::SheetConfig;
use super::footprint::{PartMask, part_mask};
use super::landing;
use super::layout::{Layout, Part};
use super::plane::{DisparitySums, FrameMean, at_mean_depth, disparity_plane};
use super::preprocess::{Roi, crop_to_roi_into};
use super::verdict::{PartResult, PartState};
use crate::TaskError;
use nalgebra::{Matrix3, Point3, Vector3};
use rayon::prelude::*;
use sightline_geometry::cloud::{BackProjector, OrganizedCloud};
use sightline_geometry::{DepthImage, PinholeCamera, PlaneEstimator, RansacConfig, RigidTransform, ransac, tool_frame};

/// The per-part stage for one camera pose and layout: the back-projection rays (sightline-geometry's
/// [`BackProjector`]) and each part's circle of pixels computed once, so a frame costs one
/// back-projection + ROI pass and, per part, a walk over its own pixel list.
#[derive(Debug, Clone)]
pub struct SheetAnalyzer {
    projector: BackProjector,
    base_from_camera: RigidTransform,
    rotation: Matrix3<f64>,
    translation: Vector3<f64>,
    layout: Layout,
    config: SheetConfig,
    roi: Roi,
    masks: Vec<PartMask>,
}

/// Reusable per-thread buffers (no allocation per point or per part after warm-up).
#[derive(Default)]
struct Scratch {
    /// The footprint's valid points (the median's).
    points: Vec<Point3<f32>>,
    /// The same points moved along their rays to the temporal mean's depth, for the least
    /// squares (the median's points when there is no mean).
    fit_points: Vec<Point3<f32>>,
    /// The landing grid's sums (empty cut-outs).
    landing: landing::Sums,
}

/// An empty organized cloud, to pass to [`SheetAnalyzer::crop`] and reuse.
pub fn empty_cloud() -> OrganizedCloud {
    OrganizedCloud { width: 0, height: 0, points: Vec::new(), valid: Vec::new() }
}

impl SheetAnalyzer {
    /// Prepares the analysis for a depth camera at `base_from_camera`.
    pub fn new(
        camera: &PinholeCamera,
        base_from_camera: RigidTransform,
        layout: &Layout,
        config: &SheetConfig,
    ) -> Result<Self, TaskError> {
        camera.validate()?;
        config.validate()?;
        layout.validate()?;
        let camera_from_base = base_from_camera.inverse();
        let masks = layout
            .parts
            .iter()
            .map(|part| part_mask(camera, &base_from_camera, &camera_from_base, part, config))
            .collect();
        Ok(Self {
            projector: BackProjector::new(camera),
            rotation: base_from_camera.rotation_matrix(),
            translation: base_from_camera.translation(),
            base_from_camera,
            layout: layout.clone(),
            config: config.clone(),
            roi: config.roi_for(layout),
            masks,
        })
    }

    /// The depth camera.
    pub fn camera(&self) -> &PinholeCamera {
        self.projector.camera()
    }

    /// The back-projector (Eq. 2 rays) of the depth camera.
    pub fn projector(&self) -> &BackProjector {
        &self.projector
    }

    /// `base_from_camera` of the depth camera.
    pub fn base_from_camera(&self) -> &RigidTransform {
        &self.base_from_camera
    }

    /// The ROI in use.
    pub fn roi(&self) -> &Roi {
        &self.roi
    }

    /// The layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The configuration.
    pub fn config(&self) -> &SheetConfig {
        &self.config
    }

    /// Back-projects a (median-filtered) depth image into `cloud` (camera frame) and drops the
    /// points outside the ROI ([`crop_to_roi_into`]); runs on the current rayon pool.
    pub fn crop(&self, depth: &DepthImage, cloud: &mut OrganizedCloud) -> Result<(), TaskError> {
        crop_to_roi_into(depth, &self.projector, &self.base_from_camera, &self.roi, cloud)
    }

    /// Checks that the cloud has the depth camera's size, and the temporal mean, if any, the
    /// cloud's.
    fn check_inputs(&self, cloud: &OrganizedCloud, mean: Option<FrameMean<'_>>) -> Result<(), TaskError> {
        let c = self.camera();
        let bad = |what: String| Err(TaskError::BadFrame { index: 0, what });
        if cloud.width != c.width
            || cloud.height != c.height
            || cloud.points.len() != c.pixel_count()
            || cloud.valid.len() != c.pixel_count()
        {
            return bad(format!(
                "depth image is {}x{} but the depth camera is {}x{}",
                cloud.width, cloud.height, c.width, c.height
            ));
        }
        match mean {
            Some(m) if (m.depth.width(), m.depth.height()) != (cloud.width, cloud.height) => bad(format!(
                "temporal mean is {}x{} but the median's cloud is {}x{}",
                m.depth.width(),
                m.depth.height(),
                cloud.width,
                cloud.height
            )),
            _ => Ok(()),
        }
    }

    /// Analyses every part on a cropped cloud from [`SheetAnalyzer::crop`], parallel over parts.
    /// `mean` is the frames' [`temporal_mean`](super::temporal_mean), for the planes' least
    /// squares and the floor height below an empty cut-out (module doc, steps 3 and 6); `None`
    /// measures both on the cloud.
    pub fn analyze_cloud(
        &self,
        cloud: &OrganizedCloud,
        mean: Option<FrameMean<'_>>,
    ) -> Result<Vec<PartResult>, TaskError> {
        self.check_inputs(cloud, mean)?;
        Ok(self
            .layout
            .parts
            .par_iter()
            .zip(self.masks.par_iter())
            .map_init(Scratch::default, |scratch, (part, mask)| self.analyze_part((cloud, mean), part, mask, scratch))
            .collect())
    }

    /// As [`SheetAnalyzer::analyze_cloud`] on the calling thread (for timing on one core).
    pub fn analyze_cloud_sequential(
        &self,
        cloud: &OrganizedCloud,
        mean: Option<FrameMean<'_>>,
    ) -> Result<Vec<PartResult>, TaskError> {
        self.check_inputs(cloud, mean)?;
        let mut scratch = Scratch::default();
        Ok(self
            .layout
            .parts
            .iter()
            .zip(&self.masks)
            .map(|(part, mask)| self.analyze_part((cloud, mean), part, mask, &mut scratch))
            .collect())
    }

    /// Crops a (median-filtered) depth image and analyses every part, parallel over parts;
    /// `mean` as in [`SheetAnalyzer::analyze_cloud`].
    pub fn analyze(&self, depth: &DepthImage, mean: Option<FrameMean<'_>>) -> Result<Vec<PartResult>, TaskError> {
        let mut cloud = empty_cloud();
        self.crop(depth, &mut cloud)?;
        self.analyze_cloud(&cloud, mean)
    }

    /// Crops a depth image and analyses one part by id.
    pub fn analyze_one(&self, depth: &DepthImage, id: u32) -> Result<Option<PartResult>, TaskError> {
        let mut cloud = empty_cloud();
        self.crop(depth, &mut cloud)?;
        Ok(self
            .layout
            .parts
            .iter()
            .zip(&self.masks)
            .find(|(p, _)| p.id == id)
            .map(|(part, mask)| self.analyze_part((&cloud, None), part, mask, &mut Scratch::default())))
    }

    fn analyze_part(
        &self,
        (cloud, mean): (&OrganizedCloud, Option<FrameMean<'_>>),
        part: &Part,
        mask: &PartMask,
        scratch: &mut Scratch,
    ) -> PartResult {
        let cfg = &self.config;
        let radius_m = mask.radius_m;
        let mut result = PartResult::empty(part, radius_m);
        result.centre_px = mask.centre_px;
        result.radius_px = mask.radius_px;
        if let Some(reason) = &mask.not_visible {
            result.state = PartState::NotVisible;
            result.reason = reason.clone();
            return result;
        }
        scratch.points.clear();
        scratch.fit_points.clear();
        for &i in &mask.pixels {
            let i = i as usize;
            if cloud.valid[i] {
                scratch.points.push(cloud.points[i]);
                scratch.fit_points.push(at_mean_depth((cloud, mean), &cfg.depth_noise, i));
            }
        }
        let inside = mask.pixels.len();
        result.circle_pixels = inside;
        result.valid_points = scratch.points.len();
        let total = inside + mask.outside;
        let visible = if total == 0 { 0.0 } else { inside as f64 / total as f64 };
        if total == 0 || visible < cfg.min_visible_fraction {
            result.state = PartState::NotVisible;
            result.reason = format!(
                "{:.0} % of the part's footprint lies inside the image (need {:.0} %)",
                100.0 * visible,
                100.0 * cfg.min_visible_fraction
            );
            return result;
        }
        let needed = cfg.min_points.max((cfg.min_coverage * inside as f64).ceil() as usize).max(3);
        if let Err(why) = self.part_in_cut_out((cloud, mean), part, mask, needed, scratch, &mut result) {
            self.empty_cut_out((cloud, mean), mask, &why, scratch, &mut result);
        }
        result
    }

    /// Steps 3–5 for a part in its cut-out: the plane of the footprint's points, its tilt and
    /// height, `aligned` or `tilted` with the tool frame. `Err` says why the points are not a part
    /// at sheet level (the cut-out is empty).
    fn part_in_cut_out(
        &self,
        (cloud, mean): (&OrganizedCloud, Option<FrameMean<'_>>),
        part: &Part,
        mask: &PartMask,
        needed: usize,
        scratch: &Scratch,
        result: &mut PartResult,
    ) -> Result<(), String> {
        let cfg = &self.config;
        let points = &scratch.points;
        if points.len() < needed {
            return Err(format!(
                "{} valid points in the footprint's {} pixels (need {needed})",
                points.len(),
                result.circle_pixels
            ));
        }
        let mean_z = points.iter().map(|p| p.z as f64).sum::<f64>() / points.len() as f64;
        let threshold = cfg.ransac_threshold_m.unwrap_or_else(|| cfg.noise_band_m(mean_z));
        let ransac_config = RansacConfig {
            inlier_threshold: threshold,
            max_iterations: cfg.ransac_max_iterations,
            confidence: 0.999,
            seed: cfg.ransac_seed ^ part.id as u64,
        };
        let fit = ransac(&PlaneEstimator, points, &ransac_config, needed)
            .map_err(|e| format!("no plane in the footprint's {} points: {e}", points.len()))?;
        result.inliers = fit.inliers.len();
        let svd_normal = self.rotation * fit.model.normal;
        result.tilt_svd_deg = Some(svd_normal.z.abs().min(1.0).acos().to_degrees());
        // Disparity-space least squares on the inliers (see the module doc), one re-selection.
        let mut plane = disparity_plane(&scratch.fit_points, &fit.inliers);
        if let Some((n, d)) = plane {
            let (mut sums, mut count) = (DisparitySums::default(), 0usize);
            for (p, fit_point) in points.iter().zip(&scratch.fit_points) {
                let dist = (n.x * p.x as f64 + n.y * p.y as f64 + n.z * p.z as f64 + d).abs();
                if dist <= threshold {
                    sums.add(fit_point);
                    count += 1;
                }
            }
            if count >= needed
                && let Some(refit) = sums.solve()
            {
                plane = Some(refit);
                result.inliers = count;
            }
        }
        // Fall back on the SVD plane.
        let (mut normal_cam, mut d_cam) = plane.unwrap_or((fit.model.normal, fit.model.d));
        let circle_inliers = result.inliers;
        if let Some((refit, count)) = self.whole_part_plane((cloud, mean), mask, (normal_cam, d_cam), threshold)
            && count > circle_inliers
        {
            (normal_cam, d_cam) = refit;
            result.inliers = count;
            result.surface_points = count;
        }
        // RMS distance of the circle's inliers to the final plane.
        let (mut sq, mut count) = (0.0, 0usize);
        for p in points {
            let dist = normal_cam.x * p.x as f64 + normal_cam.y * p.y as f64 + normal_cam.z * p.z as f64 + d_cam;
            if dist.abs() <= threshold {
                sq += dist * dist;
                count += 1;
            }
        }
        result.rms_mm = Some(1000.0 * (sq / count.max(1) as f64).sqrt());
        // Into the base frame, normal pointing up.
        let mut normal = self.rotation * normal_cam;
        let point_on_plane = self.base_from_camera.transform_point(&Point3::from(-d_cam * normal_cam));
        if normal.z < 0.0 {
            normal = -normal;
        }
        let d = -normal.dot(&point_on_plane.coords);
        let tilt = normal.z.min(1.0).acos();
        let tilt_deg = tilt.to_degrees();
        result.tilt_deg = Some(tilt_deg);
        result.normal = Some([normal.x, normal.y, normal.z]);
        if tilt_deg > 1e-6 {
            result.tilt_direction_deg = Some(normal.y.atan2(normal.x).to_degrees());
        }
        let refit = if result.surface_points > 0 {
            format!(", refit on {} points over the whole part", result.surface_points)
        } else {
            String::new()
        };
        let numbers = format!(
            "tilt {tilt_deg:.1}°, {circle_inliers} inliers of {} points (threshold {:.1} mm){refit}",
            result.valid_points,
            1000.0 * threshold
        );
        if tilt_deg > cfg.max_tilt_deg {
            // A part cannot stand on an edge in its own cut-out; a steep plane there is the
            // support's slats (vertical plates) seen through the empty cut-out.
            return Err(format!("the plane is steeper than {:.0}° (the slats): {numbers}", cfg.max_tilt_deg));
        }
        let height = -(normal.x * part.x_m + normal.y * part.y_m + d) / normal.z - cfg.sheet_z_m;
        result.height_m = Some(height);
        let numbers = format!("{numbers}, plane {:+.1} mm at the centre", 1000.0 * height);
        let top = height + mask.reach_m * tilt.tan();
        if top < -cfg.fallen_depth_m {
            return Err(format!(
                "the plane lies entirely below the sheet (highest point {:.0} mm below it, limit {:.0} mm): {numbers}",
                -1000.0 * top,
                1000.0 * cfg.fallen_depth_m
            ));
        }
        let offset_limit =
            cfg.max_centre_offset_m + 0.5 * part.width_m.max(part.height_m) * (1.0 - tilt.cos()) * tilt.sin();
        if height.abs() > offset_limit {
            return Err(format!(
                "the plane misses the sheet at the centre by more than ±{:.0} mm for {tilt_deg:.1}° (the slats' \
                 tooth flanks or the floor): {numbers}",
                1000.0 * offset_limit
            ));
        }
        let position = Point3::new(part.x_m, part.y_m, cfg.sheet_z_m + height);
        let rotation = tool_frame(&normal, &Vector3::from(cfg.reference_x))
            .map_err(|_| format!("normal parallel to the reference axis, no tool frame: {numbers}"))?;
        result.pose = Some(RigidTransform::from_parts(rotation, position.coords));
        if tilt_deg < cfg.aligned_max_deg {
            result.state = PartState::Aligned;
            result.reason = format!("aligned: {numbers} (below {:.1}°)", cfg.aligned_max_deg);
        } else {
            result.state = PartState::Tilted;
            result.reason = format!("tilted: {numbers} (at least {:.1}°)", cfg.aligned_max_deg);
            let approach = position + cfg.approach_distance_m * normal;
            result.approach_pose = Some(RigidTransform::from_parts(rotation, approach.coords));
        }
        result.pickable = true;
        Ok(())
    }

    /// Refit of a plane found in the measuring region over the whole part (step 3 of the module
    /// doc): the valid points within `threshold` of `plane` (camera frame, `n·p + d = 0`) whose
    /// position on that plane, laid back flat about the line where it meets the sheet's normal
    /// through the part centre, lies at least `edge_margin_m` inside the part's outline. Searched
    /// in the image box of the outline carried onto the plane. The disparity-space least squares
    /// of those points and their count; `None` when the plane is too steep to carry the outline or
    /// spreads it over more than 16 times the footprint's pixels.
    fn whole_part_plane(
        &self,
        (cloud, mean): (&OrganizedCloud, Option<FrameMean<'_>>),
        mask: &PartMask,
        plane: (Vector3<f64>, f64),
        threshold: f64,
    ) -> Option<((Vector3<f64>, f64), usize)> {
        let (n_cam, d_cam) = plane;
        let mut normal = self.rotation * n_cam;
        let on_plane = self.base_from_camera.transform_point(&Point3::from(-d_cam * n_cam));
        if normal.z < 0.0 {
            normal = -normal;
        }
        if normal.z < 0.2 {
            return None;
        }
        // The plane's point above the part centre and the rotation laying the plane flat.
        let (cx, cy) = (mask.centre_xy[0], mask.centre_xy[1]);
        let cz = on_plane.z - (normal.x * (cx - on_plane.x) + normal.y * (cy - on_plane.y)) / normal.z;
        let centre = Point3::new(cx, cy, cz);
        let flat_from_plane = nalgebra::Rotation3::rotation_between(&normal, &Vector3::z())?;
        let plane_from_flat = flat_from_plane.inverse();
        // Image box of the outline carried onto the plane.
        let camera = self.camera();
        let camera_from_base = self.base_from_camera.inverse();
        let (mut u0, mut v0, mut u1, mut v1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for q in &mask.outline {
            let p = centre + plane_from_flat * Vector3::new(q[0] - cx, q[1] - cy, 0.0);
            let px = camera.project(&camera_from_base.transform_point(&p))?;
            u0 = u0.min(px.x);
            v0 = v0.min(px.y);
            u1 = u1.max(px.x);
            v1 = v1.max(px.y);
        }
        let (w, h) = (camera.width as i64, camera.height as i64);
        let clamp = |x: f64, hi: i64| (x as i64).clamp(0, hi - 1) as usize;
        let (u0, v0, u1, v1) = (clamp(u0.floor(), w), clamp(v0.floor(), h), clamp(u1.ceil(), w), clamp(v1.ceil(), h));
        // A plane seen edge-on spreads the outline over the image: keep the scan to a few times
        // the footprint's own pixels.
        if (u1 - u0 + 1) * (v1 - v0 + 1) > 16 * mask.pixels.len().max(256) {
            return None;
        }
        // Camera point → laid-flat sheet coordinates in one affine map (its x and y rows).
        let flat_from_camera = flat_from_plane.matrix() * self.rotation;
        let shift = flat_from_plane * (self.translation - centre.coords);
        let (mut sums, mut count) = (DisparitySums::default(), 0usize);
        for v in v0..=v1 {
            let row = v * camera.width as usize;
            for (i, (valid, p)) in
                (row + u0..).zip(cloud.valid[row + u0..=row + u1].iter().zip(&cloud.points[row + u0..=row + u1]))
            {
                if !valid {
                    continue;
                }
                let (x, y, z) = (p.x as f64, p.y as f64, p.z as f64);
                if (n_cam.x * x + n_cam.y * y + n_cam.z * z + d_cam).abs() > threshold {
                    continue;
                }
                let m = &flat_from_camera;
                let fx = m[(0, 0)] * x + m[(0, 1)] * y + m[(0, 2)] * z + shift.x;
                let fy = m[(1, 0)] * x + m[(1, 1)] * y + m[(1, 2)] * z + shift.y;
                if mask.inset.contains(cx + fx, cy + fy) {
                    sums.add(&at_mean_depth((cloud, mean), &self.config.depth_noise, i));
                    count += 1;
                }
            }
        }
        Some((sums.solve()?, count))
    }

    /// The verdict for an empty cut-out (`why`), step 6 of the module doc: the floor-level
    /// points of the landing area (within the noise band at each point's depth of the
    /// height of a part lying there) searched for the place of a part that fell
    /// ([`landing::LandingGrid::search`]). `fallen` when the best place scores at least
    /// `fallen_min_score`; `absent` when every place scores at most `absent_max_score` (each one
    /// covers enough points, all at floor level); else `fallen_or_absent`.
    fn empty_cut_out(
        &self,
        (cloud, mean): (&OrganizedCloud, Option<FrameMean<'_>>),
        mask: &PartMask,
        why: &str,
        scratch: &mut Scratch,
        result: &mut PartResult,
    ) {
        let cfg = &self.config;
        let (r, o) = (&self.rotation, &self.translation);
        let floor_z = cfg.sheet_z_m - cfg.floor_depth_m;
        let middle = floor_z + 0.5 * cfg.thickness_m;
        let floor_level = mask.landing_pixels.iter().zip(&mask.landing_cells).filter_map(|(&i, &cell)| {
            let i = i as usize;
            if !cloud.valid[i] {
                return None;
            }
            let p = at_mean_depth((cloud, mean), &cfg.depth_noise, i);
            let z = r[(2, 0)] * p.x as f64 + r[(2, 1)] * p.y as f64 + r[(2, 2)] * p.z as f64 + o.z;
            ((z - middle).abs() <= cfg.noise_band_m(p.z as f64)).then_some((cell, z - floor_z, p.z as f64))
        });
        let frames = mean.map_or(1, |m| m.frames);
        let search = mask.landing.search(
            floor_level,
            &mask.landing_cells,
            (cfg.thickness_m, frames, cfg.min_points),
            &cfg.depth_noise,
            &mut scratch.landing,
        );
        result.pose = None;
        result.approach_pose = None;
        result.pickable = false;
        result.landing_seen = Some(search.zone_seen);
        let zone = format!(
            "{:.0} % of the landing zone (footprint + {:.0} mm) seen at floor level, mean of {frames} frame{}",
            100.0 * search.zone_seen,
            1000.0 * cfg.fall_slide_m,
            if frames == 1 { "" } else { "s" }
        );
        let best = match search.best {
            Some(place) => {
                result.floor_points = place.points;
                result.floor_height_mm = Some(1000.0 * place.height_m);
                result.floor_score = Some(place.score);
                result.floor_place = Some([1000.0 * place.offset_m[0], 1000.0 * place.offset_m[1], place.turn_deg]);
                format!(
                    "best place for a part that fell {:+.0}, {:+.0} mm off, turned {:.0}°: {} points {:.1} mm above \
                     the floor on average (a {:.0} mm part: {:.1} mm), score {:+.1}",
                    1000.0 * place.offset_m[0],
                    1000.0 * place.offset_m[1],
                    place.turn_deg,
                    place.points,
                    1000.0 * place.height_m,
                    1000.0 * cfg.thickness_m,
                    1000.0 * cfg.thickness_m,
                    place.score
                )
            }
            None => format!("no place of the landing zone shows {} points at floor level", cfg.min_points),
        };
        if search.best.is_some_and(|p| p.score >= cfg.fallen_min_score) {
            result.state = PartState::Fallen;
            result.reason =
                format!("fell through: {best} (need {:+.1}); {zone}; empty cut-out ({why})", cfg.fallen_min_score);
        } else if let Some(worst) =
            search.best.map(|p| p.score).filter(|&s| !search.unseen_place && s <= cfg.absent_max_score)
        {
            result.state = PartState::Absent;
            result.reason = format!(
                "absent, no part where it could have fallen: every place scores at most {:+.1} (limit {:+.1}); {best}; \
                 {zone}; empty cut-out ({why})",
                worst, cfg.absent_max_score
            );
        } else {
            result.state = PartState::FallenOrAbsent;
            let hidden = if search.unseen_place {
                "some places are hidden by the sheet and the slats"
            } else {
                "the best place scores between the two"
            };
            result.reason = format!(
                "fallen or absent, cannot tell ({hidden}; fallen needs {:+.1}, absent every place at most {:+.1}): \
                 {best}; {zone}; empty cut-out ({why})",
                cfg.fallen_min_score, cfg.absent_max_score
            );
        }
    }
}

#[cfg(test)]
mod tests;
