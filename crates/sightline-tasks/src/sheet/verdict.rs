//! The verdict on one part (seed 003 §3.3): its state (`aligned`, `tilted`, `fallen`, `absent`,
//! `fallen_or_absent`, `not_visible`) and the numbers behind it, with the tool frame of Eq. 4–5.

use super::layout::Part;
use serde::{Deserialize, Serialize};
use sightline_geometry::RigidTransform;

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
    /// Points of the whole-part refit (step 3 of [`super::analyzer`]), 0 when not used.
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
    pub(super) fn empty(part: &Part, radius_m: f64) -> Self {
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
