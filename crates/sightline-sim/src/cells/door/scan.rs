//! Scan mode (`scan=true`): one door seen as the paper's robot sees it (seed 001 §III). First the
//! "door scan" behaviour (Fig. 2): the head target starts at the door's top (`scan_top_m`, the
//! paper's "e.g. on the height of 2 meters") and is lowered in equal steps no larger than
//! `scan_step_m` down to `scan_bottom_m`, one head frame (Kinect color + depth) per height. Then
//! the "door parts examination" (Fig. 3, the close view of Fig. 7): one arm-camera frame per
//! part — the handle, each lock cover (at its keyhole), the doorplate, the light switch, in that
//! order — its optical axis along the door normal through the part at `arm_distance_m` (turned
//! by `arm_yaw_deg` / `arm_pitch_deg` when those are set).
//!
//! Every frame carries its `base_from_camera` and the whole door's ground truth, each object
//! labelled with `scan_index`, `view` (`head` or `arm`) and `head_target_height_m` (head frames)
//! or `arm_target` (`class obj_id` of the part looked at, arm frames); the part looked at also
//! gets `arm_targeted: true`. `camera` and `arm_target` are not used in scan mode.

use super::{Door, DoorConfig, GtItem, View};

/// Arm targets in scan order: ground-truth class and the named point looked at.
const ARM_TARGETS: [(&str, &str); 4] =
    [("door_handle", "centre"), ("lock", "keyhole"), ("doorplate", "centre"), ("light_switch", "centre")];

/// One frame of a scan: its camera and what its ground truth says about it.
#[derive(Debug, Clone)]
pub(super) struct ScanFrame {
    pub view: View,
    pub index: usize,
    /// The arm view's part: class and id.
    pub target: Option<(String, u32)>,
}

impl DoorConfig {
    /// Head target heights of the scan, top first: `scan_top_m` to `scan_bottom_m` in the fewest
    /// equal steps no larger than `scan_step_m`.
    pub(crate) fn scan_heights(&self) -> Vec<f64> {
        let span = self.scan_top_m - self.scan_bottom_m;
        let steps = (span / self.scan_step_m - 1e-9).ceil().max(0.0) as usize;
        if steps == 0 {
            return vec![self.scan_top_m];
        }
        (0..=steps).map(|k| self.scan_top_m - span * k as f64 / steps as f64).collect()
    }

    /// Frames in the scan of a door with these knobs (the head scans and one arm view per part).
    pub(crate) fn scan_frames(&self) -> usize {
        let has = |p: &str| self.parts.iter().any(|q| q == p);
        let locks = if has("lock") { self.lock_designs().len() } else { 0 };
        let parts = ["handle", "doorplate", "light_switch"].into_iter().filter(|p| has(p)).count();
        self.scan_heights().len() + locks + parts
    }

    /// Every frame of the scan of `door`, in order.
    pub(super) fn scan_views(&self, door: &Door) -> Vec<ScanFrame> {
        let mut frames: Vec<ScanFrame> = self
            .scan_heights()
            .into_iter()
            .map(|h| ScanFrame { view: View::Head { target_height_m: h }, index: 0, target: None })
            .collect();
        for (class, point) in ARM_TARGETS {
            for item in door.items.iter().filter(|i| i.gt.class == class) {
                if let Some(target) = item.points.get(point) {
                    frames.push(ScanFrame {
                        view: View::Arm { target: *target },
                        index: 0,
                        target: Some((class.to_string(), item.gt.obj_id)),
                    });
                }
            }
        }
        for (k, frame) in frames.iter_mut().enumerate() {
            frame.index = k;
        }
        frames
    }
}

/// Writes the scan labels of `frame` into every ground-truth object.
pub(super) fn label(items: &mut [GtItem], frame: &ScanFrame) {
    for item in items {
        let a = &mut item.gt.attributes;
        a.insert("scan_index".into(), serde_json::json!(frame.index));
        match (&frame.view, &frame.target) {
            (View::Head { target_height_m }, _) => {
                a.insert("view".into(), serde_json::json!("head"));
                a.insert("head_target_height_m".into(), serde_json::json!(target_height_m));
            }
            (_, target) => {
                a.insert("view".into(), serde_json::json!("arm"));
                if let Some((class, id)) = target {
                    a.insert("arm_target".into(), serde_json::json!(format!("{class} {id}")));
                    if item.gt.class == *class && item.gt.obj_id == *id {
                        a.insert("arm_targeted".into(), serde_json::json!(true));
                    }
                }
            }
        }
    }
}
