//! The tunables of the sheet application ([`SheetConfig`], defaults from seed 003), their ranges,
//! and when a sheet's verdicts want a second look on more frames.

use super::layout::Layout;
use super::preprocess::{MAX_MEDIAN_FRAMES, Roi};
use super::verdict::{PartResult, PartState};
use crate::TaskError;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use sightline_geometry::DepthNoiseModel;

/// The narrowest noise band ([`SheetConfig::noise_band_m`]), metres. It is the floor the sheet
/// application's RANSAC threshold has had from its first version; no measurement here derives it
/// (the Kinect v1 band reaches it only nearer than about 0.8 m).
pub const MIN_NOISE_BAND_M: f64 = 0.004;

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
    /// RANSAC inlier distance, metres; `None` = the depth noise's band at the part's depth
    /// ([`SheetConfig::noise_band_m`]).
    pub ransac_threshold_m: Option<f64>,
    /// The depth camera's noise: it sizes the RANSAC and floor-level bands
    /// ([`SheetConfig::noise_band_m`]), the landing search's standard error and the window in
    /// which the temporal mean may move a point (one depth step). Seed 003's Kinect v1 by default
    /// (`{ model = "kinect_v1" }`); a cell with another depth camera names its model here.
    pub depth_noise: DepthNoiseModel,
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
    /// Farthest the layout may lie from the cut-outs seen open ([`super::holes`]), metres;
    /// `None` = one depth pixel's footprint at the camera's range to the layout's centre
    /// (`range / f`, ≈ 3 mm at 1.7 m for the Kinect v1).
    pub layout_tolerance_m: Option<f64>,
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
            depth_noise: DepthNoiseModel::KINECT_V1,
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
            layout_tolerance_m: None,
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

    /// The band a reading at depth `z` lies in around its surface: 3σ of the depth noise plus
    /// half its depth step, at least [`MIN_NOISE_BAND_M`] (the RANSAC threshold and the
    /// floor-level test).
    pub fn noise_band_m(&self, z: f64) -> f64 {
        self.depth_noise.inlier_band_m(z, 3.0).max(MIN_NOISE_BAND_M)
    }

    /// Checks ranges; errors name the field.
    pub fn validate(&self) -> Result<(), TaskError> {
        let bad = |message: String| TaskError::BadInput { source_name: "sheet config".into(), message };
        self.depth_noise.validate().map_err(|e| bad(format!("depth_noise: {e}")))?;
        if self.frames == 0 || self.frames > MAX_MEDIAN_FRAMES {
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
        if !(self.frames..=MAX_MEDIAN_FRAMES).contains(&self.second_look_frames) {
            return Err(bad(format!(
                "second_look_frames = {} (expected frames = {} ..= {})",
                self.second_look_frames, self.frames, MAX_MEDIAN_FRAMES
            )));
        }
        if self.layout_tolerance_m.is_some_and(|t| !(t.is_finite() && t > 0.0)) {
            return Err(bad(format!("layout_tolerance_m = {:?} (expected finite and > 0)", self.layout_tolerance_m)));
        }
        if Vector3::from(self.reference_x).norm() < 1e-9 {
            return Err(bad("reference_x has zero length".into()));
        }
        Ok(())
    }
}
