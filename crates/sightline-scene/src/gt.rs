use serde::{Deserialize, Serialize};
use sightline_geometry::RigidTransform;
use std::collections::BTreeMap;

/// Ground truth for one object in one frame (an entry of `scene_gt.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GtObject {
    /// Object id (a mark id, a part id…), unique within its class.
    pub obj_id: u32,
    /// Object class: `labware_mark`, `holder_mark`, `part`, `door_handle`, `shaver`…
    pub class: String,
    /// The object's pose in the robot base frame.
    pub base_from_object: RigidTransform,
    /// Corners in the color image, pixels (marks: the 4 corners, clockwise from top-left of
    /// the printed mark).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub corners_px: Vec<[f64; 2]>,
    /// Named 3D points in the base frame, metres (`mark_centre`, `keyhole`, `part_centre`…).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub points_of_interest: BTreeMap<String, [f64; 3]>,
    /// Named points in the color image, pixels.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub pixels_of_interest: BTreeMap<String, [f64; 2]>,
    /// State (`aligned`, `tilted`, `fallen`, `absent`, a stable pose name…).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state: Option<String>,
    /// Tilt against the reference surface, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tilt_deg: Option<f64>,
    /// Anything else the generator knows (position name, lighting, occluded fraction…).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub attributes: BTreeMap<String, serde_json::Value>,
}

impl GtObject {
    /// A ground-truth entry with only the required fields.
    pub fn new(obj_id: u32, class: impl Into<String>, base_from_object: RigidTransform) -> Self {
        Self {
            obj_id,
            class: class.into(),
            base_from_object,
            corners_px: Vec::new(),
            points_of_interest: BTreeMap::new(),
            pixels_of_interest: BTreeMap::new(),
            state: None,
            tilt_deg: None,
            attributes: BTreeMap::new(),
        }
    }
}
