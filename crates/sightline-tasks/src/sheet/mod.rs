//! Laser-cut part alignment and adaptive picking (seed 003).
//!
//! Pipeline, per the paper:
//! 1. **Input** — Kinect v1 depth (raw 11-bit decoded by Eq. 1 in the scene reader, or metres),
//!    the depth camera's `base_from_camera` (Kabsch calibration, Eq. 3) and the part [`Layout`]
//!    from the cutting job (CSV, JSON or DXF; [`layout`]).
//! 2. **Pre-processing** ([`preprocess`]) — temporal median of `frames` (3) consecutive frames
//!    where every frame is valid (Fig. 4), then the world-frame ROI crop (§3.2).
//! 3. **Per part** ([`analysis`]) — the part's footprint from the layout mapped into the depth
//!    map at its known position, RANSAC + SVD plane, tilt against the sheet normal; for an empty
//!    cut-out the search of the floor below it for the part that fell ([`landing`]);
//!    `aligned` / `tilted` / `fallen` / `absent` / `fallen_or_absent` / `not_visible` with the
//!    numbers behind it (§3.3). A sheet with an empty cut-out or a tilt near the aligned line is
//!    looked at a second time on the mean of `second_look_frames` (30) frames
//!    ([`SheetReport::wants_second_look`]).
//! 4. **Tool frame** — Eq. 4–5 at the part centre, and an approach pose along the normal.
//! 5. **Outputs** — [`SheetReport`] (text table, JSON, the common [`Report`]), the Fig. 6b
//!    picture ([`annotate_depth`]), the [`SheetLocator`] for transports, and the Table 1
//!    evaluation ([`eval`]) on frames from a caller-supplied generator ([`SheetScenes`], in
//!    practice sightline-sim's `sheet` cell).

pub mod analysis;
pub mod eval;
pub mod landing;
pub mod layout;
pub mod preprocess;
pub mod simulated;

pub use analysis::{
    FrameMean, PartResult, PartState, SheetAnalyzer, SheetConfig, empty_cloud, kinect_v1_sigma_m, kinect_v1_threshold_m,
};
pub use eval::{
    ConfusionMatrix, SheetEvalConfig, SheetEvaluation, SheetScenario, SheetScenes, SheetShot, TableRow,
    confusion_scenarios, evaluate_sheet, format_evaluation, table1_scenario,
};
pub use layout::{Layout, Part, PartShape};
pub use preprocess::{Roi, cloud_depth, crop_to_roi, crop_to_roi_into, temporal_mean, temporal_median};

use crate::annotate;
use crate::{Locator, Report, TargetQuery, TargetReport, TaskError};
use image::RgbImage;
use serde::Serialize;
use sightline_geometry::{DepthImage, PinholeCamera, PoseFormat, RigidTransform};
use sightline_scene::Frame;
use std::collections::BTreeMap;
use std::time::Instant;

/// The answer of the sheet application for a group of consecutive frames.
#[derive(Debug, Clone, Serialize)]
pub struct SheetReport {
    /// Index of the last frame used.
    pub frame_index: usize,
    /// Frames in the temporal median.
    pub frames_used: usize,
    /// Frames in the temporal mean (more than the median's on a second look).
    pub mean_frames: usize,
    /// True when a verdict wants a second look ([`SheetConfig::wants_second_look`]): call again
    /// with `second_look_frames` consecutive frames (a median of the latest `frames`, a finer
    /// mean).
    pub wants_second_look: bool,
    /// Per part, in layout order.
    pub parts: Vec<PartResult>,
    /// Milliseconds per stage (`median`, `roi`, `parts`, `total`).
    pub timings_ms: Vec<(String, f64)>,
    /// The median-filtered, ROI-cropped depth the parts were measured on.
    #[serde(skip)]
    pub depth: DepthImage,
    /// The depth camera.
    pub camera: PinholeCamera,
}

impl SheetReport {
    /// Milliseconds of one stage of `timings_ms` (0 when absent).
    pub fn timing_ms(&self, stage: &str) -> f64 {
        self.timings_ms.iter().find(|(name, _)| name == stage).map_or(0.0, |(_, ms)| *ms)
    }

    /// The result for one part.
    pub fn part(&self, id: u32) -> Option<&PartResult> {
        self.parts.iter().find(|p| p.id == id)
    }

    /// Counts per state.
    pub fn counts(&self) -> BTreeMap<PartState, usize> {
        let mut counts = BTreeMap::new();
        for p in &self.parts {
            *counts.entry(p.state).or_insert(0) += 1;
        }
        counts
    }

    /// The common report (kind `part`): pose, approach pose and the numbers as details.
    pub fn to_report(&self) -> Report {
        let targets = self.parts.iter().map(part_target).collect();
        Report {
            task: "sheet".to_string(),
            frame_index: self.frame_index,
            targets,
            timings_ms: self.timings_ms.clone(),
        }
    }

    /// The per-part table as text: id, state, tilt, direction, pose (mm, quaternion w x y z).
    pub fn to_table(&self) -> String {
        let mut out = format!(
            "{:>4}  {:<16}  {:>7}  {:>7}  {:>8} {:>8} {:>8}  {:>7} {:>7} {:>7} {:>7}  reason\n",
            "id", "state", "tilt°", "dir°", "x mm", "y mm", "z mm", "qw", "qx", "qy", "qz"
        );
        for p in &self.parts {
            let opt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1}"));
            let pose = match &p.pose {
                Some(pose) => {
                    let v = PoseFormat::Abb.encode(pose).values;
                    format!(
                        "{:>8.1} {:>8.1} {:>8.1}  {:>7.4} {:>7.4} {:>7.4} {:>7.4}",
                        v[0], v[1], v[2], v[3], v[4], v[5], v[6]
                    )
                }
                None => format!("{:>8} {:>8} {:>8}  {:>7} {:>7} {:>7} {:>7}", "-", "-", "-", "-", "-", "-", "-"),
            };
            out.push_str(&format!(
                "{:>4}  {:<16}  {:>7}  {:>7}  {pose}  {}\n",
                p.id,
                p.state.name(),
                opt(p.tilt_deg),
                opt(p.tilt_direction_deg),
                p.reason
            ));
        }
        out
    }
}

fn part_target(p: &PartResult) -> TargetReport {
    let mut details = BTreeMap::new();
    let mut put = |k: &str, v: Option<f64>| {
        if let Some(v) = v {
            details.insert(k.to_string(), v);
        }
    };
    put("tilt_deg", p.tilt_deg);
    put("tilt_direction_deg", p.tilt_direction_deg);
    put("tilt_svd_deg", p.tilt_svd_deg);
    put("height_mm", p.height_m.map(|h| 1000.0 * h));
    put("rms_mm", p.rms_mm);
    put("radius_mm", Some(1000.0 * p.radius_m));
    put("circle_pixels", Some(p.circle_pixels as f64));
    put("valid_points", Some(p.valid_points as f64));
    put("inliers", Some(p.inliers as f64));
    put("surface_points", Some(p.surface_points as f64));
    put("floor_points", Some(p.floor_points as f64));
    put("floor_height_mm", p.floor_height_mm);
    put("landing_seen", p.landing_seen);
    let score = if p.circle_pixels > 0 { (p.inliers as f64 / p.circle_pixels as f64).min(1.0) } else { 0.0 };
    TargetReport {
        id: p.id,
        kind: "part".to_string(),
        state: p.state.name().to_string(),
        actionable: p.pickable,
        reason: p.reason.clone(),
        score,
        polygon_px: Vec::new(),
        centre_px: p.centre_px,
        pose: p.pose,
        approach_pose: p.approach_pose,
        details,
    }
}

fn depth_camera(frame: &Frame) -> Result<PinholeCamera, TaskError> {
    frame.rig.depth.ok_or_else(|| TaskError::BadFrame { index: frame.index, what: "no depth camera in the rig".into() })
}

fn check_frame<'a>(frame: &'a Frame, camera: &PinholeCamera) -> Result<&'a DepthImage, TaskError> {
    let depth = frame
        .depth
        .as_ref()
        .ok_or_else(|| TaskError::BadFrame { index: frame.index, what: "no depth image".into() })?;
    if depth.width() != camera.width || depth.height() != camera.height {
        return Err(TaskError::BadFrame {
            index: frame.index,
            what: format!(
                "depth image is {}x{} but the depth camera is {}x{}",
                depth.width(),
                depth.height(),
                camera.width,
                camera.height
            ),
        });
    }
    Ok(depth)
}

/// Runs the whole pipeline on consecutive frames of one static sheet: median of the last
/// `config.frames` frames (all given frames when fewer), temporal mean of the last
/// `config.second_look_frames` (at least the median's), ROI crop, per-part analysis. Every frame
/// must come from the same depth camera and pose as the last one. Given just the median's
/// frames, the report says when a verdict wants a second look
/// ([`SheetReport::wants_second_look`]; [`analyze_with_second_look`] takes it).
pub fn analyze_sheet(frames: &[Frame], layout: &Layout, config: &SheetConfig) -> Result<SheetReport, TaskError> {
    let Some(last) = frames.last() else {
        return Err(TaskError::BadInput { source_name: "sheet".into(), message: "no frames".into() });
    };
    let camera = depth_camera(last)?;
    let analyzer = SheetAnalyzer::new(&camera, last.base_from_depth_camera(), layout, config)?;
    analyze_with(&analyzer, frames)
}

/// [`analyze_with`] on `frames`, and when that report wants a second look, once more after
/// appending the frames that follow: `more(count)` gives up to `count` of them (the camera's
/// next frames, the scene's, the simulator's), enough for `second_look_frames` in all. The
/// looks' reports in order (one or two): the last holds the verdicts, and still wants a second
/// look when `more` gave too few frames.
pub fn analyze_with_second_look(
    analyzer: &SheetAnalyzer,
    frames: &mut Vec<Frame>,
    mut more: impl FnMut(usize) -> Result<Vec<Frame>, TaskError>,
) -> Result<Vec<SheetReport>, TaskError> {
    let first = analyze_with(analyzer, frames)?;
    let wanted = analyzer.config().second_look_frames.saturating_sub(frames.len());
    if !first.wants_second_look || wanted == 0 {
        return Ok(vec![first]);
    }
    let extra = more(wanted)?;
    if extra.is_empty() {
        return Ok(vec![first]);
    }
    frames.extend(extra);
    let second = analyze_with(analyzer, frames)?;
    Ok(vec![first, second])
}

/// As [`analyze_sheet`] with a prepared analyzer (repeated calls on one cell).
pub fn analyze_with(analyzer: &SheetAnalyzer, frames: &[Frame]) -> Result<SheetReport, TaskError> {
    let start = Instant::now();
    let Some(last) = frames.last() else {
        return Err(TaskError::BadInput { source_name: "sheet".into(), message: "no frames".into() });
    };
    let camera = *analyzer.camera();
    let config = analyzer.config();
    let n = config.frames.min(frames.len());
    let n_mean = config.second_look_frames.max(n).min(frames.len());
    let mut depths = Vec::with_capacity(n_mean);
    for f in &frames[frames.len() - n_mean..] {
        depths.push(check_frame(f, &camera)?);
    }
    let median = temporal_median(&depths[n_mean - n..])?;
    let mean = (n_mean > 1).then(|| temporal_mean(&depths)).transpose()?;
    let t_median = start.elapsed().as_secs_f64() * 1000.0;
    let mut cloud = analysis::empty_cloud();
    analyzer.crop(&median, &mut cloud)?;
    let t_roi = start.elapsed().as_secs_f64() * 1000.0;
    let parts = analyzer.analyze_cloud(&cloud, mean.as_ref().map(|depth| FrameMean { depth, frames: n_mean }))?;
    let wants_second_look = config.wants_second_look(&parts, n_mean);
    let t_parts = start.elapsed().as_secs_f64() * 1000.0;
    let cropped = cloud_depth(&cloud)?;
    Ok(SheetReport {
        frame_index: last.index,
        frames_used: n,
        mean_frames: n_mean,
        wants_second_look,
        parts,
        timings_ms: vec![
            ("median".into(), t_median),
            ("roi".into(), t_roi - t_median),
            ("parts".into(), t_parts - t_roi),
            ("total".into(), t_parts),
        ],
        depth: cropped,
        camera,
    })
}

/// Fig. 6b: the depth in grey (darker = farther, black = no reading or outside the ROI) with
/// each part's circle green (aligned), orange (tilted) or red (fallen / absent), grey-blue when
/// not visible, and its id; tilted parts get a tick towards their downhill direction.
pub fn annotate_depth(report: &SheetReport, base_from_camera: &RigidTransform) -> RgbImage {
    let valid = report.depth.sorted_valid();
    let (near, far) = match (valid.first(), valid.last()) {
        (Some(&a), Some(&b)) => (a as f64, b as f64),
        _ => (0.5, 4.0),
    };
    let mut image = annotate::depth_to_grey(&report.depth, near, far);
    let scale = if image.width() >= 1000 { 2 } else { 1 };
    let camera_from_base = base_from_camera.inverse();
    for p in &report.parts {
        let Some(c) = p.centre_px else { continue };
        let color = match p.state {
            PartState::Aligned => annotate::GREEN,
            PartState::Tilted => annotate::ORANGE,
            PartState::Fallen | PartState::Absent | PartState::FallenOrAbsent => annotate::RED,
            PartState::NotVisible => annotate::BLUE,
        };
        let r = p.radius_px.unwrap_or(5.0).max(3.0);
        annotate::draw_circle(&mut image, c, r, 2.0 * scale as f64, color);
        if let (PartState::Tilted, Some(n)) = (p.state, p.normal)
            && let Some(pose) = &p.pose
        {
            let horizontal = nalgebra::Vector3::new(n[0], n[1], 0.0);
            if let Some(dir) = horizontal.try_normalize(1e-9) {
                let tip = pose.translation() + p.radius_m * dir;
                if let Some(tip_px) = report.camera.project(&camera_from_base.transform_point(&tip.into())) {
                    annotate::draw_thick_line(&mut image, c, [tip_px.x, tip_px.y], 2.0, color);
                }
            }
        }
        let label = p.id.to_string();
        annotate::draw_text(&mut image, (c[0] - r) as i64, (c[1] - r) as i64 - 9 * scale as i64, &label, scale, color);
    }
    image
}

/// The sheet application behind the [`Locator`] trait: kind `part`, ids from the layout. Each
/// call analyses one frame (a median of one; use [`analyze_sheet`] for the temporal median).
#[derive(Debug, Clone)]
pub struct SheetLocator {
    layout: Layout,
    config: SheetConfig,
}

impl SheetLocator {
    /// A locator for a layout.
    pub fn new(layout: Layout, config: SheetConfig) -> Result<Self, TaskError> {
        layout.validate()?;
        config.validate()?;
        Ok(Self { layout, config })
    }

    /// The layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }
}

impl Locator for SheetLocator {
    fn name(&self) -> &str {
        "sheet"
    }

    fn locate(&self, frame: &Frame, query: &TargetQuery) -> Result<Report, TaskError> {
        let ids = self.layout.parts.iter().map(|p| p.id.to_string()).collect::<Vec<_>>().join(",");
        let wanted: Option<u32> = match query {
            TargetQuery::All => None,
            TargetQuery::Kind(kind) if kind == "part" => None,
            TargetQuery::One { kind, id } if kind == "part" => {
                if self.layout.part(*id).is_none() {
                    return Err(TaskError::UnknownId { kind: kind.clone(), id: *id, known: ids });
                }
                Some(*id)
            }
            TargetQuery::Kind(kind) | TargetQuery::One { kind, .. } => {
                return Err(TaskError::UnknownKind { kind: kind.clone(), known: "part".into() });
            }
        };
        let mut report = analyze_sheet(std::slice::from_ref(frame), &self.layout, &self.config)?.to_report();
        if let Some(id) = wanted {
            report.targets.retain(|t| t.id == id);
        }
        Ok(report)
    }
}
