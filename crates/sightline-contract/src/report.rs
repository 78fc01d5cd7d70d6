//! The answer of an application for one frame: per target its id, class, verdict with the
//! reason, score, image polygon, pose in the robot base frame and per-stage timings.

use serde::{Deserialize, Serialize};
use sightline_geometry::RigidTransform;
use std::collections::BTreeMap;

/// Which targets a request asks for.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetQuery {
    /// Every target the application knows.
    All,
    /// Every target of one kind (`labware`, `holder`, `part`…).
    Kind(String),
    /// One target.
    One {
        /// Kind, as [`TargetQuery::Kind`].
        kind: String,
        /// Id within the kind.
        id: u32,
    },
}

impl TargetQuery {
    /// Parses `all`, `KIND` or `KIND:ID` (as on the command line).
    pub fn parse(text: &str) -> Result<Self, String> {
        let text = text.trim();
        if text.eq_ignore_ascii_case("all") {
            return Ok(Self::All);
        }
        match text.split_once(':') {
            None if !text.is_empty() => Ok(Self::Kind(text.to_ascii_lowercase())),
            Some((kind, id)) if !kind.is_empty() => id
                .parse::<u32>()
                .map(|id| Self::One { kind: kind.to_ascii_lowercase(), id })
                .map_err(|_| format!("target {text:?}: id {id:?} is not a whole number")),
            _ => Err(format!("target {text:?}: expected all, KIND or KIND:ID")),
        }
    }
}

/// One target's answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetReport {
    /// Id within its kind.
    pub id: u32,
    /// Kind (`labware`, `holder`, `part`…).
    pub kind: String,
    /// Application-specific state: `found`, `no_depth`, `not_found`, `aligned`, `tilted`,
    /// `fallen`, `absent`, `not_visible`…
    pub state: String,
    /// True when the robot may act on `pose` (grasp, place, pick).
    pub actionable: bool,
    /// Why this state, with the numbers behind it.
    pub reason: String,
    /// Detection score in 0..1 (1 = certain).
    pub score: f64,
    /// Outline in the color image, pixels.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub polygon_px: Vec<[f64; 2]>,
    /// Centre in the color image, pixels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub centre_px: Option<[f64; 2]>,
    /// `base_from_target`: where the tool should go, in the robot base frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<RigidTransform>,
    /// Alternative pose (an approach pose for a tilted part, the paper's centroid estimate…).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub approach_pose: Option<RigidTransform>,
    /// Named numbers behind the verdict (inliers, tilt_deg, rms_mm…).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub details: BTreeMap<String, f64>,
}

/// An application's answer for one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Application name.
    pub task: String,
    /// Frame index it was computed on.
    pub frame_index: usize,
    /// Per target answers, in the application's order.
    pub targets: Vec<TargetReport>,
    /// Milliseconds per stage, in pipeline order (`preprocess`, `detect`, `localize`…), plus
    /// `total`.
    pub timings_ms: Vec<(String, f64)>,
}

impl Report {
    /// The answer for one target, if the report has it.
    pub fn target(&self, kind: &str, id: u32) -> Option<&TargetReport> {
        self.targets.iter().find(|t| t.kind == kind && t.id == id)
    }
}
