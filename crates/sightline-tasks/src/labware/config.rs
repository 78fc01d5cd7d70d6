//! Configuration of the labware application, serde (TOML or JSON), every field defaulted.

use serde::{Deserialize, Serialize};
use sightline_geometry::RansacConfig;
use sightline_vision::features::OrbConfig;
use sightline_vision::matching::MatchConfig;
use sightline_vision::preprocess::{PreprocessChain, PreprocessStep};

/// How references are taught (see [`super::catalog`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TeachConfig {
    /// Resolution the reference is resampled to, pixels per millimetre. Best close to the
    /// resolution the mark has in the detection image.
    pub px_per_mm: f64,
    /// Gaussian blur of the resampled reference, σ in pixels (the camera's optics and the
    /// rectification's resampling blur the scene; a crisp reference matches worse).
    pub blur_sigma_px: f64,
    /// Edge-replicated border added before ORB so keypoints can lie on the mark's border.
    pub pad_px: u32,
    /// ORB on the reference.
    pub orb: OrbConfig,
    /// Fewest keypoints a usable reference has.
    pub min_keypoints: usize,
}

impl Default for TeachConfig {
    fn default() -> Self {
        Self {
            px_per_mm: 1.25,
            blur_sigma_px: 0.7,
            pad_px: 20,
            orb: OrbConfig {
                n_features: 400,
                scale_factor: 1.25,
                n_levels: 3,
                fast_threshold: 12,
                min_fast_threshold: 5,
                features_per_cell: 2.0,
                harris_k: 0.04,
            },
            min_keypoints: 20,
        }
    }
}

/// One strip of a top view: a horizontal plane of the base frame at `plane_z_m`, between
/// `x_range_m[0]` (near) and `x_range_m[1]` (far).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopViewStrip {
    /// Height of the plane, base frame z, metres.
    pub plane_z_m: f64,
    /// Base x range covered, metres `[near, far]`.
    pub x_range_m: [f64; 2],
}

/// Top view of the workstation: the colour image resampled onto horizontal planes of the robot
/// base frame. A mark lying on such a plane appears undistorted, upright and at a known scale,
/// whatever its position P1–P8. This is this project's generalisation of the paper's Y-band crop
/// (Fig. 8): each strip is the band of bench where marks can be, given the ±3 cm robot–bench
/// distance error — one at the height of the lids, one at the bench for the holder marks.
/// The strips are stacked (first strip at the top) into one detection image.
///
/// Axes of a strip: columns run along base −y (left to right as seen by a camera looking along
/// +x), rows along base −x (far at the top). Pixel centres at integers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RectifyConfig {
    /// The strips, top to bottom.
    pub strips: Vec<TopViewStrip>,
    /// Base y range covered, metres `[right, left]`.
    pub y_range_m: [f64; 2],
    /// Resolution of the top view, pixels per millimetre on each plane.
    pub px_per_mm: f64,
}

impl Default for RectifyConfig {
    fn default() -> Self {
        Self {
            strips: vec![
                // Each strip holds a whole mark wherever the ±3 cm robot–bench distance error
                // puts it, plus 10 mm: a mark cut by a strip's edge is measured on the wrong
                // plane and fails the size gate.
                // Lid marks (60 mm deep): top at 0.854 m, centres at x 0.72–0.78 m.
                TopViewStrip { plane_z_m: 0.854, x_range_m: [0.68, 0.82] },
                // Holder marks (50 mm deep) on the bench (0.75 m), 90 mm in front of the lids:
                // centres at x 0.63–0.69 m.
                TopViewStrip { plane_z_m: 0.7503, x_range_m: [0.595, 0.725] },
            ],
            y_range_m: [-0.62, 0.62],
            px_per_mm: 1.2,
        }
    }
}

/// Where marks can lie, i.e. what the detection image is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Surface {
    /// The planes given in [`LabwareConfig::rectify`] (a fixed cell): their top view.
    #[default]
    Config,
    /// The colour image itself, whole or [`LabwareConfig::roi_band_px`] (the paper's band):
    /// the only mode for a 2D camera or a plain photo.
    None,
}

impl Surface {
    /// Parses `config` or `none` (the command line's `--surface`).
    pub fn parse(text: &str) -> Option<Self> {
        match text.to_ascii_lowercase().as_str() {
            "config" => Some(Self::Config),
            "none" | "image" => Some(Self::None),
            _ => None,
        }
    }
}

/// Acceptance gates: a homography becomes a detection only if it passes all of them. They are
/// what keeps false positives at zero; each rejection says which number failed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GateConfig {
    /// Fewest RANSAC inliers. 9 and not 12: the appearance comparison, not the inlier count,
    /// is what rejects look-alikes, and a dark lid mark under the paper's global equalization
    /// keeps only 8–11 inliers (GS_HE_L 79 % → 91 % over 160 lids; 0 false positives either way
    /// in the 20-trial evaluation).
    pub min_inliers: usize,
    /// Area of the projected reference over the reference's area (detection image), `[min, max]`.
    pub area_ratio: [f64; 2],
    /// Largest relative error of the projected aspect ratio against the reference's,
    /// `|aspect / reference − 1|` (detection image; the top view keeps aspect).
    pub max_aspect_error: f64,
    /// Largest deviation of a projected corner angle from 90°, degrees.
    pub max_skew_deg: f64,
    /// The inliers' bounding box must cover at least this fraction of the reference's width
    /// and of its height (a cluster in one corner is no evidence for the whole mark). Low
    /// (0.2, a half-hidden mark's inliers span little of it) since the appearance check judges
    /// the whole mark.
    pub min_inlier_extent: f64,
    /// Largest relative error of the mark's physical width and height measured at its depth
    /// (corner rays cut with the plane fitted to the depth) against the catalog size.
    pub max_size_error: f64,
    /// Two detections whose centres lie inside each other's polygon: the one with fewer
    /// inliers is rejected.
    pub suppress_overlaps: bool,
    /// Inliers a similarity fit in the top view needs when the homography found too few
    /// (module `detect`); such a weak hit must then agree with its reference over half the
    /// cells, with half the contradicting allowance. At or above `min_inliers`: never.
    pub min_similarity_inliers: usize,
    /// Fewest inliers on features matched to the mark alone, not shared with look-alike marks
    /// that print the same name or digits at the same place (module `detect`).
    pub min_own_inliers: usize,
    /// Appearance verification (module `verify`): cells across and down the mark.
    pub appearance_grid: [u32; 2],
    /// A textured cell agrees when its normalized cross-correlation with the reference is at
    /// least this.
    pub min_cell_ncc: f64,
    /// A hit that fails the appearance comparison is aligned on the pixels and compared again
    /// (then allowed half of `max_contradicting`) when the alignment moves no corner of the
    /// mark more than this, detection-image pixels (0: never). 24 px is about a fifth of a
    /// mark's width in the top view: red-path hits were seen 18–22 px off at a corner.
    pub realign_max_shift_px: f64,
    /// Largest fraction of the cells with evidence that may contradict the reference (cells
    /// hidden behind something nearer than the mark are excused).
    pub max_contradicting: f64,
    /// A cell is hidden when the depth there lies this much in front of the mark's plane, metres.
    pub occluder_margin_m: f64,
}

impl Default for GateConfig {
    fn default() -> Self {
        Self {
            min_inliers: 9,
            min_similarity_inliers: 5,
            min_own_inliers: 3,
            area_ratio: [0.35, 2.5],
            max_aspect_error: 0.25,
            max_skew_deg: 15.0,
            min_inlier_extent: 0.2,
            max_size_error: 0.2,
            suppress_overlaps: true,
            appearance_grid: [6, 4],
            min_cell_ncc: 0.5,
            realign_max_shift_px: 24.0,
            max_contradicting: 0.25,
            occluder_margin_m: 0.01,
        }
    }
}

/// Depth lookup and the mark's plane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DepthConfig {
    /// Half size of the median window of a single depth lookup (the paper's centre point),
    /// colour pixels.
    pub window_radius_px: u32,
    /// Samples across and down the mark for its plane (a grid in mark coordinates).
    pub plane_grid: [u32; 2],
    /// Grid spans this fraction of the mark, centred (keeps off its edges, where depth mixes
    /// with the background).
    pub plane_extent: f64,
    /// RANSAC inlier distance for the plane, metres.
    pub plane_inlier_m: f64,
    /// Fewest depth samples for a plane; below, the answer is `no_depth`.
    pub min_plane_points: usize,
}

impl Default for DepthConfig {
    fn default() -> Self {
        Self {
            window_radius_px: 3,
            plane_grid: [12, 8],
            plane_extent: 0.8,
            plane_inlier_m: 0.004,
            min_plane_points: 12,
        }
    }
}

/// Everything the labware application can be told.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LabwareConfig {
    /// Photometric preprocessing (brightness/contrast, grayscale, equalize, CLAHE, HSV red
    /// segmentation), applied to the detection image and, at teach time, to the references.
    /// No crop steps here: the region of interest is [`LabwareConfig::rectify`] or
    /// [`LabwareConfig::roi_band_px`].
    pub preprocess: PreprocessChain,
    /// Where marks can lie: `config` (the top view of [`LabwareConfig::rectify`]) or `none`
    /// (the colour image; TOML `surface = "none"`).
    pub surface: Surface,
    /// Top view of the bench (default), used when `surface` is `config`. `None` works on the
    /// colour image itself.
    pub rectify: Option<RectifyConfig>,
    /// Without a top view: the paper's Y-band crop `[first_row, rows]` of the colour image
    /// (Fig. 8); `None` uses the whole image.
    pub roi_band_px: Option<[u32; 2]>,
    /// ORB on the detection image.
    pub orb: OrbConfig,
    /// Teaching references.
    pub teach: TeachConfig,
    /// Descriptor matching (scene keypoints against the references; the ratio test runs over
    /// the whole catalog, so features two marks share are dropped).
    pub matching: MatchConfig,
    /// Largest rotation of a mark against its reference, degrees: a scene keypoint is compared
    /// only with reference keypoints of similar orientation (a quarter of the scan at 30°).
    /// The top view shows the marks upright (racks sit in holders; ±2° yaw in the simulator),
    /// and keypoint orientations scatter by ±10–20° on blurred texture. With the top view
    /// (marks at the scale they were taught) only keypoints of the same pyramid level meet as
    /// well. `None` compares all.
    pub max_rotation_deg: Option<f64>,
    /// Homography RANSAC (`inlier_threshold` in detection-image pixels; seeded).
    pub ransac: RansacConfig,
    /// Acceptance gates.
    pub gates: GateConfig,
    /// Instances of one mark searched per frame.
    pub max_instances: usize,
    /// Depth lookup and plane.
    pub depth: DepthConfig,
    /// Distance of the approach pose from the grasp pose, back along the tool z, metres.
    pub approach_offset_m: f64,
}

impl Default for LabwareConfig {
    fn default() -> Self {
        Self {
            preprocess: PreprocessChain::default(),
            surface: Surface::Config,
            rectify: Some(RectifyConfig::default()),
            roi_band_px: None,
            // Many features, little spreading: the marks are the high-contrast texture of the
            // view and must keep their corners (spreading feeds the plain bench instead). 10 000
            // and not 5000: an equalized band turns the floor's grain into the strongest
            // texture, which took the budget from the dark lid marks (GS_HE 41 % → 85 %, every
            // other condition at 100 % for lid and holder marks; +10 ms per frame).
            orb: OrbConfig {
                n_features: 10000,
                scale_factor: 1.25,
                n_levels: 3,
                fast_threshold: 12,
                min_fast_threshold: 0,
                features_per_cell: 50.0,
                harris_k: 0.04,
            },
            teach: TeachConfig::default(),
            matching: MatchConfig { ratio: Some(0.8), cross_check: false, max_distance: 80 },
            max_rotation_deg: Some(30.0),
            ransac: RansacConfig { inlier_threshold: 3.0, max_iterations: 2000, confidence: 0.999, seed: 0 },
            gates: GateConfig::default(),
            max_instances: 2,
            depth: DepthConfig::default(),
            approach_offset_m: 0.10,
        }
    }
}

impl LabwareConfig {
    /// The top view the detection image is, if any: [`LabwareConfig::rectify`] unless the
    /// surface is `none`.
    pub fn top_view(&self) -> Option<&RectifyConfig> {
        match self.surface {
            Surface::Config => self.rectify.as_ref(),
            Surface::None => None,
        }
    }

    /// Checks ranges and the chain; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        check_photometric(&self.preprocess)?;
        if let Some(r) = &self.rectify {
            let ok_range = |a: [f64; 2]| a.iter().all(|v| v.is_finite()) && a[1] > a[0];
            if r.strips.is_empty() {
                return Err("rectify.strips is empty".to_string());
            }
            if let Some(st) = r.strips.iter().find(|st| !st.plane_z_m.is_finite() || !ok_range(st.x_range_m)) {
                return Err(format!(
                    "rectify strip at z {} with x range {:?}: must be finite, near < far",
                    st.plane_z_m, st.x_range_m
                ));
            }
            if !ok_range(r.y_range_m) {
                return Err(format!("rectify.y_range_m {:?} must be finite, right < left", r.y_range_m));
            }
            if !(r.px_per_mm.is_finite() && r.px_per_mm > 0.0) {
                return Err(format!("rectify.px_per_mm {} must be positive", r.px_per_mm));
            }
            let depth: f64 = r.strips.iter().map(|st| st.x_range_m[1] - st.x_range_m[0]).sum();
            let pixels = depth * (r.y_range_m[1] - r.y_range_m[0]) * (r.px_per_mm * 1000.0).powi(2);
            if pixels > 16.0e6 {
                return Err(format!("rectify: the top view would have {pixels:.0} pixels (at most 16 M)"));
            }
        }
        if let Some([_, rows]) = self.roi_band_px
            && rows == 0
        {
            return Err("roi_band_px: the band has no rows".to_string());
        }
        let g = &self.gates;
        if g.min_inliers < 4 {
            return Err(format!("gates.min_inliers {} must be at least 4", g.min_inliers));
        }
        if !(g.area_ratio[0] > 0.0 && g.area_ratio[1] > g.area_ratio[0]) {
            return Err(format!("gates.area_ratio {:?} must be 0 < min < max", g.area_ratio));
        }
        if g.min_similarity_inliers < 4 {
            return Err(format!("gates.min_similarity_inliers {} must be at least 4", g.min_similarity_inliers));
        }
        if !(1..255).contains(&self.max_instances) {
            return Err(format!("max_instances {} must be 1 to 254", self.max_instances));
        }
        if self.depth.window_radius_px > 10 {
            return Err(format!("depth.window_radius_px {} must be at most 10", self.depth.window_radius_px));
        }
        if !(self.depth.plane_extent > 0.0 && self.depth.plane_extent <= 1.0) {
            return Err(format!("depth.plane_extent {} must be in (0, 1]", self.depth.plane_extent));
        }
        Ok(())
    }
}

/// Refuses crop steps in a photometric chain (the region of interest is configured apart, and
/// a reference must not be cropped).
pub(crate) fn check_photometric(chain: &PreprocessChain) -> Result<(), String> {
    for (i, step) in chain.steps.iter().enumerate() {
        if matches!(step, PreprocessStep::Crop(_) | PreprocessStep::CropPolygon { .. }) {
            return Err(format!(
                "preprocess step {i} is a crop; set the region of interest with `rectify` or `roi_band_px`"
            ));
        }
    }
    Ok(())
}

/// The paper's preprocessing conditions as chains (seed 000 §4.1): `N` (none), `Br_Co`
/// (brightness and contrast), `GS_HE` (grayscale + histogram equalization) and `red` (brightness,
/// HSV red segmentation to a binary image, Fig. 16); and ours, `GS_CLAHE` (grayscale + CLAHE).
///
/// The red chain departs from the paper in two measured ways. The paper equalizes before the
/// HSV step "to increase the color saturation"; an equalization of the value channel keeps
/// saturation by construction and, on the simulated frames, hollowed the printed digits (6 of 8
/// marks found on seed 2017's first N_L frame with it, 8 of 8 without). And the print, 1–2 mm
/// strokes blurred with the white lid at ~1.3 px/mm, has saturation 0.15–0.5 (median 0.23)
/// where the white lid stays below 0.05, so the band is S ≥ 0.12 and hue 0–15° ∪ 330–360°
/// (a crisp red needs 0.4: [`HsvSegmentation::red`]).
///
/// [`HsvSegmentation::red`]: sightline_vision::preprocess::HsvSegmentation::red
pub fn paper_chain(name: &str) -> Option<PreprocessChain> {
    use sightline_vision::preprocess::{ClaheConfig, HsvSegmentation, HueBand};
    let steps = match name {
        "N" | "none" => vec![],
        "Br_Co" => vec![PreprocessStep::BrightnessContrast { alpha: 1.25, beta: -15.0 }],
        "GS_HE" => vec![PreprocessStep::Grayscale, PreprocessStep::Equalize],
        // Not in the paper: equalization per tile, so a dark mark keeps its contrast in a band
        // that bright lids and a lamp's glare dominate (global equalization squashes it).
        "GS_CLAHE" => vec![
            PreprocessStep::Grayscale,
            PreprocessStep::Clahe(ClaheConfig { tiles_x: 4, tiles_y: 1, clip_limit: 2.0 }),
        ],
        "red" | "HSV" => vec![
            PreprocessStep::BrightnessContrast { alpha: 1.1, beta: 0.0 },
            PreprocessStep::HsvSegment(HsvSegmentation {
                hue_bands: vec![HueBand { min_deg: 0.0, max_deg: 15.0 }, HueBand { min_deg: 330.0, max_deg: 360.0 }],
                min_saturation: 0.12,
                min_value: 0.2,
            }),
        ],
        _ => return None,
    };
    Some(PreprocessChain { steps })
}
