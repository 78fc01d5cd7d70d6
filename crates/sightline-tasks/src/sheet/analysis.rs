//! Per-part analysis (seed 003 §3.3) and the tool frame (Eq. 4–5).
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
//!    report (`tilt_svd_deg`) so both candidates are visible. These least squares take each
//!    inlier at the frames' temporal mean depth when the caller gives the mean: the median chooses
//!    the points (robust to a stray reading), the mean measures them (finer than one raw count),
//!    wherever it lies within one raw count of the median (else the median's depth stands).
//!    On the confusion sheets of seeds 1–6 the largest tilt measured on an aligned part fell from
//!    5.54° to 4.13° (one `aligned` part had been called `tilted`), and the largest error on a
//!    tilted one from 4.65° to 3.94°. *Second departure:* the plane is
//!    refit once over the whole part — the points within the threshold of it whose place on it,
//!    turned flat about its horizontal line through the part centre, lies `edge_margin_m`
//!    inside the outline — when that holds more points than the circle. Tilt precision grows with
//!    the spread of the points, so on the 210 mm Table 1 parts at 1.7 m σ over three runs fell
//!    from 0.46° to 0.33° (seed 3; 0.19–0.31° on seeds 1, 2, 4, 5, 6, were 0.22–0.48°).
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
//!    floor, and [`super::landing`] searches every place the part could lie for the one whose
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

use super::landing::{self, LandingGrid};
use super::layout::{Layout, Part};
use super::preprocess::{Roi, crop_to_roi_into};
use crate::TaskError;
use nalgebra::{Matrix3, Point3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sightline_geometry::cloud::{BackProjector, OrganizedCloud};
use sightline_geometry::polygon::signed_edge_distance;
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
    /// Steepest plane taken as a part in its cut-out, degrees; steeper ones are the support's
    /// slats (vertical plates) seen through an empty cut-out.
    pub max_tilt_deg: f64,
    /// The measured region is the part's footprint (its layout outline on the sheet plane) inset
    /// by this margin, metres: it keeps the kerf, the sheet's edge and the depth-edge pixels
    /// (the Kinect's 9×9 correlation window straddles the edge) out of the fit.
    pub edge_margin_m: f64,
    /// ... within this fraction of half the part's smaller side from its centre (the line a
    /// tilting part pivots about): farther out a tilted part's surface leaves its place on the
    /// sheet plane as seen along the camera's rays.
    pub radius_factor: f64,
    /// Fewest valid points (and RANSAC inliers) for a plane.
    pub min_points: usize,
    /// Fewest RANSAC inliers as a fraction of the circle's pixels.
    pub min_coverage: f64,
    /// A plane whose highest point within the measured region lies this far below the sheet is
    /// not a part in its cut-out (the support or the floor seen through it), metres.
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
    /// Sheet (and part) thickness, metres: a fallen part's top lies this far above the floor.
    pub thickness_m: f64,
    /// Depth of the floor (the tray a part falls onto) below the sheet's top surface, metres;
    /// sightline-sim's sheet cell: 3 mm sheet on 150 mm slats, tray 50 mm below them.
    pub floor_depth_m: f64,
    /// A falling part lands up to this far from straight below its cut-out, metres: the landing
    /// zone is the footprint grown by it.
    pub fall_slide_m: f64,
    /// An empty cut-out is `fallen` when the best place of the landing zone for the part scores
    /// at least this (module `landing`: `(height − thickness/2) / standard error`).
    pub fallen_min_score: f64,
    /// ... and `absent` when every place scores at most this; between the two,
    /// `fallen_or_absent`.
    pub absent_max_score: f64,
    /// Frames of the temporal mean on which an empty cut-out is judged: a sheet with one is
    /// looked at a second time ([`SheetConfig::wants_second_look`]); the mean's noise falls as
    /// 1/√frames (30: 1 s at 30 fps).
    pub second_look_frames: usize,
    /// ... and so is a sheet with a part whose tilt reads within this of `aligned_max_deg`,
    /// degrees: on 3 frames a small aligned part far off can read 5–8°.
    pub second_look_tilt_band_deg: f64,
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
            max_tilt_deg: 60.0,
            edge_margin_m: 0.008,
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
            thickness_m: 0.003,
            floor_depth_m: 0.203,
            fall_slide_m: 0.03,
            fallen_min_score: 1.5,
            absent_max_score: -3.0,
            second_look_frames: 30,
            second_look_tilt_band_deg: 3.0,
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

    /// True when the verdicts `parts`, measured on a temporal mean of `mean_frames`, want a
    /// second look on `second_look_frames`: an empty cut-out (`fallen`, `absent`,
    /// `fallen_or_absent`), or a part whose tilt reads within `second_look_tilt_band_deg` of
    /// `aligned_max_deg`.
    pub fn wants_second_look(&self, parts: &[PartResult], mean_frames: usize) -> bool {
        mean_frames < self.second_look_frames
            && parts.iter().any(|p| match p.state {
                PartState::Fallen | PartState::Absent | PartState::FallenOrAbsent => true,
                PartState::Aligned | PartState::Tilted => {
                    p.tilt_deg.is_some_and(|t| (t - self.aligned_max_deg).abs() < self.second_look_tilt_band_deg)
                }
                PartState::NotVisible => false,
            })
    }

    /// Checks ranges; errors name the field.
    pub fn validate(&self) -> Result<(), TaskError> {
        let bad = |message: String| TaskError::BadInput { source_name: "sheet config".into(), message };
        if self.frames == 0 || self.frames > super::preprocess::MAX_MEDIAN_FRAMES {
            return Err(bad(format!("frames = {} (expected 1..=32)", self.frames)));
        }
        if !((0.0..0.5).contains(&self.edge_margin_m) && self.radius_factor > 0.0 && self.radius_factor <= 1.5) {
            return Err(bad(format!(
                "edge_margin_m = {} and radius_factor = {} (expected 0 ≤ m < 0.5 and 0 < f ≤ 1.5)",
                self.edge_margin_m, self.radius_factor
            )));
        }
        if !(self.thickness_m > 0.0 && self.floor_depth_m > self.thickness_m + self.fallen_depth_m) {
            return Err(bad(format!(
                "floor_depth_m = {} must exceed thickness_m = {} (> 0) plus fallen_depth_m = {}",
                self.floor_depth_m, self.thickness_m, self.fallen_depth_m
            )));
        }
        if !(self.aligned_max_deg > 0.0 && self.aligned_max_deg < self.max_tilt_deg) {
            return Err(bad(format!(
                "aligned_max_deg = {} must be positive and below max_tilt_deg = {}",
                self.aligned_max_deg, self.max_tilt_deg
            )));
        }
        if ![self.min_coverage, self.min_visible_fraction].iter().all(|f| (0.0..=1.0).contains(f)) {
            return Err(bad("min_coverage and min_visible_fraction must lie in 0..=1".into()));
        }
        if !(0.0..=0.1).contains(&self.fall_slide_m) {
            return Err(bad(format!("fall_slide_m = {} (expected 0 ≤ s ≤ 0.1)", self.fall_slide_m)));
        }
        if !(self.absent_max_score.is_finite() && self.fallen_min_score > self.absent_max_score) {
            return Err(bad(format!(
                "fallen_min_score = {} must exceed absent_max_score = {} (both finite)",
                self.fallen_min_score, self.absent_max_score
            )));
        }
        if self.second_look_tilt_band_deg.is_nan() || self.second_look_tilt_band_deg < 0.0 {
            return Err(bad(format!("second_look_tilt_band_deg = {} (expected ≥ 0)", self.second_look_tilt_band_deg)));
        }
        if !(self.frames..=super::preprocess::MAX_MEDIAN_FRAMES).contains(&self.second_look_frames) {
            return Err(bad(format!(
                "second_look_frames = {} (expected frames = {} ..= {})",
                self.second_look_frames,
                self.frames,
                super::preprocess::MAX_MEDIAN_FRAMES
            )));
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
    /// Fell through its cut-out and seen lying on the floor below it: never picked.
    Fallen,
    /// Empty cut-out and the floor where it would have landed seen bare: picked. Never picked.
    Absent,
    /// Empty cut-out and too little of the landing zone seen to tell a fallen part from a picked
    /// one: never picked.
    FallenOrAbsent,
    /// Outside the camera's view.
    NotVisible,
}

impl PartState {
    /// All states, in table order.
    pub const ALL: [PartState; 6] =
        [Self::Aligned, Self::Tilted, Self::Fallen, Self::Absent, Self::FallenOrAbsent, Self::NotVisible];

    /// snake_case name (`aligned`, `not_visible`…).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Aligned => "aligned",
            Self::Tilted => "tilted",
            Self::Fallen => "fallen",
            Self::Absent => "absent",
            Self::FallenOrAbsent => "fallen_or_absent",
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
    /// Radius of the part's measuring circle on the sheet (Fig. 6b), metres.
    pub radius_m: f64,
    /// Depth pixels of the measured footprint (in the image).
    pub circle_pixels: usize,
    /// Valid points among them inside the ROI.
    pub valid_points: usize,
    /// Points of the final plane fit: the circle's RANSAC inliers, or the whole part's
    /// (`surface_points`) when that refit has more.
    pub inliers: usize,
    /// Points of the whole-part refit (step 3 of the module doc), 0 when not used.
    pub surface_points: usize,
    /// RMS point-to-plane distance of the inliers, millimetres.
    pub rms_mm: Option<f64>,
    /// Empty cut-out: valid points at floor level in the best place for a part that fell.
    pub floor_points: usize,
    /// Empty cut-out: their mean height above the floor, millimetres (a part lying there: its
    /// thickness).
    pub floor_height_mm: Option<f64>,
    /// Empty cut-out: that place's score, `(height − thickness/2) / standard error`.
    pub floor_score: Option<f64>,
    /// Empty cut-out: that place, `[x mm, y mm, turn °]` from straight below the cut-out.
    pub floor_place: Option<[f64; 3]>,
    /// Empty cut-out: the fraction of the landing zone seen at floor level.
    pub landing_seen: Option<f64>,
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
            surface_points: 0,
            rms_mm: None,
            floor_points: 0,
            floor_height_mm: None,
            floor_score: None,
            floor_place: None,
            landing_seen: None,
            pose: None,
            approach_pose: None,
        }
    }
}

/// Kinect v1 axial σ (Nguyen et al. 2012, at normal incidence) plus half the Eq. 1 quantisation
/// step, for the default RANSAC threshold.
pub fn kinect_v1_threshold_m(z: f64) -> f64 {
    (3.0 * kinect_v1_sigma_m(z) + 0.5 * kinect_v1_step_m(z)).max(0.004)
}

/// Kinect v1 axial σ at depth `z` and normal incidence (Nguyen et al. 2012), metres.
pub fn kinect_v1_sigma_m(z: f64) -> f64 {
    0.0012 + 0.0019 * (z - 0.4).powi(2)
}

/// Depth step of one Kinect v1 raw count at depth `z` (Eq. 1's derivative), metres.
fn kinect_v1_step_m(z: f64) -> f64 {
    0.1236 / 2842.5 * (1.0 + (z / 0.1236).powi(2))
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
    /// Row-major indices of the footprint's pixels inside the image.
    pixels: Vec<u32>,
    /// Footprint pixels outside the image.
    outside: usize,
    /// Pixels whose ray meets the top of a part lying on the floor on the landing grid, and
    /// their cells.
    landing_pixels: Vec<u32>,
    landing_cells: Vec<u32>,
    /// The places a part that fell through the cut-out can lie.
    landing: LandingGrid,
    /// Radius of the measured region around the part centre, metres.
    reach_m: f64,
    /// The part's outline in the sheet frame and its centre (for the whole-part refit).
    outline: Vec<[f64; 2]>,
    centre_xy: [f64; 2],
    /// Where the whole-part refit may take points: the outline inset by `edge_margin_m`.
    inset: InsetRaster,
    /// Why the part cannot be seen at all, when so.
    not_visible: Option<String>,
}

/// Reusable per-thread buffers (no allocation per point or per part after warm-up).
#[derive(Default)]
struct Scratch {
    /// The footprint's valid points (the median's).
    points: Vec<nalgebra::Point3<f32>>,
    /// The same points moved along their rays to the temporal mean's depth, for the least
    /// squares (the median's points when there is no mean).
    fit_points: Vec<nalgebra::Point3<f32>>,
    /// The landing grid's sums (empty cut-outs).
    landing: landing::Sums,
}

/// The temporal mean behind a median ([`temporal_mean`](super::temporal_mean)) and how many
/// frames it averages: the finer depth for the planes' least squares and for the floor below an
/// empty cut-out (module doc, steps 3 and 6). It may average more frames than the median (a
/// second look at an empty cut-out, [`SheetConfig::second_look_frames`]).
#[derive(Debug, Clone, Copy)]
pub struct FrameMean<'a> {
    /// Per-pixel mean depth, the median's size.
    pub depth: &'a DepthImage,
    /// Frames averaged.
    pub frames: usize,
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
                scratch.fit_points.push(at_mean_depth((cloud, mean), i));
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
        let threshold = cfg.ransac_threshold_m.unwrap_or_else(|| kinect_v1_threshold_m(mean_z));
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
                    sums.add(&at_mean_depth((cloud, mean), i));
                    count += 1;
                }
            }
        }
        Some((sums.solve()?, count))
    }

    /// The verdict for an empty cut-out (`why`), step 6 of the module doc: the floor-level
    /// points of the landing area (within the Kinect v1 threshold at each point's depth of the
    /// height of a part lying there) searched for the place of a part that fell
    /// ([`LandingGrid::search`]). `fallen` when the best place scores at least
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
            let p = at_mean_depth((cloud, mean), i);
            let z = r[(2, 0)] * p.x as f64 + r[(2, 1)] * p.y as f64 + r[(2, 2)] * p.z as f64 + o.z;
            ((z - middle).abs() <= kinect_v1_threshold_m(p.z as f64)).then_some((cell, z - floor_z, p.z as f64))
        });
        let frames = mean.map_or(1, |m| m.frames);
        let search = mask.landing.search(
            floor_level,
            &mask.landing_cells,
            (cfg.thickness_m, frames, cfg.min_points),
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

/// The median's point `i` moved along its ray to the temporal mean's depth (module doc, steps 3
/// and 6). The median's point without a mean, or where the mean lies more than one raw count
/// from the median: a stray reading in one frame drags the mean but not the median.
#[inline]
fn at_mean_depth((cloud, mean): (&OrganizedCloud, Option<FrameMean<'_>>), i: usize) -> nalgebra::Point3<f32> {
    let point = cloud.points[i];
    match mean.map(|m| m.depth.as_slice()[i]) {
        Some(z) if ((z - point.z) as f64).abs() <= kinect_v1_step_m(point.z as f64) => point * (z / point.z),
        _ => point,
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

/// Maps a part into the depth image (step 1 of the module doc): its footprint on the sheet plane
/// inset by `edge_margin_m`, and its footprint on the top of a part lying on the floor straight
/// below the cut-out; plus the measuring circle for the picture.
fn part_mask(
    camera: &PinholeCamera,
    base_from_camera: &RigidTransform,
    camera_from_base: &RigidTransform,
    part: &Part,
    cfg: &SheetConfig,
) -> PartMask {
    let (centre, radius_m) = part.measuring_circle();
    let outline = part.outline();
    let reach_m = cfg.radius_factor * part.inscribed_radius_m();
    let mut mask = PartMask {
        radius_m,
        centre_px: None,
        radius_px: None,
        pixels: Vec::new(),
        outside: 0,
        landing_pixels: Vec::new(),
        landing_cells: Vec::new(),
        landing: LandingGrid::default(),
        reach_m,
        outline: Vec::new(),
        centre_xy: [part.x_m, part.y_m],
        inset: InsetRaster::new(&outline, cfg.edge_margin_m),
        not_visible: None,
    };
    let centre_cam = camera_from_base.transform_point(&Point3::new(centre[0], centre[1], cfg.sheet_z_m));
    let Some(centre_px) = camera.project(&centre_cam) else {
        mask.not_visible =
            Some(format!("part centre is behind the camera (z = {:.3} m in the camera frame)", centre_cam.z));
        return mask;
    };
    mask.centre_px = Some([centre_px.x, centre_px.y]);
    mask.radius_px = Some(radius_m * camera.fx / centre_cam.z);
    let sheet = Footprint {
        outline: &outline,
        plane_z: cfg.sheet_z_m,
        inset_m: cfg.edge_margin_m,
        within: Some(([part.x_m, part.y_m], reach_m)),
    };
    match sheet.pixels(camera, base_from_camera, camera_from_base) {
        Some((pixels, _, outside)) => (mask.pixels, mask.outside) = (pixels, outside),
        None => {
            mask.not_visible = Some("the part's footprint reaches behind the camera".to_string());
            return mask;
        }
    }
    // The landing grid's square on the top of a part lying on the floor.
    mask.landing = LandingGrid::new(part, &outline, cfg.fall_slide_m);
    let e = mask.landing.half_side_m();
    let square = [[-e, -e], [e, -e], [e, e], [-e, e]].map(|[x, y]| [part.x_m + x, part.y_m + y]);
    let landing = Footprint {
        outline: &square,
        plane_z: cfg.sheet_z_m - cfg.floor_depth_m + cfg.thickness_m,
        inset_m: 0.0,
        within: None,
    };
    if let Some((pixels, hits, _)) = landing.pixels(camera, base_from_camera, camera_from_base) {
        for (pixel, [x, y]) in pixels.into_iter().zip(hits) {
            if let Some(cell) = mask.landing.cell(x - part.x_m, y - part.y_m) {
                mask.landing_pixels.push(pixel);
                mask.landing_cells.push(cell);
            }
        }
    }
    mask.outline = outline;
    mask
}

/// A polygon's inside less a margin on a 2 mm grid (sheet frame): one lookup per point where
/// [`signed_edge_distance`] walks every edge, for the whole-part refit that tests a few thousand
/// pixels per part and frame.
#[derive(Debug, Clone)]
struct InsetRaster {
    origin: [f64; 2],
    cols: usize,
    rows: usize,
    inside: Vec<bool>,
}

impl InsetRaster {
    const CELL_M: f64 = 0.002;

    fn new(outline: &[[f64; 2]], margin_m: f64) -> Self {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for q in outline {
            for k in 0..2 {
                lo[k] = lo[k].min(q[k]);
                hi[k] = hi[k].max(q[k]);
            }
        }
        if !(lo[0].is_finite() && hi[0].is_finite()) {
            return Self { origin: [0.0; 2], cols: 0, rows: 0, inside: Vec::new() };
        }
        let cols = ((hi[0] - lo[0]) / Self::CELL_M).ceil() as usize + 1;
        let rows = ((hi[1] - lo[1]) / Self::CELL_M).ceil() as usize + 1;
        let inside = (0..rows)
            .flat_map(|j| (0..cols).map(move |i| (i, j)))
            .map(|(i, j)| {
                let p = [lo[0] + (i as f64 + 0.5) * Self::CELL_M, lo[1] + (j as f64 + 0.5) * Self::CELL_M];
                signed_edge_distance(outline, p) >= margin_m
            })
            .collect();
        Self { origin: lo, cols, rows, inside }
    }

    #[inline]
    fn contains(&self, x: f64, y: f64) -> bool {
        let (i, j) = ((x - self.origin[0]) / Self::CELL_M, (y - self.origin[1]) / Self::CELL_M);
        i >= 0.0 && j >= 0.0 && (i as usize) < self.cols && (j as usize) < self.rows && {
            self.inside[j as usize * self.cols + i as usize]
        }
    }
}

/// A region of a horizontal plane: the points at least `inset_m` inside `outline` (negative: up to
/// `−inset_m` outside it) at height `plane_z`, and within the disc `within` (centre, radius) when
/// given.
struct Footprint<'a> {
    outline: &'a [[f64; 2]],
    plane_z: f64,
    inset_m: f64,
    within: Option<([f64; 2], f64)>,
}

impl Footprint<'_> {
    /// The depth pixels whose ray (Eq. 2 inverted, then Eq. 3) meets the plane inside the region:
    /// row-major indices inside the image, where their rays meet the plane (`[x, y]`, base
    /// frame) and the count outside the image; `None` when the region reaches behind the camera.
    fn pixels(
        &self,
        camera: &PinholeCamera,
        base_from_camera: &RigidTransform,
        camera_from_base: &RigidTransform,
    ) -> Option<(Vec<u32>, Vec<[f64; 2]>, usize)> {
        // Image bounding box: the corners of the (grown) outline's box.
        let grow = (-self.inset_m).max(0.0);
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for q in self.outline {
            for k in 0..2 {
                lo[k] = lo[k].min(q[k] - grow);
                hi[k] = hi[k].max(q[k] + grow);
            }
        }
        let (mut u0, mut v0, mut u1, mut v1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for (x, y) in [(lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])] {
            let px = camera.project(&camera_from_base.transform_point(&Point3::new(x, y, self.plane_z)))?;
            u0 = u0.min(px.x);
            v0 = v0.min(px.y);
            u1 = u1.max(px.x);
            v1 = v1.max(px.y);
        }
        let (u0, v0, u1, v1) =
            ((u0 - 2.0).floor() as i64, (v0 - 2.0).floor() as i64, (u1 + 2.0).ceil() as i64, (v1 + 2.0).ceil() as i64);
        let (w, h) = (camera.width as i64, camera.height as i64);
        let r = base_from_camera.rotation_matrix();
        let o = base_from_camera.translation();
        let (mut pixels, mut hits, mut outside) = (Vec::new(), Vec::new(), 0);
        for v in v0..=v1 {
            for u in u0..=u1 {
                let (rx, ry) = camera.normalized(&Pixel::new(u as f64, v as f64));
                // Ray direction in the base frame, meeting the plane.
                let dz = r[(2, 0)] * rx + r[(2, 1)] * ry + r[(2, 2)];
                if dz.abs() < 1e-12 {
                    continue;
                }
                let s = (self.plane_z - o.z) / dz;
                if s <= 0.0 {
                    continue;
                }
                let qx = o.x + s * (r[(0, 0)] * rx + r[(0, 1)] * ry + r[(0, 2)]);
                let qy = o.y + s * (r[(1, 0)] * rx + r[(1, 1)] * ry + r[(1, 2)]);
                if self.within.is_some_and(|(c, r)| (qx - c[0]).hypot(qy - c[1]) > r)
                    || signed_edge_distance(self.outline, [qx, qy]) < self.inset_m
                {
                    continue;
                }
                if u >= 0 && v >= 0 && u < w && v < h {
                    pixels.push((v * w + u) as u32);
                    hits.push([qx, qy]);
                } else {
                    outside += 1;
                }
            }
        }
        Some((pixels, hits, outside))
    }
}
