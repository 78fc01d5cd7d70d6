//! Labware and holder marks on a workstation, seen by a Kinect V2 on a mobile robot (seed 000).
//!
//! Pipeline, per the paper, and where this code departs from it:
//! 1. **Teach** ([`catalog`]) — the offline step: a reference picture of each mark is stored
//!    with its physical size as ORB keypoints and descriptors (the paper: SURF). ORB is binary,
//!    patent-free and ~50× cheaper; the project's own mark designs come from
//!    [`sightline_marks::mark_image`], so [`default_catalog`] needs no files.
//! 2. **Region of interest** — the paper crops a 1920×400 Y band (Fig. 8). Default here: a
//!    *top view* of the bench strip ([`RectifyConfig`]): the colour image resampled onto a
//!    horizontal plane of the base frame, so every mark appears upright, undistorted and at a
//!    known scale at P1 as at P4 (the Kinect sees the lids at ~28° elevation, which squashes a
//!    mark 2:1 — too much for ORB's or SURF's descriptors at the ends of the bench, where the
//!    paper's rates drop). The Y band stays available ([`LabwareConfig::roi_band_px`]).
//! 3. **Preprocessing** — the cell's photometric chain from `sightline-vision` (`Br_Co`,
//!    `GS_HE`, the red-mark HSV path; [`paper_chain`]), each step optional, applied to the
//!    scene and, at teach time, to the references.
//! 4. **Recognition** ([`Rejection`]) — scene keypoints matched against every taught mark
//!    (one ratio test over the whole catalog that looks past the copies of a feature printed on
//!    several marks), a seeded RANSAC homography per mark, and for one mark asked every mark
//!    around its hits too (a look-alike's stronger hit takes its place by overlap), then gates
//!    that keep false positives at zero: inliers, convex and unmirrored quadrilateral, area and
//!    aspect, corner skew, inlier extent, physical size at the measured depth, appearance
//!    (modules `verify` and `photometric`: the reference correlated with the scene cell by
//!    cell, cells hidden behind something nearer excused), and overlap suppression between
//!    marks. Several instances of a mark are found by removing an accepted one's matches and
//!    searching again; a half-hidden mark keeps enough inliers (Fig. 17).
//! 5. **Localization** (module `localize`) — the homography centre, mapped colour → depth →
//!    camera space through the foundation's [`DepthRegistration`] (window median), a plane
//!    fitted to the depth inside the mark, centre ray ∩ plane, then `base_from_camera`.
//!
//! **Grasp convention** (`pose` of a found target, `base_from_tool`): origin at the mark
//! centre; tool **z points into the mark** (the approach direction: down onto a lid lying flat);
//! tool **x along the mark's horizontal edge** (the reference image's +x, i.e. the way its text
//! reads); y = z × x. Against the simulator's `base_from_object` of a mark (z out of the mark)
//! this is a 180° turn about x. `approach_pose` is the same orientation
//! [`LabwareConfig::approach_offset_m`] back along −z (above the mark).
//!
//! Seed 000's "without lid" test is run the same way: the reference is a picture of the bare
//! tube rack from one position (sightline-eval's `labware`).

pub mod catalog;
mod config;
mod detect;
mod draw;
mod hit;
mod localize;
mod rectify;
mod references;
mod rejection;
mod verify;

pub use catalog::{Catalog, CatalogError, MarkClass, TaughtMark, teach_mark};
pub use config::{
    DepthConfig, GateConfig, LabwareConfig, RectifyConfig, Surface, TeachConfig, TopViewStrip, paper_chain,
};
pub use draw::annotate;
pub use rejection::Rejection;

use crate::{CellState, FrameWindow, Locator, Report, Roles, TargetQuery, TargetReport, TaskError};
use hit::{Hit, MarkSearch};
pub use rectify::top_view_image;
use rectify::{DetectionSpace, TopView};
use references::ReferencePool;
use sightline_geometry::cloud::BackProjector;
use sightline_geometry::polygon::inside_even_odd;
use sightline_geometry::{
    DepthRegistration, NoDepth, NoDepthReason, PinholeCamera, PixelWindow, Point3, RigidTransform, Vector3,
};
use sightline_marks::MarkKind;
use sightline_scene::Frame;
use sightline_vision::VisionError;
use sightline_vision::features::{Features, detect_and_compute};
use sightline_vision::homography::Homography;
use sightline_vision::preprocess::{Rect, WorkImage, crop};
use std::cmp::Reverse;
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::Instant;

impl From<CatalogError> for TaskError {
    fn from(e: CatalogError) -> Self {
        let source_name = match &e {
            CatalogError::Io { path, .. }
            | CatalogError::Corrupt { path, .. }
            | CatalogError::Version { path, .. }
            | CatalogError::Empty { path } => path.display().to_string(),
            CatalogError::BadTeach { kind, id, .. } | CatalogError::Vision { kind, id, .. } => format!("{kind}:{id}"),
        };
        TaskError::BadInput { source_name, message: e.to_string() }
    }
}

/// The catalog of the project's own marks, taught from [`sightline_marks::mark_image`]: lid marks
/// 1–24 (`labware`, dark design of Fig. 12, or red-white of Fig. 16 when `red_white`) and
/// holder marks 1–8 (`holder`, Fig. 18), each at its printed size, through `config`'s chain.
/// The red-white catalog holds lid marks only: the black-on-white holder marks have no feature
/// left after the red-mark HSV chain.
pub fn default_catalog(config: &LabwareConfig, red_white: bool) -> Result<Catalog, CatalogError> {
    let mut catalog = Catalog::new();
    let lid = if red_white { MarkKind::LidRedWhite } else { MarkKind::Lid };
    let jobs: Vec<(MarkClass, MarkKind, u32)> = (1..=sightline_marks::LID_CATALOG_SIZE)
        .map(|id| (MarkClass::Labware, lid, id))
        .chain((1..=8).filter(|_| !red_white).map(|id| (MarkClass::Holder, MarkKind::Holder, id)))
        .collect();
    for (class, kind, id) in jobs {
        let size = kind.size();
        let size_mm = [size.width_m * 1000.0, size.height_m * 1000.0];
        // Rasterize at twice the teach resolution; teaching resamples it.
        let image = sightline_marks::mark_image(kind, id, 2.0 * config.teach.px_per_mm);
        catalog.teach(class, id, &image, size_mm, &config.preprocess, &config.teach)?;
    }
    Ok(catalog)
}

/// The labware application: finds taught marks in a frame and gives grasp (labware) or place
/// (holder) poses in the robot base frame.
#[derive(Debug)]
pub struct LabwareLocator {
    catalog: Catalog,
    config: LabwareConfig,
    /// Every reference descriptor, indexed once.
    references: ReferencePool,
    /// Each catalog mark's smoothed appearance, in catalog order.
    appearances: Vec<sightline_vision::photometric::SmoothedReference>,
    top_view: Mutex<Option<Arc<TopView>>>,
    /// The depth camera's rays, kept between frames of the same sensor.
    depth_rays: Mutex<Option<Arc<BackProjector>>>,
}

/// One detection before it becomes a [`TargetReport`].
struct Detection {
    hit: Hit,
    verdict: Result<(), Rejection>,
}

impl LabwareLocator {
    /// A locator over `catalog` with `config`.
    ///
    /// Errors: [`TaskError::BadInput`] for an empty catalog, an invalid config, or a mark
    /// taught with another preprocessing chain than the config's (its features would not match).
    pub fn new(catalog: Catalog, config: LabwareConfig) -> Result<Self, TaskError> {
        config.validate().map_err(|message| TaskError::BadInput { source_name: "labware config".into(), message })?;
        if catalog.is_empty() {
            return Err(TaskError::BadInput {
                source_name: "catalog".into(),
                message: "the catalog holds no marks (teach some first)".into(),
            });
        }
        if let Some(m) = catalog.marks().iter().find(|m| m.preprocess != config.preprocess) {
            return Err(TaskError::BadInput {
                source_name: "catalog".into(),
                message: format!(
                    "mark {} was taught with preprocessing {:?} but the config uses {:?}; teach it again with this config",
                    m.label(),
                    m.preprocess.steps,
                    config.preprocess.steps
                ),
            });
        }
        let bound = config.max_rotation_deg.map(|deg| sightline_vision::matching::KeypointBound {
            max_rotation_rad: deg.to_radians() as f32,
            same_level: config.top_view().is_some(),
        });
        let references = ReferencePool::new(catalog.marks(), bound)
            .map_err(|e| TaskError::BadInput { source_name: "labware config".into(), message: e.to_string() })?;
        let appearances = catalog
            .marks()
            .iter()
            .map(|m| sightline_vision::photometric::SmoothedReference::new(m.size_px, &m.appearance))
            .collect();
        Ok(Self { catalog, config, references, appearances, top_view: Mutex::new(None), depth_rays: Mutex::new(None) })
    }

    /// The depth camera's rays, computed once per camera.
    fn depth_rays(&self, camera: &PinholeCamera) -> Result<Arc<BackProjector>, TaskError> {
        let mut cache = self.depth_rays.lock().map_err(|_| TaskError::BadInput {
            source_name: "labware".into(),
            message: "depth-ray cache poisoned".into(),
        })?;
        match cache.as_ref() {
            Some(rays) if rays.camera() == camera => Ok(rays.clone()),
            _ => {
                let rays = Arc::new(BackProjector::new(camera));
                *cache = Some(rays.clone());
                Ok(rays)
            }
        }
    }

    /// The catalog.
    pub fn catalog(&self) -> &Catalog {
        &self.catalog
    }

    /// The configuration.
    pub fn config(&self) -> &LabwareConfig {
        &self.config
    }

    /// The detection image of a frame after the preprocessing chain: what ORB sees.
    pub fn preprocessed_view(&self, frame: &Frame) -> Result<image::GrayImage, TaskError> {
        let (image, space) = self.detection_image(frame, self.config.preprocess.starts_gray())?;
        self.preprocess(image, &space)
            .map_err(|e| TaskError::BadFrame { index: frame.index, what: format!("preprocessing: {e}") })
    }

    /// Runs the chain on each region of the detection image apart (each strip of the top view),
    /// as the paper runs it on its ROI crop: a histogram equalization then spreads the grey
    /// levels of the bench band where the marks are, not those of the whole view. A chain of
    /// per-pixel steps gives the same either way and runs once on the whole image.
    fn preprocess(&self, image: WorkImage, space: &DetectionSpace) -> Result<image::GrayImage, VisionError> {
        let chain = &self.config.preprocess;
        let regions = space.row_regions(image.dimensions().1);
        if regions.len() == 1 || chain.is_pointwise() {
            return chain.apply(image)?.image.into_gray();
        }
        let (width, height) = image.dimensions();
        let mut out = image::GrayImage::new(width, height);
        for (y0, y1) in regions {
            let (band, _) = image.crop(Rect::band_y(y0, y1 - y0, width))?;
            let gray = chain.apply(band)?.image.into_gray()?;
            image::imageops::replace(&mut out, &gray, 0, i64::from(y0));
        }
        Ok(out)
    }

    /// The marks a query asks for.
    fn select(&self, query: &TargetQuery) -> Result<Vec<&TaughtMark>, TaskError> {
        let known = || MarkClass::ALL.map(MarkClass::as_str).join(", ");
        let kind_of =
            |k: &str| MarkClass::parse(k).ok_or_else(|| TaskError::UnknownKind { kind: k.into(), known: known() });
        let marks: Vec<&TaughtMark> = match query {
            TargetQuery::All => self.catalog.marks().iter().collect(),
            TargetQuery::Kind(k) => {
                let kind = kind_of(k)?;
                let marks: Vec<&TaughtMark> = self.catalog.marks().iter().filter(|m| m.kind == kind).collect();
                if marks.is_empty() {
                    return Err(TaskError::BadInput {
                        source_name: "catalog".into(),
                        message: format!("no {kind} marks taught"),
                    });
                }
                marks
            }
            TargetQuery::One { kind, id } => {
                let class = kind_of(kind)?;
                let mark = self.catalog.get(class, *id).ok_or_else(|| TaskError::UnknownId {
                    kind: class.as_str().into(),
                    id: *id,
                    known: join_ids(&self.catalog.ids(class)),
                })?;
                vec![mark]
            }
        };
        Ok(marks)
    }

    /// The detection image and how it maps to colour pixels; a top view comes grey when `gray`
    /// (resampled and converted in one pass).
    fn detection_image(&self, frame: &Frame, gray: bool) -> Result<(WorkImage, DetectionSpace), TaskError> {
        let bad = |what: String| TaskError::BadFrame { index: frame.index, what };
        let (cw, ch) = frame.color.dimensions();
        if cw != frame.rig.color.width || ch != frame.rig.color.height {
            return Err(bad(format!(
                "colour image is {cw}x{ch} but the colour camera is {}x{}",
                frame.rig.color.width, frame.rig.color.height
            )));
        }
        if let Some(r) = self.config.top_view() {
            let view = {
                let mut cache = self.top_view.lock().map_err(|_| bad("top-view cache poisoned".into()))?;
                match cache.as_ref() {
                    Some(v) if v.fits(r, &frame.rig.color, &frame.base_from_camera) => v.clone(),
                    _ => {
                        let v = Arc::new(TopView::new(r.clone(), &frame.rig.color, &frame.base_from_camera));
                        *cache = Some(v.clone());
                        v
                    }
                }
            };
            let image = if gray {
                WorkImage::Gray(view.warp_gray(&frame.color))
            } else {
                WorkImage::Rgb(view.warp(&frame.color))
            };
            return Ok((image, DetectionSpace::TopView(view)));
        }
        match self.config.roi_band_px {
            Some([y0, rows]) => {
                let rows = rows.min(ch.saturating_sub(y0));
                let roi = crop(&frame.color, Rect::band_y(y0, rows, cw))
                    .map_err(|e| bad(format!("ROI band rows {y0}+{rows}: {e}")))?;
                Ok((WorkImage::Rgb(roi.image), DetectionSpace::Crop { offset: roi.offset }))
            }
            None => Ok((WorkImage::Rgb(frame.color.clone()), DetectionSpace::Crop { offset: (0, 0) })),
        }
    }
}

/// What the feature detector saw, for the reason of a mark not found: an empty detection image
/// (one grey level: a top view on planes out of view is black) or the keypoints it gave.
fn what_the_detector_saw(gray: &image::GrayImage, space: &DetectionSpace, keypoints: usize) -> String {
    let (width, height) = gray.dimensions();
    let source = match space {
        DetectionSpace::TopView(_) => "top view",
        DetectionSpace::Crop { .. } => "colour image",
    };
    let first = gray.as_raw().first().copied();
    if gray.as_raw().iter().all(|&v| Some(v) == first) {
        let why = match space {
            DetectionSpace::TopView(_) => "no plane of the top view is in view (set `surface` or `rectify`)",
            DetectionSpace::Crop { .. } => "the colour image has no texture",
        };
        return format!(
            "the detection image ({source}, {width}x{height}) is empty, every pixel {}: {why}",
            first.unwrap_or(0)
        );
    }
    format!("the detector saw {keypoints} keypoints in the {width}x{height} detection image ({source})")
}

fn join_ids(ids: &[u32]) -> String {
    if ids.is_empty() { "none".to_string() } else { ids.iter().map(u32::to_string).collect::<Vec<_>>().join(", ") }
}

fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1000.0
}

impl Locator for LabwareLocator {
    fn name(&self) -> &str {
        "labware"
    }

    fn roles(&self) -> Roles {
        Roles::new(Some(MarkClass::Labware.as_str()), Some(MarkClass::Holder.as_str()))
    }

    fn locate(&self, window: &FrameWindow<'_>, _: &mut CellState, query: &TargetQuery) -> Result<Report, TaskError> {
        let frame = window.newest();
        let start = Instant::now();
        // Every mark that could take an asked mark's place is searched (`detect::search`), so
        // that a look-alike of it (the same name and digits printed at the same places) takes
        // it by overlap: the answer for one mark is the all-marks answer for it.
        let asked = self.select(query)?;
        let marks: Vec<&TaughtMark> = self.catalog.marks().iter().collect();
        let is_asked: Vec<bool> = marks.iter().map(|m| asked.iter().any(|a| std::ptr::eq(*a, *m))).collect();
        let mut timings = Vec::new();
        let t = Instant::now();
        let (image, space) = self.detection_image(frame, self.config.preprocess.starts_gray())?;
        timings.push(("roi".to_string(), ms(t)));
        let t = Instant::now();
        let gray = self
            .preprocess(image, &space)
            .map_err(|e| TaskError::BadFrame { index: frame.index, what: format!("preprocessing: {e}") })?;
        timings.push(("preprocess".to_string(), ms(t)));
        let t = Instant::now();
        let (features, feature_error) = match detect_and_compute(&gray, &self.config.orb) {
            Ok(f) => (f, None),
            Err(e) => (Features::default(), Some(e.to_string())),
        };
        timings.push(("features".to_string(), ms(t)));
        let seen = what_the_detector_saw(&gray, &space, features.len());
        let t = Instant::now();
        let pool = self.catalog.marks();
        let mut searches: Vec<MarkSearch> = match &feature_error {
            None => detect::search(
                pool,
                &self.references,
                &features,
                &self.config,
                self.config.top_view().is_some(),
                &is_asked,
            ),
            Some(message) => marks
                .iter()
                .map(|_| MarkSearch {
                    hits: Vec::new(),
                    rejection: Some((Rejection::NoSceneFeatures { message: message.clone() }, 0)),
                })
                .collect(),
        };
        timings.push(("match_ransac".to_string(), ms(t)));

        // Overlap suppression across marks: strongest first, by the inliers on a mark's own
        // features (module `detect`), and a weak hit never before another: at seed 2017 the
        // shared-print hits of marks 13, 16 and 19, to be refused on their looks, took the
        // places of marks 3, 18 and 9 by their inliers.
        let mut detections: Vec<Detection> =
            searches.iter_mut().flat_map(|s| s.hits.drain(..)).map(|hit| Detection { hit, verdict: Ok(()) }).collect();
        detections.sort_by_key(|d| (d.hit.weak, Reverse(d.hit.own_inliers), Reverse(d.hit.inliers), d.hit.mark));
        if self.config.gates.suppress_overlaps {
            for i in 0..detections.len() {
                let (before, rest) = detections.split_at_mut(i);
                let d = &mut rest[0];
                let polygon = d.hit.quad.corners.map(|p| [p.x, p.y]);
                let centre = centre_of(&d.hit);
                if let Some(stronger) = before.iter().find(|s| {
                    s.verdict.is_ok()
                        && (inside_even_odd(&[s.hit.quad.corners.map(|p| [p.x, p.y])], centre)
                            || inside_even_odd(&[&polygon], centre_of(&s.hit)))
                }) {
                    d.verdict = Err(Rejection::Overlap {
                        stronger: marks[stronger.hit.mark].label(),
                        stronger_inliers: stronger.hit.inliers,
                    });
                }
            }
        }

        detections.retain(|d| is_asked[d.hit.mark]);

        // Depth.
        let t = Instant::now();
        let registration = if detections.iter().any(|d| d.verdict.is_ok()) {
            match (&frame.depth, &frame.rig.depth) {
                (Some(depth), Some(depth_camera)) => {
                    let projector = self.depth_rays(depth_camera)?;
                    let window = self.depth_window(&detections, &marks, &space);
                    Some(
                        DepthRegistration::with_projector_in(
                            depth,
                            &projector,
                            &frame.rig.color,
                            &frame.rig.color_from_depth,
                            window,
                        )
                        .map_err(TaskError::Geometry)?,
                    )
                }
                (Some(_), None) => {
                    return Err(TaskError::BadFrame {
                        index: frame.index,
                        what: "depth image without a depth camera".into(),
                    });
                }
                _ => None,
            }
        } else {
            None
        };
        timings.push(("registration".to_string(), ms(t)));

        let t = Instant::now();
        let mut found: Vec<TargetReport> = Vec::new();
        let mut late_rejections: BTreeMap<usize, (Rejection, usize)> = BTreeMap::new();
        for d in &detections {
            if let Err(r) = &d.verdict {
                late_rejections.entry(d.hit.mark).or_insert((r.clone(), d.hit.inliers));
                continue;
            }
            match self.localize(frame, d.hit.mark, &d.hit, &space, &gray, registration.as_ref()) {
                Ok(report) => found.push(report),
                Err(r) => {
                    late_rejections.entry(d.hit.mark).or_insert((r, d.hit.inliers));
                }
            }
        }
        timings.push(("localize".to_string(), ms(t)));

        found.sort_by(|a, b| (a.kind.as_str(), a.id).cmp(&(b.kind.as_str(), b.id)));
        let mut targets = found;
        for (mi, (mark, search)) in marks.iter().zip(&searches).enumerate() {
            if !is_asked[mi] || targets.iter().any(|t| t.kind == mark.kind.as_str() && t.id == mark.id) {
                continue;
            }
            let (rejection, inliers) = late_rejections
                .remove(&mi)
                .or_else(|| search.rejection.clone())
                .unwrap_or((Rejection::TooFewMatches { found: 0, needed: self.config.gates.min_inliers }, 0));
            let mut details = BTreeMap::new();
            details.insert("best_inliers".to_string(), inliers as f64);
            targets.push(TargetReport {
                id: mark.id,
                kind: mark.kind.as_str().to_string(),
                state: "not_found".to_string(),
                actionable: false,
                reason: format!("{} not found: {rejection}; {seen}", mark.label()),
                score: 0.0,
                polygon_px: Vec::new(),
                centre_px: None,
                pose: None,
                approach_pose: None,
                details,
            });
        }
        timings.push(("total".to_string(), ms(start)));
        Ok(Report { task: "labware".to_string(), frame_index: frame.index, targets, timings_ms: timings })
    }
}

impl LabwareLocator {
    /// The colour pixels depth is needed for: the bounding box of every accepted detection,
    /// plus the lookup window and a margin (the z-buffer is a fraction of the frame's).
    fn depth_window(&self, detections: &[Detection], marks: &[&TaughtMark], space: &DetectionSpace) -> PixelWindow {
        let margin = 2.0 * f64::from(self.config.depth.window_radius_px) + 8.0;
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for d in detections.iter().filter(|d| d.verdict.is_ok()) {
            let (w, h) = marks[d.hit.mark].size_px_f64();
            let Some(image) = localize::image_mark(&d.hit.homography, space, w, h) else { continue };
            for p in image.corners {
                lo = [lo[0].min(p.x), lo[1].min(p.y)];
                hi = [hi[0].max(p.x), hi[1].max(p.y)];
            }
        }
        if !(lo[0].is_finite() && hi[0].is_finite()) {
            return [0, 0, 0, 0];
        }
        let clamp = |v: f64| v.max(0.0).min(f64::from(u32::MAX)) as u32;
        [clamp(lo[0] - margin), clamp(lo[1] - margin), clamp(hi[0] + margin + 1.0), clamp(hi[1] + margin + 1.0)]
    }
}

fn centre_of(hit: &Hit) -> [f64; 2] {
    let c = &hit.quad.corners;
    [(c[0].x + c[1].x + c[2].x + c[3].x) / 4.0, (c[0].y + c[1].y + c[2].y + c[3].y) / 4.0]
}

impl LabwareLocator {
    /// Localizes one accepted hit; the physical-size gate can still reject it.
    fn localize(
        &self,
        frame: &Frame,
        catalog_index: usize,
        hit: &Hit,
        space: &DetectionSpace,
        scene: &image::GrayImage,
        registration: Option<&DepthRegistration>,
    ) -> Result<TargetReport, Rejection> {
        let mark = &self.catalog.marks()[catalog_index];
        let size_px = mark.size_px_f64();
        let gates = &self.config.gates;
        let appearance = &self.appearances[catalog_index];
        let compare = |h: &Homography| {
            sightline_vision::photometric::compare_cells(
                appearance,
                h,
                scene,
                gates.appearance_grid,
                gates.min_cell_ncc,
            )
        };
        let (mut homography, mut cells) = (hit.homography, compare(&hit.homography));
        // A hit that fails in place gets a second chance, realigned on the pixels, and is kept
        // only if it then agrees twice as clearly (module `verify`). Otherwise the hit goes on as
        // it was: cells hidden behind something nearer are excused further down.
        let strict = gates.max_contradicting / 2.0;
        let mut realigned = false;
        // A similarity hit must look like its reference twice as clearly too: at seeds 5 and 11
        // look-alike lids passed as similarities with 6 of 24 cells contradicting, the normal
        // limit; so must a weak one (module `detect`), which must also agree over at least
        // half of the mark.
        let allowance = if hit.similarity || hit.weak { strict } else { gates.max_contradicting };
        let min_agreeing =
            if hit.weak { (gates.appearance_grid[0] * gates.appearance_grid[1]).div_ceil(2) as usize } else { 0 };
        if gates.realign_max_shift_px > 0.0 && verify::judge(&cells, |_| false, allowance, min_agreeing).is_err() {
            // In a top view the mark is a similarity of its reference: a similarity hit is
            // realigned as one at the coarse level, and a skewed homography (a corner more than
            // 3 px from the nearest similarity's) also from that similarity, then from its
            // inliers' similarity.
            let top_view = matches!(space, DetectionSpace::TopView(_));
            let first = if top_view && hit.similarity {
                sightline_vision::photometric::Motion::Similarity
            } else {
                sightline_vision::photometric::Motion::Homography
            };
            let nearest = (top_view && !hit.similarity)
                .then(|| sightline_vision::similarity::SimilarityEstimator::nearest(&hit.homography, size_px))
                .flatten()
                .filter(|s| {
                    sightline_vision::photometric::corner_shift(&hit.homography, s, size_px).is_some_and(|d| d > 3.0)
                })
                .map(|s| (s, sightline_vision::photometric::Motion::Similarity));
            let from_inliers = hit
                .inlier_similarity
                .filter(|_| top_view)
                .map(|s| (s, sightline_vision::photometric::Motion::Similarity));
            let starts = [Some((hit.homography, first)), nearest, from_inliers];
            for (start, motion) in starts.into_iter().flatten() {
                let Some(refined) = sightline_vision::photometric::realign(
                    appearance,
                    &start,
                    scene,
                    gates.realign_max_shift_px,
                    motion,
                ) else {
                    continue;
                };
                let again = compare(&refined);
                if verify::judge(&again, |_| false, strict, min_agreeing).is_ok() {
                    (homography, cells, realigned) = (refined, again, true);
                    break;
                }
            }
        }
        let image = localize::image_mark(&homography, space, size_px.0, size_px.1).ok_or(Rejection::NotConvex)?;
        let min_inliers = self.config.gates.min_inliers;
        let score = hit.inliers as f64 / (hit.inliers + min_inliers) as f64;
        let mut details = BTreeMap::new();
        details.insert("inliers".to_string(), hit.inliers as f64);
        details.insert("own_inliers".to_string(), hit.own_inliers as f64);
        details.insert("tentative_matches".to_string(), hit.tentative as f64);
        details.insert("ransac_iterations".to_string(), hit.iterations as f64);
        details.insert("area_ratio".to_string(), hit.quad.area_ratio);
        details.insert("aspect_ratio".to_string(), hit.quad.aspect_ratio);
        details.insert("skew_deg".to_string(), hit.quad.max_skew_deg);
        details.insert("inlier_extent".to_string(), hit.extent[0].min(hit.extent[1]));
        details.insert("instance".to_string(), hit.instance as f64);
        details.insert("similarity_model".to_string(), if hit.similarity { 1.0 } else { 0.0 });
        details.insert("centroid_x_px".to_string(), image.centroid.x);
        details.insert("centroid_y_px".to_string(), image.centroid.y);
        let polygon_px: Vec<[f64; 2]> = image.corners.iter().map(|p| [p.x, p.y]).collect();
        let centre_px = Some([image.centre.x, image.centre.y]);
        let base = |state: &str, actionable: bool, reason: String, details| TargetReport {
            id: mark.id,
            kind: mark.kind.as_str().to_string(),
            state: state.to_string(),
            actionable,
            reason,
            score,
            polygon_px: polygon_px.clone(),
            centre_px,
            pose: None,
            approach_pose: None,
            details,
        };
        details.insert("realigned".to_string(), if realigned { 1.0 } else { 0.0 });
        let judged = |hidden: &dyn Fn(&sightline_vision::photometric::Cell) -> bool| {
            verify::judge(&cells, hidden, if realigned { strict } else { allowance }, min_agreeing).map(|a| {
                let mut d = details.clone();
                d.insert("cells_agreeing".to_string(), a.agreeing as f64);
                d.insert("cells_contradicting".to_string(), a.contradicting as f64);
                d.insert("cells_covered".to_string(), a.covered as f64);
                d.insert("cells_hidden".to_string(), a.hidden as f64);
                if let Some(ncc) = a.mean_ncc {
                    d.insert("appearance_ncc".to_string(), ncc);
                }
                d
            })
        };
        let gates_text = format!("{} inliers of {} matches, gates passed", hit.inliers, hit.tentative);
        let Some(registration) = registration else {
            let details = judged(&|_| false)?;
            let why = NoDepth { pixel: image.centre, reason: NoDepthReason::NoDepthImage };
            return Ok(base("no_depth", false, format!("{gates_text}; {why}"), details));
        };
        let seed = self.config.ransac.seed ^ u64::from(mark.id);
        let space_mark = match localize::space_mark(
            &homography,
            space,
            size_px,
            &image,
            registration,
            &frame.rig.color,
            &self.config.depth,
            seed,
        ) {
            Ok(s) => s,
            Err(why) => {
                let details = judged(&|_| false)?;
                return Ok(base("no_depth", false, format!("{gates_text}; {why}"), details));
            }
        };
        // A cell contradicting because something stands in front of the mark is excused.
        let mut details = judged(&|c: &sightline_vision::photometric::Cell| {
            localize::mark_to_color(&homography, space, c.centre.x, c.centre.y)
                .and_then(|px| registration.point_at(&px, 2).ok())
                .is_some_and(|p| space_mark.plane.signed_distance(&p) > gates.occluder_margin_m)
        })?;
        let (w_m, h_m) = space_mark.size_m();
        let (w_mm, h_mm) = (w_m * 1000.0, h_m * 1000.0);
        let [ew, eh] = mark.size_mm;
        let tol = self.config.gates.max_size_error;
        if !((w_mm / ew - 1.0).abs() <= tol && (h_mm / eh - 1.0).abs() <= tol) {
            return Err(Rejection::PhysicalSize {
                width_mm: w_mm,
                height_mm: h_mm,
                expected_width_mm: ew,
                expected_height_mm: eh,
                tolerance: tol,
            });
        }
        let base_from_camera = frame.base_from_camera;
        let position = base_from_camera.transform_point(&space_mark.centre);
        let normal_out = base_from_camera.transform_vector(&space_mark.normal);
        let x_axis = base_from_camera.transform_vector(&space_mark.x_axis);
        let tool_z: Vector3 = -normal_out;
        let pose = match sightline_geometry::tool_frame::tool_pose(&position, &tool_z, &x_axis) {
            Ok(p) => p,
            Err(e) => return Ok(base("no_depth", false, format!("{gates_text}; no tool frame: {e}"), details)),
        };
        let approach =
            RigidTransform::from_parts(pose.rotation(), pose.translation() - tool_z * self.config.approach_offset_m);
        let offset_mm = |p: &Point3| (base_from_camera.transform_point(p) - position).norm() * 1000.0;
        details.insert("width_mm".to_string(), w_mm);
        details.insert("height_mm".to_string(), h_mm);
        details.insert("depth_m".to_string(), space_mark.centre.z);
        details.insert("plane_rms_mm".to_string(), space_mark.plane_rms_m * 1000.0);
        details.insert("plane_samples".to_string(), space_mark.samples as f64);
        details.insert("plane_inliers".to_string(), space_mark.plane_inliers as f64);
        let mut put_point = |prefix: &str, p: &Point3| {
            let b = base_from_camera.transform_point(p);
            details.insert(format!("{prefix}_offset_mm"), offset_mm(p));
            for (axis, v) in ["x", "y", "z"].iter().zip([b.x, b.y, b.z]) {
                details.insert(format!("{prefix}_{axis}_m"), v);
            }
        };
        put_point("centroid", &space_mark.centroid);
        if let Some(m) = &space_mark.median {
            put_point("median", m);
        }
        details.insert("tilt_deg".to_string(), normal_out.angle(&Vector3::z()).to_degrees());
        let reason = format!(
            "{gates_text}; {w_mm:.1} x {h_mm:.1} mm at {:.3} m, plane rms {:.1} mm over {} samples",
            space_mark.centre.z,
            space_mark.plane_rms_m * 1000.0,
            space_mark.plane_inliers
        );
        let mut report = base("found", true, reason, details);
        report.pose = Some(pose);
        report.approach_pose = Some(approach);
        Ok(report)
    }
}
