//! Per-part analysis (seed 003 §3.3) and the tool frame (Eq. 4–5).
//!
//! For each part of the layout:
//! 1. **Circle in the depth map.** The part's largest inner circle
//!    ([`Part::measuring_circle`]: the centre and half the smaller side for rectangles and discs,
//!    the arms' corner for an L) on the sheet plane (`z = sheet_z_m` in the base frame), shrunk by
//!    `radius_factor`, is mapped into the depth image once per camera pose: a pixel belongs to the
//!    circle when its ray (Eq. 2 inverted, then Eq. 3 `base_from_camera`) meets the sheet plane
//!    inside the circle. This is the paper's "known positions mapped onto the depth map"; no image
//!    detection.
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
//!    report (`tilt_svd_deg`) so both candidates are visible.
//! 4. **Tilt.** The angle between the part normal `z_n` (oriented upwards) and the sheet normal
//!    `z_w` (base z); the 2D direction of tilt is the angle of the normal's projection on the
//!    sheet's xOy plane (the direction the part slopes down to), degrees from base x.
//! 5. **Verdict.** `not_visible` when the circle lies mostly outside the image or behind the
//!    camera; `absent` when too few valid points or no plane; `fallen` when the fitted plane
//!    lies entirely more than `fallen_depth_m` below the sheet or is steeper than
//!    `fallen_min_tilt_deg`; `absent` when the plane misses the sheet at the part's centre by
//!    more than `max_centre_offset_m` plus what sliding in the cut-out allows; else `aligned` below
//!    `aligned_max_deg` and `tilted` above. *Limit:* through an empty cut-out a Kinect sees the
//!    slats and the tray; a fallen part lies on the tray 3 mm above it, mostly hidden by the
//!    slats, so `fallen` and `absent` are told apart only when the fallen part itself is seen.
//!    Both are red in Fig. 6b and never pickable, which is the paper's decision.
//! 6. **Tool frame** (Eq. 4–5): `y_n = z_n × x_w`, `x_n = y_n × z_n`, at the point of the fitted
//!    plane above the part's centre; for a tilted part also an approach pose `approach_distance_m`
//!    out along `z_n`. The tool z axis is the part's outward normal (pointing up).

use super::layout::{Layout, Part};
use super::preprocess::{Roi, crop_to_roi_into};
use crate::TaskError;
use nalgebra::{Matrix3, Point3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sightline_geometry::cloud::{BackProjector, OrganizedCloud};
use sightline_geometry::{
    DepthImage, PinholeCamera, Pixel, PlaneEstimator, RansacConfig, RigidTransform, ransac, tool_frame,
};

/// Tunables of the sheet application; defaults follow seed 003.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SheetConfig {
    /// Consecutive frames in the temporal median (the paper: 3).
    pub frames: usize,
    /// Below this tilt a part is `aligned`, degrees (the paper: 5°).
    pub aligned_max_deg: f64,
    /// Steeper than this a part is `fallen` (standing on an edge), degrees.
    pub fallen_min_tilt_deg: f64,
    /// Circle radius as a fraction of half the part's smaller side.
    pub radius_factor: f64,
    /// Fewest valid points (and RANSAC inliers) for a plane.
    pub min_points: usize,
    /// Fewest RANSAC inliers as a fraction of the circle's pixels.
    pub min_coverage: f64,
    /// A plane whose highest point within the circle lies this far below the sheet is a fallen
    /// part, metres.
    pub fallen_depth_m: f64,
    /// A plane in place passes the part's centre within this distance of the sheet, plus
    /// `L/2 · (1 − cos θ) · sin θ` (L the larger side, θ the tilt), metres; farther, the plane is the
    /// support (the slats' 45° tooth flanks) or the tray seen through an empty cut-out. A part
    /// tilting in its own cut-out (0.5 mm kerf) pivots about a line near its middle: it can slide
    /// sideways by at most `L/2 · (1 − cos θ)` before its edges meet the cut-out.
    pub max_centre_offset_m: f64,
    /// RANSAC inlier distance, metres; `None` = from the Kinect v1 noise at the part's depth
    /// (3σ_z + half the quantisation step, at least 4 mm).
    pub ransac_threshold_m: Option<f64>,
    /// RANSAC seed.
    pub ransac_seed: u64,
    /// RANSAC hypotheses at most.
    pub ransac_max_iterations: usize,
    /// World-frame ROI; `None` = the layout's bounding box grown by `roi_margin_m`, z in `roi_z_m`.
    pub roi: Option<Roi>,
    /// Margin around the layout for the default ROI, metres.
    pub roi_margin_m: f64,
    /// z range of the default ROI relative to the sheet, metres.
    pub roi_z_m: [f64; 2],
    /// Height of the sheet plane in the base frame, metres.
    pub sheet_z_m: f64,
    /// Distance of the approach pose from the part along its normal, metres.
    pub approach_distance_m: f64,
    /// The world axis `x_w` of Eq. 4.
    pub reference_x: [f64; 3],
    /// Below this fraction of the circle inside the image a part is `not_visible`.
    pub min_visible_fraction: f64,
}

impl Default for SheetConfig {
    fn default() -> Self {
        Self {
            frames: 3,
            aligned_max_deg: 5.0,
            fallen_min_tilt_deg: 60.0,
            radius_factor: 0.85,
            min_points: 30,
            min_coverage: 0.6,
            fallen_depth_m: 0.03,
            max_centre_offset_m: 0.01,
            ransac_threshold_m: None,
            ransac_seed: 3,
            ransac_max_iterations: 200,
            roi: None,
            roi_margin_m: 0.05,
            roi_z_m: [-0.25, 0.25],
            sheet_z_m: 0.0,
            approach_distance_m: 0.10,
            reference_x: [1.0, 0.0, 0.0],
            min_visible_fraction: 0.5,
        }
    }
}

impl SheetConfig {
    /// The ROI to use for `layout`.
    pub fn roi_for(&self, layout: &Layout) -> Roi {
        if let Some(roi) = self.roi {
            return roi;
        }
        let (lo, hi) = layout.bounds();
        let m = self.roi_margin_m;
        Roi {
            min_m: [lo[0] - m, lo[1] - m, self.sheet_z_m + self.roi_z_m[0]],
            max_m: [hi[0] + m, hi[1] + m, self.sheet_z_m + self.roi_z_m[1]],
        }
    }

    /// Checks ranges; errors name the field.
    pub fn validate(&self) -> Result<(), TaskError> {
        let bad = |message: String| TaskError::BadInput { source_name: "sheet config".into(), message };
        if self.frames == 0 || self.frames > super::preprocess::MAX_MEDIAN_FRAMES {
            return Err(bad(format!("frames = {} (expected 1..=32)", self.frames)));
        }
        if !(self.radius_factor > 0.0 && self.radius_factor <= 1.5) {
            return Err(bad(format!("radius_factor = {} (expected 0 < f ≤ 1.5)", self.radius_factor)));
        }
        if !(self.aligned_max_deg > 0.0 && self.aligned_max_deg < self.fallen_min_tilt_deg) {
            return Err(bad(format!(
                "aligned_max_deg = {} must be positive and below fallen_min_tilt_deg = {}",
                self.aligned_max_deg, self.fallen_min_tilt_deg
            )));
        }
        if !(0.0..=1.0).contains(&self.min_coverage) || !(0.0..=1.0).contains(&self.min_visible_fraction) {
            return Err(bad("min_coverage and min_visible_fraction must lie in 0..=1".into()));
        }
        if Vector3::from(self.reference_x).norm() < 1e-9 {
            return Err(bad("reference_x has zero length".into()));
        }
        Ok(())
    }
}

/// What the application decided for one part.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PartState {
    /// Flat on the sheet: pick straight.
    Aligned,
    /// Tilted: pick along its normal (adaptive), approach first.
    Tilted,
    /// Fell through or stands on an edge: never picked.
    Fallen,
    /// Nothing measurable where the part should be: never picked.
    Absent,
    /// Outside the camera's view.
    NotVisible,
}

impl PartState {
    /// All states, in table order.
    pub const ALL: [PartState; 5] = [Self::Aligned, Self::Tilted, Self::Fallen, Self::Absent, Self::NotVisible];

    /// snake_case name (`aligned`, `not_visible`…).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Aligned => "aligned",
            Self::Tilted => "tilted",
            Self::Fallen => "fallen",
            Self::Absent => "absent",
            Self::NotVisible => "not_visible",
        }
    }

    /// Parses a name as written by [`PartState::name`].
    pub fn parse(text: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name().eq_ignore_ascii_case(text.trim()))
    }

    /// True when the robot may pick a part in this state.
    pub fn pickable(&self) -> bool {
        matches!(self, Self::Aligned | Self::Tilted)
    }
}

/// The analysis of one part, with the numbers behind the verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartResult {
    /// Part id.
    pub id: u32,
    /// Verdict.
    pub state: PartState,
    /// True when the robot may pick it (`aligned` or `tilted`).
    pub pickable: bool,
    /// Why, with numbers.
    pub reason: String,
    /// Angle between the part normal and the sheet normal, degrees.
    pub tilt_deg: Option<f64>,
    /// Direction the part slopes down to, degrees from base x in the sheet plane.
    pub tilt_direction_deg: Option<f64>,
    /// Tilt of the plain SVD (RANSAC) plane, degrees (the paper's estimator).
    pub tilt_svd_deg: Option<f64>,
    /// Part normal in the base frame (pointing up).
    pub normal: Option<[f64; 3]>,
    /// Height of the fitted plane above the part centre relative to the sheet, metres.
    pub height_m: Option<f64>,
    /// Part centre in the depth image, pixels.
    pub centre_px: Option<[f64; 2]>,
    /// Approximate circle radius in the depth image, pixels.
    pub radius_px: Option<f64>,
    /// Circle radius on the sheet, metres.
    pub radius_m: f64,
    /// Depth pixels inside the circle (in the image).
    pub circle_pixels: usize,
    /// Valid points among them inside the ROI.
    pub valid_points: usize,
    /// RANSAC inliers of the plane.
    pub inliers: usize,
    /// RMS point-to-plane distance of the inliers, millimetres.
    pub rms_mm: Option<f64>,
    /// `base_from_tool` at the part centre (Eq. 4–5).
    pub pose: Option<RigidTransform>,
    /// Approach pose along the normal (tilted parts).
    pub approach_pose: Option<RigidTransform>,
}

impl PartResult {
    fn empty(part: &Part, radius_m: f64) -> Self {
        Self {
            id: part.id,
            state: PartState::Absent,
            pickable: false,
            reason: String::new(),
            tilt_deg: None,
            tilt_direction_deg: None,
            tilt_svd_deg: None,
            normal: None,
            height_m: None,
            centre_px: None,
            radius_px: None,
            radius_m,
            circle_pixels: 0,
            valid_points: 0,
            inliers: 0,
            rms_mm: None,
            pose: None,
            approach_pose: None,
        }
    }
}

/// Kinect v1 axial σ (Nguyen et al. 2012, at normal incidence) plus half the Eq. 1 quantisation
/// step, for the default RANSAC threshold.
pub fn kinect_v1_threshold_m(z: f64) -> f64 {
    let sigma = 0.0012 + 0.0019 * (z - 0.4).powi(2);
    let step = 0.1236 / 2842.5 * (1.0 + (z / 0.1236).powi(2));
    (3.0 * sigma + 0.5 * step).max(0.004)
}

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

/// A part's measuring circle mapped into the depth image (step 1 of the module doc).
#[derive(Debug, Clone)]
struct PartMask {
    /// Circle radius, metres.
    radius_m: f64,
    /// Circle centre in the depth image.
    centre_px: Option<[f64; 2]>,
    /// Circle radius in the depth image at the centre's depth.
    radius_px: Option<f64>,
    /// Row-major indices of the circle's pixels inside the image.
    pixels: Vec<u32>,
    /// Circle pixels outside the image.
    outside: usize,
    /// Why the part cannot be seen at all, when so.
    not_visible: Option<String>,
}

/// Reusable per-thread buffers (no allocation per point or per part after warm-up).
#[derive(Default)]
struct Scratch {
    points: Vec<nalgebra::Point3<f32>>,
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

    fn check_cloud(&self, cloud: &OrganizedCloud) -> Result<(), TaskError> {
        let c = self.camera();
        if cloud.width != c.width
            || cloud.height != c.height
            || cloud.points.len() != c.pixel_count()
            || cloud.valid.len() != c.pixel_count()
        {
            return Err(TaskError::BadFrame {
                index: 0,
                what: format!(
                    "depth image is {}x{} but the depth camera is {}x{}",
                    cloud.width, cloud.height, c.width, c.height
                ),
            });
        }
        Ok(())
    }

    /// Analyses every part on a cropped cloud from [`SheetAnalyzer::crop`], parallel over parts.
    pub fn analyze_cloud(&self, cloud: &OrganizedCloud) -> Result<Vec<PartResult>, TaskError> {
        self.check_cloud(cloud)?;
        Ok(self
            .layout
            .parts
            .par_iter()
            .zip(self.masks.par_iter())
            .map_init(Scratch::default, |scratch, (part, mask)| self.analyze_part(cloud, part, mask, scratch))
            .collect())
    }

    /// As [`SheetAnalyzer::analyze_cloud`] on the calling thread (for timing on one core).
    pub fn analyze_cloud_sequential(&self, cloud: &OrganizedCloud) -> Result<Vec<PartResult>, TaskError> {
        self.check_cloud(cloud)?;
        let mut scratch = Scratch::default();
        Ok(self
            .layout
            .parts
            .iter()
            .zip(&self.masks)
            .map(|(part, mask)| self.analyze_part(cloud, part, mask, &mut scratch))
            .collect())
    }

    /// Crops a (median-filtered) depth image and analyses every part, parallel over parts.
    pub fn analyze(&self, depth: &DepthImage) -> Result<Vec<PartResult>, TaskError> {
        let mut cloud = empty_cloud();
        self.crop(depth, &mut cloud)?;
        self.analyze_cloud(&cloud)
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
            .map(|(part, mask)| self.analyze_part(&cloud, part, mask, &mut Scratch::default())))
    }

    fn analyze_part(&self, cloud: &OrganizedCloud, part: &Part, mask: &PartMask, scratch: &mut Scratch) -> PartResult {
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
        let sheet_z = cfg.sheet_z_m;
        let r = &self.rotation;
        let o = &self.translation;
        scratch.points.clear();
        for &i in &mask.pixels {
            let i = i as usize;
            if cloud.valid[i] {
                scratch.points.push(cloud.points[i]);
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
                "{:.0} % of the part's circle lies inside the image (need {:.0} %)",
                100.0 * visible,
                100.0 * cfg.min_visible_fraction
            );
            return result;
        }
        let needed = cfg.min_points.max((cfg.min_coverage * inside as f64).ceil() as usize).max(3);
        // Points well below the sheet: a part that fell through, partly hidden by the sheet.
        let below_limit = sheet_z - cfg.fallen_depth_m;
        let below = scratch
            .points
            .iter()
            .filter(|p| r[(2, 0)] * p.x as f64 + r[(2, 1)] * p.y as f64 + r[(2, 2)] * p.z as f64 + o.z < below_limit)
            .count();
        let fell_through = |result: &mut PartResult| {
            result.state = PartState::Fallen;
            result.reason = format!(
                "fell below the sheet: {below} of {} valid points lie more than {:.0} mm below it, too few at sheet level",
                result.valid_points,
                1000.0 * cfg.fallen_depth_m
            );
        };
        if scratch.points.len() < needed {
            if below >= cfg.min_points {
                fell_through(&mut result);
                return result;
            }
            result.state = PartState::Absent;
            result.reason = format!(
                "{} valid points in the circle of {} pixels (need {needed}): nothing at the part's place",
                scratch.points.len(),
                inside
            );
            return result;
        }
        let mean_z = scratch.points.iter().map(|p| p.z as f64).sum::<f64>() / scratch.points.len() as f64;
        let threshold = cfg.ransac_threshold_m.unwrap_or_else(|| kinect_v1_threshold_m(mean_z));
        let ransac_config = RansacConfig {
            inlier_threshold: threshold,
            max_iterations: cfg.ransac_max_iterations,
            confidence: 0.999,
            seed: cfg.ransac_seed ^ part.id as u64,
        };
        let fit = match ransac(&PlaneEstimator, &scratch.points, &ransac_config, needed) {
            Ok(fit) => fit,
            Err(_) if below >= cfg.min_points => {
                fell_through(&mut result);
                return result;
            }
            Err(e) => {
                result.state = PartState::Absent;
                result.reason = format!("no plane in the circle's {} points: {e}", scratch.points.len());
                return result;
            }
        };
        result.inliers = fit.inliers.len();
        let svd_normal = self.rotation * fit.model.normal;
        result.tilt_svd_deg = Some(svd_normal.z.abs().min(1.0).acos().to_degrees());
        // Disparity-space least squares on the inliers (see the module doc), one re-selection.
        let mut plane = disparity_plane(&scratch.points, &fit.inliers);
        if let Some((n, d)) = plane {
            let mut reselected = 0usize;
            let (mut sums, mut count) = (DisparitySums::default(), 0usize);
            for p in &scratch.points {
                let dist = (n.x * p.x as f64 + n.y * p.y as f64 + n.z * p.z as f64 + d).abs();
                if dist <= threshold {
                    sums.add(p);
                    count += 1;
                    reselected += 1;
                }
            }
            if count >= needed
                && let Some(refit) = sums.solve()
            {
                plane = Some(refit);
                result.inliers = reselected;
            }
        }
        let (normal_cam, d_cam) = match plane {
            Some(p) => p,
            None => {
                // Fall back on the SVD plane.
                let model = fit.model;
                (model.normal, model.d)
            }
        };
        // RMS distance of the inliers to the final plane.
        let mut sq = 0.0;
        let mut count = 0usize;
        for p in &scratch.points {
            let dist = normal_cam.x * p.x as f64 + normal_cam.y * p.y as f64 + normal_cam.z * p.z as f64 + d_cam;
            if dist.abs() <= threshold {
                sq += dist * dist;
                count += 1;
            }
        }
        result.rms_mm = Some(1000.0 * (sq / count.max(1) as f64).sqrt());
        // Into the base frame, normal pointing up.
        let mut normal = self.rotation * normal_cam;
        let point_on_plane_cam = Point3::from(-d_cam * normal_cam);
        let point_on_plane = self.base_from_camera.transform_point(&point_on_plane_cam);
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
        let height = if normal.z > 1e-6 {
            -(normal.x * part.x_m + normal.y * part.y_m + d) / normal.z - sheet_z
        } else {
            f64::NAN
        };
        result.height_m = height.is_finite().then_some(height);
        let top = height + radius_m * tilt.tan();
        let numbers = format!(
            "tilt {tilt_deg:.1}°, plane {:+.1} mm at the centre, {} inliers of {} points (threshold {:.1} mm)",
            1000.0 * height,
            result.inliers,
            result.valid_points,
            1000.0 * threshold
        );
        if !height.is_finite() || tilt_deg > cfg.fallen_min_tilt_deg {
            result.state = PartState::Fallen;
            result.reason = format!("standing on an edge: {numbers} (steeper than {:.0}°)", cfg.fallen_min_tilt_deg);
            return result;
        }
        if top < -cfg.fallen_depth_m {
            result.state = PartState::Fallen;
            result.reason = format!(
                "fell below the sheet: highest point {:.0} mm below it (limit {:.0} mm); {numbers}",
                -1000.0 * top,
                1000.0 * cfg.fallen_depth_m
            );
            return result;
        }
        let offset_limit =
            cfg.max_centre_offset_m + 0.5 * part.width_m.max(part.height_m) * (1.0 - tilt.cos()) * tilt.sin();
        if height.abs() > offset_limit {
            result.state = PartState::Absent;
            result.reason = format!(
                "no part at sheet level: the plane lies {:+.0} mm from the sheet at the centre (limit ±{:.0} mm for \
                 {tilt_deg:.1}°), the support or tray through the empty cut-out; {numbers}",
                1000.0 * height,
                1000.0 * offset_limit
            );
            return result;
        }
        let position = Point3::new(part.x_m, part.y_m, sheet_z + height);
        let Ok(rotation) = tool_frame(&normal, &Vector3::from(cfg.reference_x)) else {
            result.state = PartState::Fallen;
            result.reason = format!("normal parallel to the reference axis, no tool frame: {numbers}");
            return result;
        };
        let pose = RigidTransform::from_parts(rotation, position.coords);
        result.pose = Some(pose);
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
        result
    }
}

/// Sums for the disparity-space plane `1/z = a·x/z + b·y/z + c`.
#[derive(Default)]
struct DisparitySums {
    ata: Matrix3<f64>,
    atb: Vector3<f64>,
}

impl DisparitySums {
    #[inline]
    fn add(&mut self, p: &nalgebra::Point3<f32>) {
        let z = p.z as f64;
        if z.is_nan() || z <= 0.0 {
            return;
        }
        let row = Vector3::new(p.x as f64 / z, p.y as f64 / z, 1.0);
        self.ata += row * row.transpose();
        self.atb += row / z;
    }

    /// Normal (unit) and offset of `n·p + d = 0` in the camera frame.
    fn solve(&self) -> Option<(Vector3<f64>, f64)> {
        let abc = self.ata.lu().solve(&self.atb)?;
        let norm = abc.norm();
        (norm.is_finite() && norm > 1e-12).then(|| (abc / norm, -1.0 / norm))
    }
}

fn disparity_plane(points: &[nalgebra::Point3<f32>], inliers: &[usize]) -> Option<(Vector3<f64>, f64)> {
    let mut sums = DisparitySums::default();
    for &i in inliers {
        sums.add(&points[i]);
    }
    sums.solve()
}

/// Maps a part's measuring circle ([`Part::measuring_circle`] × `radius_factor`) into the depth
/// image: a pixel belongs to it when its ray (Eq. 2 inverted, then Eq. 3) meets the sheet plane
/// inside the circle.
fn part_mask(
    camera: &PinholeCamera,
    base_from_camera: &RigidTransform,
    camera_from_base: &RigidTransform,
    part: &Part,
    cfg: &SheetConfig,
) -> PartMask {
    let (centre, circle_radius) = part.measuring_circle();
    let radius_m = cfg.radius_factor * circle_radius;
    let sheet_z = cfg.sheet_z_m;
    let mut mask =
        PartMask { radius_m, centre_px: None, radius_px: None, pixels: Vec::new(), outside: 0, not_visible: None };
    let centre_cam = camera_from_base.transform_point(&Point3::new(centre[0], centre[1], sheet_z));
    let Some(centre_px) = camera.project(&centre_cam) else {
        mask.not_visible =
            Some(format!("part centre is behind the camera (z = {:.3} m in the camera frame)", centre_cam.z));
        return mask;
    };
    mask.centre_px = Some([centre_px.x, centre_px.y]);
    mask.radius_px = Some(radius_m * camera.fx / centre_cam.z);
    // Bounding box of the circle in the image: project 16 rim points.
    let (mut u0, mut v0, mut u1, mut v1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    for k in 0..16 {
        let a = k as f64 / 16.0 * std::f64::consts::TAU;
        let rim = Point3::new(centre[0] + radius_m * a.cos(), centre[1] + radius_m * a.sin(), sheet_z);
        match camera.project(&camera_from_base.transform_point(&rim)) {
            Some(px) => {
                u0 = u0.min(px.x);
                v0 = v0.min(px.y);
                u1 = u1.max(px.x);
                v1 = v1.max(px.y);
            }
            None => {
                mask.not_visible = Some("the part's circle reaches behind the camera".to_string());
                return mask;
            }
        }
    }
    let (u0, v0, u1, v1) =
        ((u0 - 2.0).floor() as i64, (v0 - 2.0).floor() as i64, (u1 + 2.0).ceil() as i64, (v1 + 2.0).ceil() as i64);
    let (w, h) = (camera.width as i64, camera.height as i64);
    let r = base_from_camera.rotation_matrix();
    let o = base_from_camera.translation();
    let r_sq = radius_m * radius_m;
    for v in v0..=v1 {
        for u in u0..=u1 {
            let (rx, ry) = camera.normalized(&Pixel::new(u as f64, v as f64));
            // Ray direction in the base frame, meeting the sheet plane.
            let dz = r[(2, 0)] * rx + r[(2, 1)] * ry + r[(2, 2)];
            if dz.abs() < 1e-12 {
                continue;
            }
            let s = (sheet_z - o.z) / dz;
            if s <= 0.0 {
                continue;
            }
            let qx = o.x + s * (r[(0, 0)] * rx + r[(0, 1)] * ry + r[(0, 2)]) - centre[0];
            let qy = o.y + s * (r[(1, 0)] * rx + r[(1, 1)] * ry + r[(1, 2)]) - centre[1];
            if qx * qx + qy * qy > r_sq {
                continue;
            }
            if u >= 0 && v >= 0 && u < w && v < h {
                mask.pixels.push((v * w + u) as u32);
            } else {
                mask.outside += 1;
            }
        }
    }
    mask
}
