//! Laser-cut part alignment and adaptive picking (seed 003).
//!
//! Pipeline, per the paper:
//! 1. **Input** — depth in metres (seed 003's Kinect v1 raw 11-bit decoded by Eq. 1 in the scene
//!    reader), the depth camera's `base_from_camera` (Kabsch calibration, Eq. 3), its noise model
//!    ([`SheetConfig::depth_noise`], the Kinect v1 by default) and the part [`Layout`] from the
//!    cutting job (CSV, JSON or DXF; [`layout`]).
//! 2. **Pre-processing** ([`preprocess`]) — temporal median of `frames` (3) consecutive frames
//!    where every frame is valid (Fig. 4), then the world-frame ROI crop (§3.2).
//! 3. **Per part** ([`analyzer`]) — the part's footprint from the layout mapped into the depth
//!    map at its known position, RANSAC + SVD plane, tilt against the sheet normal; for an empty
//!    cut-out the search of the floor below it for the part that fell ([`landing`]);
//!    `aligned` / `tilted` / `fallen` / `absent` / `fallen_or_absent` / `not_visible` with the
//!    numbers behind it (§3.3). A sheet with an empty cut-out or a tilt near the aligned line is
//!    looked at a second time on the mean of `second_look_frames` (30) frames
//!    ([`SheetReport::wants_second_look`]).
//! 4. **Tool frame** — Eq. 4–5 at the part centre, and an approach pose along the normal.
//! 5. **Outputs** — [`SheetReport`] (text table, JSON, the common [`Report`]), the Fig. 6b
//!    picture ([`annotate_depth`]) and the [`SheetLocator`] for transports (Table 1 and the
//!    confusion matrix are sightline-eval's `sheet`).

pub mod analyzer;
pub mod config;
pub mod footprint;
pub mod holes;
pub mod landing;
pub mod layout;
pub mod plane;
pub mod preprocess;
mod raster;
pub mod verdict;

pub use analyzer::{SheetAnalyzer, empty_cloud};
pub use config::{MIN_NOISE_BAND_M, SheetConfig};
pub use layout::{Layout, Part, PartShape};
pub use plane::FrameMean;
pub use preprocess::{Roi, cloud_depth, crop_to_roi, crop_to_roi_into, temporal_mean, temporal_median};
pub use verdict::{PartResult, PartState};

use crate::annotate;
use crate::{CellState, FrameWindow, Locator, Report, Roles, TargetQuery, TargetReport, TaskError, WindowSpec};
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
    /// What the report checked beyond the parts: the layout against the open cut-outs
    /// ([`holes::check_layout`]).
    pub notes: Vec<String>,
    /// Milliseconds per stage (`median`, `roi` with the layout check, `parts`, `total`).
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

/// Runs the whole pipeline on consecutive frames of one static sheet: median of the newest
/// `config.frames` frames (all of them when fewer), temporal mean of the newest
/// `config.second_look_frames` (at least the median's), ROI crop, per-part analysis. Every frame
/// must come from the same depth camera and pose as the newest. The report says when a verdict
/// wants a second look ([`SheetReport::wants_second_look`]; [`analyze_window`] and
/// [`analyze_with_second_look`] take it).
pub fn analyze_sheet(
    window: &FrameWindow<'_>,
    layout: &Layout,
    config: &SheetConfig,
) -> Result<SheetReport, TaskError> {
    let newest = window.newest();
    let analyzer = SheetAnalyzer::new(&depth_camera(newest)?, newest.base_from_depth_camera(), layout, config)?;
    analyze_with(&analyzer, window)
}

/// How many frames a second look still needs after `first`, a report on `have` frames: none
/// when `first` wants no second look.
fn second_look_needs(analyzer: &SheetAnalyzer, first: &SheetReport, have: usize) -> usize {
    if first.wants_second_look { analyzer.config().second_look_frames.saturating_sub(have) } else { 0 }
}

/// The looks a window of the latest frames allows: [`analyze_with`] on the newest
/// `config.frames`, and when that report wants a second look and the window holds more frames,
/// once more on the newest `second_look_frames` (the service keeps that many). The report that
/// holds the verdicts: the second look's when there was one.
pub fn analyze_window(analyzer: &SheetAnalyzer, window: &FrameWindow<'_>) -> Result<SheetReport, TaskError> {
    let first_frames = analyzer.config().frames.min(window.count());
    let first = analyze_with(analyzer, &window.latest(first_frames))?;
    if second_look_needs(analyzer, &first, first_frames) == 0 || window.count() <= first_frames {
        return Ok(first);
    }
    analyze_with(analyzer, &window.latest(analyzer.config().second_look_frames))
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
    let first = analyze_with(analyzer, &FrameWindow::from_slice(frames)?)?;
    let wanted = second_look_needs(analyzer, &first, frames.len());
    if wanted == 0 {
        return Ok(vec![first]);
    }
    let extra = more(wanted)?;
    if extra.is_empty() {
        return Ok(vec![first]);
    }
    frames.extend(extra);
    let second = analyze_with(analyzer, &FrameWindow::from_slice(frames)?)?;
    Ok(vec![first, second])
}

/// As [`analyze_sheet`] with a prepared analyzer (repeated calls on one cell).
pub fn analyze_with(analyzer: &SheetAnalyzer, window: &FrameWindow<'_>) -> Result<SheetReport, TaskError> {
    let start = Instant::now();
    let frames = window.frames();
    let last = window.newest();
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
    let mut cloud = empty_cloud();
    analyzer.crop(&median, &mut cloud)?;
    let notes = vec![holes::check_layout(analyzer, &cloud)?];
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
        notes,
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
    let mut image = grey_depth(&report.depth);
    let scale = label_scale(&image);
    let camera_from_base = base_from_camera.inverse();
    for p in &report.parts {
        let Some(c) = p.centre_px else { continue };
        let color = state_colour(p.state);
        let r = p.radius_px.unwrap_or(5.0);
        draw_part(&mut image, p.id, c, r, color, scale);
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
    }
    image
}

/// The service dashboard's picture of a sheet [`Report`] on its newest frame: that frame's
/// depth in grey with each part's circle (its measuring circle's area) and id in the colours of
/// [`annotate_depth`].
pub fn annotate_report(frame: &Frame, report: &Report) -> RgbImage {
    let mut image = match &frame.depth {
        Some(depth) => grey_depth(depth),
        None => frame.color.clone(),
    };
    let scale = label_scale(&image);
    for target in &report.targets {
        let Some(c) = target.centre_px else { continue };
        let state = PartState::parse(&target.state).unwrap_or(PartState::NotVisible);
        let r = target.details.get("circle_pixels").map_or(5.0, |n| (n / std::f64::consts::PI).sqrt());
        draw_part(&mut image, target.id, c, r, state_colour(state), scale);
    }
    image
}

/// Depth in grey between the nearest and farthest reading (darker = farther).
fn grey_depth(depth: &DepthImage) -> RgbImage {
    let valid = depth.sorted_valid();
    let (near, far) = match (valid.first(), valid.last()) {
        (Some(&a), Some(&b)) => (a as f64, b as f64),
        _ => (0.5, 4.0),
    };
    annotate::depth_to_grey(depth, near, far)
}

fn label_scale(image: &RgbImage) -> u32 {
    if image.width() >= 1000 { 2 } else { 1 }
}

fn state_colour(state: PartState) -> image::Rgb<u8> {
    match state {
        PartState::Aligned => annotate::GREEN,
        PartState::Tilted => annotate::ORANGE,
        PartState::Fallen | PartState::Absent | PartState::FallenOrAbsent => annotate::RED,
        PartState::NotVisible => annotate::BLUE,
    }
}

/// A part's circle and its id above it.
fn draw_part(image: &mut RgbImage, id: u32, centre: [f64; 2], radius_px: f64, color: image::Rgb<u8>, scale: u32) {
    let r = radius_px.max(3.0);
    annotate::draw_circle(image, centre, r, 2.0 * scale as f64, color);
    let label = id.to_string();
    annotate::draw_text(image, (centre[0] - r) as i64, (centre[1] - r) as i64 - 9 * scale as i64, &label, scale, color);
}

/// The sheet application behind the [`Locator`] trait: kind `part` (`GRASP <id>` picks one),
/// ids from the layout. It reads the newest `frames` frames and, when a verdict wants a second
/// look, up to `second_look_frames` ([`analyze_window`]). Its cell state is the analyzer for the
/// depth camera and pose of the latest frames, rebuilt when either changes.
#[derive(Debug, Clone)]
pub struct SheetLocator {
    layout: Layout,
    config: SheetConfig,
}

/// The sheet's per-cell state: the analyzer prepared for one depth camera and pose.
#[derive(Debug, Default)]
struct SheetCell {
    prepared: Option<(PinholeCamera, RigidTransform, SheetAnalyzer)>,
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

    /// The part id `query` asks for (`None`: every part), or the error naming what it asks.
    fn wanted(&self, query: &TargetQuery) -> Result<Option<u32>, TaskError> {
        match query {
            TargetQuery::All => Ok(None),
            TargetQuery::Kind(kind) if kind == "part" => Ok(None),
            TargetQuery::One { kind, id } if kind == "part" => match self.layout.part(*id) {
                Some(_) => Ok(Some(*id)),
                None => {
                    let known = self.layout.parts.iter().map(|p| p.id.to_string()).collect::<Vec<_>>().join(",");
                    Err(TaskError::UnknownId { kind: kind.clone(), id: *id, known })
                }
            },
            TargetQuery::Kind(kind) | TargetQuery::One { kind, .. } => {
                Err(TaskError::UnknownKind { kind: kind.clone(), known: "part".into() })
            }
        }
    }
}

impl Locator for SheetLocator {
    fn name(&self) -> &str {
        "sheet"
    }

    fn roles(&self) -> Roles {
        Roles::new(Some("part"), None)
    }

    fn window(&self) -> WindowSpec {
        WindowSpec::new(self.config.frames, self.config.second_look_frames)
    }

    fn new_state(&self) -> CellState {
        CellState::new(SheetCell::default())
    }

    fn locate(
        &self,
        window: &FrameWindow<'_>,
        state: &mut CellState,
        query: &TargetQuery,
    ) -> Result<Report, TaskError> {
        let wanted = self.wanted(query)?;
        let newest = window.newest();
        let camera = depth_camera(newest)?;
        let pose = newest.base_from_depth_camera();
        let cell = state.get_mut::<SheetCell>(self.name())?;
        let analyzer = match &mut cell.prepared {
            Some((c, p, analyzer)) if *c == camera && *p == pose => analyzer,
            prepared => {
                &prepared.insert((camera, pose, SheetAnalyzer::new(&camera, pose, &self.layout, &self.config)?)).2
            }
        };
        let mut report = analyze_window(analyzer, window)?.to_report();
        if let Some(id) = wanted {
            report.targets.retain(|t| t.id == id);
        }
        Ok(report)
    }
}
