//! The four cell generators and the code they share: camera rigs of the sensors in the papers,
//! ground-truth projection and visibility, rendering one frame, writing a scene folder.
//!
//! A frame is rendered in two steps: the scene is ray-cast without noise (`CellScene::trace`:
//! color radiance, depth samples, ground truth), then the sensors draw their noise for the frame
//! from its seed (`TracedCell::draw`). Scenes that are the same for every frame index are traced
//! once and kept in a small per-process cache.

mod belt;
mod door;
mod labware;
mod sheet;

pub use belt::{BandEntry, BeltConfig, SHAVER_POSES, ShaverEntry, shaver_cad_mesh, shaver_entry, write_shaver};
pub use door::DoorConfig;
pub use labware::LabwareConfig;
pub use sheet::SheetConfig;

use crate::SimError;
use crate::desc::{CameraDesc, SceneDesc};
use crate::render::CompiledScene;
use crate::sensor::color::{ColorSensor, ColorTrace};
use crate::sensor::depth::{DepthModel, DepthTrace};
use serde::{Deserialize, Serialize};
use sightline_geometry::depth::DepthRange;
use sightline_geometry::{DepthEncoding, PinholeCamera, Point3, RigidTransform, Vector3};
use sightline_scene::{CameraRig, Frame, GtObject, SceneWriter};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::{Arc, Mutex, PoisonError};

/// Which cell to generate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CellKind {
    /// Seed 000: labware marks on a workstation, Kinect V2 on a mobile robot.
    Labware,
    /// Seed 001: door, handle, lock with keyhole, doorplate, switch; Kinect v1 head + arm camera.
    Door,
    /// Seed 002: shaver handles on a belt under a top-down 2D camera.
    Belt,
    /// Seed 003: laser-cut parts on a slatted support, Kinect v1 at 1.0–1.7 m.
    Sheet,
}

impl CellKind {
    /// The cell's name as used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Labware => "labware",
            Self::Door => "door",
            Self::Belt => "belt",
            Self::Sheet => "sheet",
        }
    }
}

impl std::fmt::Display for CellKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for CellKind {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self, SimError> {
        match s.trim().to_ascii_lowercase().as_str() {
            "labware" => Ok(Self::Labware),
            "door" => Ok(Self::Door),
            "belt" => Ok(Self::Belt),
            "sheet" => Ok(Self::Sheet),
            _ => Err(SimError::UnknownCell { name: s.to_string() }),
        }
    }
}

/// What [`generate`] wrote.
#[derive(Debug, Clone, Serialize)]
pub struct GenerateSummary {
    /// The scene folder.
    pub dir: PathBuf,
    /// Frames written.
    pub frames: usize,
    /// Ground-truth objects written over all frames.
    pub objects: usize,
    /// Wall-clock seconds spent.
    pub seconds: f64,
}

/// A depth camera and how it measures.
#[derive(Debug, Clone, Copy)]
pub(crate) struct DepthSetup {
    pub camera: CameraDesc,
    pub model: DepthModel,
    /// How `depth/NNNNNN.png` stores it.
    pub encoding: DepthEncoding,
}

/// Ground truth before projection: world points are projected into the color image by
/// [`CellScene::trace`].
#[derive(Debug, Clone)]
pub(crate) struct GtItem {
    pub gt: GtObject,
    /// World corners to project into `corners_px`.
    pub corners: Vec<Point3>,
    /// Named world points; projected into `pixels_of_interest` too.
    pub points: BTreeMap<String, Point3>,
    /// For marks: the object index of the printed quad and its corners (tl, tr, br, bl), to
    /// measure the occluded fraction by ray casting from the color camera.
    pub surface: Option<(usize, [Point3; 4])>,
    /// Named sets of world points whose fraction seen by the depth camera is written as the
    /// attribute `seen_<name>` ([`seen_fraction`]).
    pub depth_samples: BTreeMap<String, Vec<Point3>>,
}

impl GtItem {
    pub fn new(gt: GtObject) -> Self {
        Self { gt, corners: Vec::new(), points: BTreeMap::new(), surface: None, depth_samples: BTreeMap::new() }
    }
}

/// A generated cell scene before rendering: what the cameras see and the ground truth, without
/// the frame's sensor noise.
#[derive(Debug, Clone)]
pub(crate) struct CellScene {
    pub desc: SceneDesc,
    pub color: CameraDesc,
    pub sensor: ColorSensor,
    pub depth: Option<DepthSetup>,
    pub items: Vec<GtItem>,
}

impl CellScene {
    /// Compiles and ray-casts the scene: the noise-free color and depth traces and the ground
    /// truth with its image-space fields.
    pub fn trace(self) -> Result<TracedCell, SimError> {
        let scene = CompiledScene::new(&self.desc)?;
        let (color, depth) = rayon::join(
            || ColorTrace::new(&scene, &self.color, self.sensor.blur_px),
            || self.depth.as_ref().map(|d| DepthTrace::new(&scene, &d.camera, &d.model)),
        );
        let camera_from_world = self.color.world_from_camera.inverse();
        let intr = self.color.intrinsics;
        let project = |p: &Point3| intr.project(&camera_from_world.transform_point(p)).map(|px| [px.x, px.y]);
        let eye = self.color.world_from_camera.transform_point(&Point3::origin());
        let mut gts = Vec::with_capacity(self.items.len());
        for item in self.items {
            let mut gt = item.gt;
            gt.corners_px = item.corners.iter().filter_map(project).collect();
            for (name, p) in &item.points {
                gt.points_of_interest.insert(name.clone(), [p.x, p.y, p.z]);
                if let Some(px) = project(p) {
                    gt.pixels_of_interest.insert(name.clone(), px);
                }
            }
            if let Some((object, c)) = item.surface {
                let occluded = occluded_fraction(&scene, &eye, &intr, &camera_from_world, object, &c);
                gt.attributes
                    .insert("occluded_fraction".into(), serde_json::json!((occluded * 1000.0).round() / 1000.0));
                gt.attributes.insert("visible".into(), serde_json::json!(occluded < 1.0));
            }
            if let Some(depth) = &self.depth {
                for (name, samples) in &item.depth_samples {
                    let seen = seen_fraction(&scene, &depth.camera, depth.model.grazing_max_deg(), samples);
                    gt.attributes.insert(format!("seen_{name}"), serde_json::json!((seen * 1000.0).round() / 1000.0));
                }
            }
            gts.push(gt);
        }
        let rig = CameraRig {
            color: self.color.intrinsics,
            depth: self.depth.as_ref().map(|d| d.camera.intrinsics),
            color_from_depth: self
                .depth
                .as_ref()
                .map(|d| camera_from_world * d.camera.world_from_camera)
                .unwrap_or_else(RigidTransform::identity),
        };
        Ok(TracedCell {
            color,
            sensor: self.sensor,
            depth: depth.zip(self.depth),
            gt: gts,
            rig,
            base_from_camera: self.color.world_from_camera,
        })
    }
}

/// A cell scene ray-cast without noise ([`CellScene::trace`]); [`TracedCell::draw`] makes a frame
/// of it. Holds the traces, not the compiled scene.
pub(crate) struct TracedCell {
    color: ColorTrace,
    sensor: ColorSensor,
    depth: Option<(DepthTrace, DepthSetup)>,
    gt: Vec<GtObject>,
    rig: CameraRig,
    base_from_camera: RigidTransform,
}

impl TracedCell {
    /// Bytes held by the traces (the ground truth is a few kB).
    fn bytes(&self) -> usize {
        self.color.bytes() + self.depth.as_ref().map_or(0, |(d, _)| d.bytes())
    }

    /// Frame `frame_index` with the sensor noise of `noise_seed` (the depth sensor draws from
    /// `noise_seed ^ 0xD`).
    fn draw(&self, noise_seed: u64, frame_index: usize) -> Result<RenderedCell, SimError> {
        let (color, depth) = rayon::join(
            || self.color.draw(&self.sensor, noise_seed),
            || self.depth.as_ref().map(|(trace, d)| trace.draw(&d.model, noise_seed ^ 0xD)),
        );
        let depth = depth.transpose()?;
        let setup = self.depth.as_ref().map(|(_, d)| d);
        let frame = Frame {
            index: frame_index,
            timestamp_s: frame_index as f64 / 30.0,
            color,
            depth: depth.map(|d| d.image),
            rig: self.rig,
            base_from_camera: self.base_from_camera,
        };
        Ok(RenderedCell {
            frame,
            gt: self.gt.clone(),
            encoding: setup.map(|d| d.encoding),
            range: setup.map(|d| d.model.range()).unwrap_or(DepthRange::ANY),
        })
    }
}

/// A rendered frame with everything the writer needs.
struct RenderedCell {
    frame: Frame,
    gt: Vec<GtObject>,
    encoding: Option<DepthEncoding>,
    range: DepthRange,
}

/// Traced static scenes kept per process, most recently used first, within a byte budget.
struct TraceCache {
    budget_bytes: usize,
    entries: Mutex<Vec<(String, Arc<TracedCell>)>>,
}

/// The process's trace cache: 64 MiB, four sheet scenes (≈ 13.5 MB each: 640×480 color at
/// 12 bytes a pixel, 640×480 depth at 32).
static TRACES: TraceCache = TraceCache::new(64 << 20);

impl TraceCache {
    const fn new(budget_bytes: usize) -> Self {
        Self { budget_bytes, entries: Mutex::new(Vec::new()) }
    }

    /// The trace stored under `key`, else `trace()`'s, stored (evicting the least recently used
    /// until the budget holds; a trace larger than the budget is not kept).
    fn get_or_trace(
        &self,
        key: String,
        trace: impl FnOnce() -> Result<TracedCell, SimError>,
    ) -> Result<Arc<TracedCell>, SimError> {
        let lock = || self.entries.lock().unwrap_or_else(PoisonError::into_inner);
        {
            let mut entries = lock();
            if let Some(k) = entries.iter().position(|(k, _)| *k == key) {
                let entry = entries.remove(k);
                let traced = entry.1.clone();
                entries.insert(0, entry);
                return Ok(traced);
            }
        }
        // Traced outside the lock: two threads missing the same key both trace it, identically.
        let traced = Arc::new(trace()?);
        let mut entries = lock();
        entries.retain(|(k, _)| *k != key);
        entries.insert(0, (key, traced.clone()));
        let mut total = 0;
        entries.retain(|(_, t)| {
            total += t.bytes();
            total <= self.budget_bytes
        });
        Ok(traced)
    }
}

/// A cell's knobs, parsed.
enum CellConfig {
    Labware(LabwareConfig),
    Door(Box<DoorConfig>),
    Belt(BeltConfig),
    Sheet(SheetConfig),
}

impl CellConfig {
    fn new(cell: CellKind, overrides: &[(String, String)]) -> Result<Self, SimError> {
        Ok(match cell {
            CellKind::Labware => Self::Labware(LabwareConfig::from_overrides(overrides)?),
            CellKind::Door => Self::Door(Box::new(DoorConfig::from_overrides(overrides)?)),
            CellKind::Belt => Self::Belt(BeltConfig::from_overrides(overrides)?),
            CellKind::Sheet => Self::Sheet(SheetConfig::from_overrides(overrides)?),
        })
    }

    fn kind(&self) -> CellKind {
        match self {
            Self::Labware(_) => CellKind::Labware,
            Self::Door(_) => CellKind::Door,
            Self::Belt(_) => CellKind::Belt,
            Self::Sheet(_) => CellKind::Sheet,
        }
    }

    fn scene(&self, seed: u64, frame_index: usize) -> Result<CellScene, SimError> {
        match self {
            Self::Labware(c) => c.scene(seed, frame_index),
            Self::Door(c) => c.scene(seed, frame_index),
            Self::Belt(c) => c.scene(seed, frame_index),
            Self::Sheet(c) => c.scene(seed, frame_index),
        }
    }

    /// The number of frames a scene of these knobs has by itself (a door scan: its head scans
    /// and arm views), `None` when it takes any number.
    fn fixed_frames(&self) -> Option<usize> {
        match self {
            Self::Door(c) if c.scan => Some(c.scan_frames()),
            _ => None,
        }
    }

    fn to_json(&self) -> Result<serde_json::Value, SimError> {
        match self {
            Self::Labware(c) => serde_json::to_value(c),
            Self::Door(c) => serde_json::to_value(c),
            Self::Belt(c) => serde_json::to_value(c),
            Self::Sheet(c) => serde_json::to_value(c),
        }
        .map_err(|e| SimError::InvalidScene(e.to_string()))
    }

    /// When the scene is the same for every frame index, a key naming it completely (cell, seed,
    /// every knob, and the layout read from a layout file); `None` when each frame builds its own.
    ///
    /// Labware, door and belt seed their scene from the frame (labware: shuffled positions,
    /// mark ids and jitter; door: room number, palette, jitter; belt: poses), so they have none.
    /// The sheet draws its arrangement from frame 0's seed when `static_scene` is set.
    fn static_key(&self, seed: u64) -> Result<Option<String>, SimError> {
        match self {
            Self::Sheet(c) if c.static_scene => {
                Ok(Some(format!("{} {seed} {}\n{}", self.kind(), self.to_json()?, c.layout_csv()?)))
            }
            _ => Ok(None),
        }
    }

    /// Frame `frame_index`, its scene traced once per static key when `cache` is given and
    /// traced afresh otherwise (the result is the same byte for byte).
    fn render(&self, seed: u64, frame_index: usize, cache: Option<&TraceCache>) -> Result<RenderedCell, SimError> {
        let noise_seed = frame_seed(seed, self.kind(), frame_index);
        let trace = || self.scene(seed, frame_index)?.trace();
        match (cache, self.static_key(seed)?) {
            (Some(cache), Some(key)) => cache.get_or_trace(key, trace)?.draw(noise_seed, frame_index),
            _ => trace()?.draw(noise_seed, frame_index),
        }
    }
}

/// Fraction of a 16×12 grid of points on a quad that the color camera does not see (hidden by
/// another object or outside the image).
fn occluded_fraction(
    scene: &CompiledScene,
    eye: &Point3,
    intr: &PinholeCamera,
    camera_from_world: &RigidTransform,
    object: usize,
    c: &[Point3; 4],
) -> f64 {
    let (nu, nv) = (16, 12);
    let mut hidden = 0;
    for j in 0..nv {
        for i in 0..nu {
            let (a, b) = ((i as f64 + 0.5) / nu as f64, (j as f64 + 0.5) / nv as f64);
            let top = c[0] + (c[1] - c[0]) * a;
            let bottom = c[3] + (c[2] - c[3]) * a;
            let p = top + (bottom - top) * b;
            let inside = intr.project(&camera_from_world.transform_point(&p)).is_some_and(|px| intr.contains(&px));
            let to = p - eye;
            let dist = to.norm();
            let seen = inside
                && scene
                    .tracer
                    .intersect(eye, &(to / dist), dist + 1e-3)
                    .is_some_and(|h| h.object as usize == object || (h.t - dist).abs() < 1e-5);
            if !seen {
                hidden += 1;
            }
        }
    }
    hidden as f64 / (nu * nv) as f64
}

/// Fraction of `samples` (world points) the depth camera can measure: inside its image, with the
/// first surface along the ray within 5 mm of the point (so a floor point under a 3 mm part lying
/// on it counts as seen, one under the sheet or behind a slat does not), met by the ray at no more
/// than `grazing_max_deg` from its normal (the depth model returns nothing more edge-on). 0 for no
/// samples.
fn seen_fraction(scene: &CompiledScene, camera: &CameraDesc, grazing_max_deg: f64, samples: &[Point3]) -> f64 {
    const NEAR_M: f64 = 0.005;
    let cos_grazing = grazing_max_deg.to_radians().cos();
    let camera_from_world = camera.world_from_camera.inverse();
    let eye = camera.world_from_camera.transform_point(&Point3::origin());
    let seen = samples
        .iter()
        .filter(|p| {
            let inside = camera
                .intrinsics
                .project(&camera_from_world.transform_point(p))
                .is_some_and(|px| camera.intrinsics.contains(&px));
            let to = *p - eye;
            let dist = to.norm();
            let ray = to / dist;
            inside
                && dist > NEAR_M
                && scene
                    .tracer
                    .intersect(&eye, &ray, dist + NEAR_M)
                    .is_none_or(|h| h.t >= dist - NEAR_M && h.normal.dot(&-ray) >= cos_grazing)
        })
        .count();
    if samples.is_empty() { 0.0 } else { seen as f64 / samples.len() as f64 }
}

/// Kinect V2: 1920×1080 color (84.1°×53.8°) and 512×424 ToF depth (70.6°×60°), the depth camera
/// 5.2 cm along the color camera's +x, unregistered (seed 000 Table 1; Microsoft's specification).
pub(crate) fn kinect_v2_rig(world_from_color: RigidTransform, model: DepthModel) -> (CameraDesc, DepthSetup) {
    let color = PinholeCamera::from_fov(1920, 1080, 84.1, 53.8).with_distortion(sightline_geometry::Distortion {
        k1: 0.02,
        k2: -0.01,
        ..Default::default()
    });
    let depth = PinholeCamera::from_fov(512, 424, 70.6, 60.0).with_distortion(sightline_geometry::Distortion {
        k1: 0.09,
        k2: -0.27,
        ..Default::default()
    });
    let color_from_depth = RigidTransform::from_translation(Vector3::new(0.052, 0.0, 0.0));
    (
        CameraDesc { intrinsics: color, world_from_camera: world_from_color },
        DepthSetup {
            camera: CameraDesc { intrinsics: depth, world_from_camera: world_from_color * color_from_depth },
            model,
            encoding: DepthEncoding::MILLIMETRES,
        },
    )
}

/// Kinect v1: 640×480 color (62°×48.6°) and 640×480 structured-light depth (57°×43°) from the IR
/// camera 2.5 cm along the color camera's −x; depth stored as raw 11-bit values or millimetres.
pub(crate) fn kinect_v1_rig(
    world_from_color: RigidTransform,
    model: DepthModel,
    raw: bool,
) -> (CameraDesc, DepthSetup) {
    let color = PinholeCamera::from_fov(640, 480, 62.0, 48.6).with_distortion(sightline_geometry::Distortion {
        k1: 0.18,
        k2: -0.45,
        ..Default::default()
    });
    let depth = PinholeCamera::from_fov(640, 480, 57.0, 43.0);
    let color_from_depth = RigidTransform::from_translation(Vector3::new(-0.025, 0.0, 0.0));
    (
        CameraDesc { intrinsics: color, world_from_camera: world_from_color },
        DepthSetup {
            camera: CameraDesc { intrinsics: depth, world_from_camera: world_from_color * color_from_depth },
            model,
            encoding: if raw { DepthEncoding::KinectV1Raw } else { DepthEncoding::MILLIMETRES },
        },
    )
}

/// A seed for one frame of one cell.
pub(crate) fn frame_seed(seed: u64, cell: CellKind, frame_index: usize) -> u64 {
    let mut x = seed
        ^ (cell as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (frame_index as u64).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    // splitmix64 finalizer
    x ^= x >> 30;
    x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x ^= x >> 27;
    x = x.wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Renders one frame of a cell in memory (nothing touches the disk): the frame as the sensors
/// would give it, and the exact ground truth. A cell whose scene does not change with the frame
/// index (the sheet with `static_scene`) is ray-cast once per seed and knobs and kept in a
/// per-process cache of 64 MiB (four sheet scenes); its frames then cost only the sensor noise.
/// Every frame is byte-identical to one rendered without the cache.
pub fn render_cell(
    cell: CellKind,
    seed: u64,
    frame_index: usize,
    overrides: &[(String, String)],
) -> Result<(Frame, Vec<GtObject>), SimError> {
    let rendered = CellConfig::new(cell, overrides)?.render(seed, frame_index, Some(&TRACES))?;
    Ok((rendered.frame, rendered.gt))
}

/// The number of frames a scene of `cell` with these knobs has by itself — a door scan
/// (`scan=true`): its head scans and one arm view per part — or `None` when [`generate`] takes
/// any number.
pub fn scene_frames(cell: CellKind, overrides: &[(String, String)]) -> Result<Option<usize>, SimError> {
    Ok(CellConfig::new(cell, overrides)?.fixed_frames())
}

/// Writes `frames` frames of a cell as a BOP-style scene folder in `out_dir` (plus `layout.csv`
/// for the sheet cell, `shaver.stl` and `shaver.json` for the belt, and `config.json` with the
/// knobs used); `progress(done, total)` is called after each frame. Static scenes are traced
/// once, as in [`render_cell`]. A door scan must be asked for its own number of frames
/// ([`scene_frames`]).
pub fn generate(
    cell: CellKind,
    seed: u64,
    frames: usize,
    overrides: &[(String, String)],
    out_dir: &Path,
    progress: &dyn Fn(usize, usize),
) -> Result<GenerateSummary, SimError> {
    let start = std::time::Instant::now();
    let scene_err = |e: sightline_scene::SceneError| SimError::Scene(e.to_string());
    let mut writer = SceneWriter::create(out_dir).map_err(scene_err)?;
    let config = CellConfig::new(cell, overrides)?;
    if let Some(n) = config.fixed_frames().filter(|n| *n != frames) {
        return Err(SimError::bad("frames", frames, format!("this door scan (scan=true) has {n} frames")));
    }
    if let CellConfig::Belt(_) = &config {
        write_shaver(out_dir)?;
    }
    if let CellConfig::Sheet(sheet) = &config {
        let path = out_dir.join("layout.csv");
        std::fs::write(&path, sheet.layout_csv()?).map_err(|source| SimError::Io {
            action: "writing",
            path: path.clone(),
            source,
        })?;
    }
    let meta = serde_json::json!({ "cell": cell.name(), "seed": seed, "frames": frames, "config": config.to_json()? });
    let path = out_dir.join("config.json");
    let text = serde_json::to_string_pretty(&meta).map_err(|e| SimError::InvalidScene(e.to_string()))?;
    std::fs::write(&path, text + "\n").map_err(|source| SimError::Io {
        action: "writing",
        path: path.clone(),
        source,
    })?;
    let mut objects = 0;
    for index in 0..frames {
        let rendered = config.render(seed, index, Some(&TRACES))?;
        objects += rendered.gt.len();
        writer
            .write_frame(
                &rendered.frame,
                &rendered.gt,
                rendered.encoding.unwrap_or(DepthEncoding::MILLIMETRES),
                rendered.range,
            )
            .map_err(scene_err)?;
        progress(index + 1, frames);
    }
    let dir = writer.finish().map_err(scene_err)?;
    Ok(GenerateSummary { dir, frames, objects, seconds: start.elapsed().as_secs_f64() })
}

/// `world_from_camera` for a camera at `eye` looking at `target` (x right, y down, z forward),
/// image up close to `up`.
///
/// `sightline_geometry::RigidTransform::look_at` builds x = z × (−up), which turns the image
/// upside down (x left, y up); this one builds x = z × up, y = z × x.
pub(crate) fn look_at(eye: Point3, target: Point3, up: Vector3) -> Result<RigidTransform, SimError> {
    let z = (target - eye)
        .try_normalize(1e-12)
        .ok_or_else(|| SimError::InvalidScene("camera eye and target coincide".to_string()))?;
    let x = z
        .cross(&up)
        .try_normalize(1e-12)
        .ok_or_else(|| SimError::InvalidScene("camera view direction parallel to up".to_string()))?;
    let y = z.cross(&x);
    Ok(RigidTransform::from_matrix_parts(nalgebra::Matrix3::from_columns(&[x, y, z]), eye.coords)?)
}

/// Shorthand: a rotation about z by `yaw` then translation.
pub(crate) fn pose_xyz_yaw(x: f64, y: f64, z: f64, yaw: f64) -> RigidTransform {
    RigidTransform::from_parts(
        nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        Vector3::new(x, y, z),
    )
}

/// Checks a value lies in a range, naming the key.
pub(crate) fn check_range(key: &str, value: f64, lo: f64, hi: f64) -> Result<(), SimError> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(SimError::bad(key, value, format!("must lie in [{lo}, {hi}]")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn knobs(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
        pairs.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect()
    }

    fn assert_same(a: &RenderedCell, b: &RenderedCell, what: &str) {
        assert!(a.frame.color.as_raw() == b.frame.color.as_raw(), "{what}: color differs");
        let bits = |r: &RenderedCell| {
            r.frame.depth.as_ref().map(|d| d.as_slice().iter().map(|z| z.to_bits()).collect::<Vec<_>>())
        };
        assert!(bits(a) == bits(b), "{what}: depth differs");
        assert_eq!(a.gt, b.gt, "{what}: ground truth differs");
        assert_eq!(a.frame.rig, b.frame.rig, "{what}");
        assert_eq!(a.frame.base_from_camera, b.frame.base_from_camera, "{what}");
        assert_eq!((a.frame.index, a.frame.timestamp_s), (b.frame.index, b.frame.timestamp_s), "{what}");
        assert_eq!((a.encoding, a.range), (b.encoding, b.range), "{what}");
    }

    /// Frames drawn from one cached trace are byte for byte the frames traced afresh, and the
    /// noise differs between frames.
    #[test]
    fn cached_frames_equal_uncached_ones() {
        let cache = TraceCache::new(64 << 20);
        let config = CellConfig::new(CellKind::Sheet, &knobs(&[("p_tilted", "0.5")])).unwrap();
        let two = config.render(5, 2, Some(&cache)).unwrap();
        assert_same(&two, &config.render(5, 2, None).unwrap(), "frame 2");
        let zero = config.render(5, 0, Some(&cache)).unwrap();
        assert_same(&zero, &config.render(5, 0, None).unwrap(), "frame 0");
        assert!(zero.frame.color.as_raw() != two.frame.color.as_raw(), "the noise is drawn per frame");
        assert_same(&two, &config.render(5, 2, Some(&cache)).unwrap(), "frame 2 again");
        assert_eq!(cache.entries.lock().unwrap().len(), 1, "one trace for the three frames");
    }

    /// Only the sheet with `static_scene` builds the same scene for every frame index, and only it
    /// has a cache key; the key changes with the seed and with any knob.
    #[test]
    fn only_the_static_sheet_keeps_its_scene_across_frames() {
        let cases = [
            (CellKind::Labware, vec![]),
            (CellKind::Door, vec![]),
            (CellKind::Door, knobs(&[("jitter_m", "0")])),
            (CellKind::Belt, vec![]),
            (CellKind::Sheet, knobs(&[("static_scene", "false")])),
            (CellKind::Sheet, vec![]),
        ];
        for (cell, overrides) in cases {
            let config = CellConfig::new(cell, &overrides).unwrap();
            let a = format!("{:?}", config.scene(3, 0).unwrap());
            let b = format!("{:?}", config.scene(3, 4).unwrap());
            let key = config.static_key(3).unwrap();
            assert_eq!(a == b, key.is_some(), "{cell} {overrides:?}");
        }
        let key = |seed, overrides: &[(&str, &str)]| {
            CellConfig::new(CellKind::Sheet, &knobs(overrides)).unwrap().static_key(seed).unwrap()
        };
        assert_ne!(key(3, &[]), key(4, &[]));
        assert_ne!(key(3, &[]), key(3, &[("tilt_deg", "20")]));
        assert_eq!(key(3, &[]), key(3, &[("tilt_deg", "0")]), "knobs at their defaults name the same scene");
    }

    /// The least recently used trace goes first when the budget is full; one larger than the
    /// budget is not kept.
    #[test]
    fn the_cache_keeps_the_most_recent_traces_within_its_budget() {
        let config = CellConfig::new(CellKind::Sheet, &[]).unwrap();
        let traced = config.scene(1, 0).unwrap().trace().unwrap();
        let bytes = traced.bytes();
        let cache = TraceCache::new(bytes * 3 / 2);
        let mut traced = Some(traced);
        let one = cache.get_or_trace("one".into(), || traced.take().ok_or(SimError::InvalidScene("twice".into())));
        let one = one.unwrap();
        let again = cache.get_or_trace("one".into(), || Err(SimError::InvalidScene("traced twice".into()))).unwrap();
        assert!(Arc::ptr_eq(&one, &again));
        drop(again);
        cache.get_or_trace("two".into(), || config.scene(2, 0).unwrap().trace()).unwrap();
        let keys: Vec<String> = cache.entries.lock().unwrap().iter().map(|(k, _)| k.clone()).collect();
        assert_eq!(keys, ["two"]);
        let tiny = TraceCache::new(bytes - 1);
        tiny.get_or_trace("one".into(), || Ok(Arc::into_inner(one).expect("one owner left"))).unwrap();
        assert!(tiny.entries.lock().unwrap().is_empty());
    }

    /// The noise of a frame depends on its seed only, not on how many threads draw it, and a
    /// trace made for frame 0 gives frame 3 as traced afresh.
    #[test]
    fn frames_are_the_same_on_any_number_of_threads() {
        let config = CellConfig::new(CellKind::Sheet, &[]).unwrap();
        let pool = |n| rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
        let traced = config.scene(8, 0).unwrap().trace().unwrap();
        let seed = frame_seed(8, CellKind::Sheet, 3);
        let one = pool(1).install(|| traced.draw(seed, 3).unwrap());
        let three = pool(3).install(|| traced.draw(seed, 3).unwrap());
        assert_same(&one, &three, "1 vs 3 threads");
        assert_same(&one, &config.render(8, 3, None).unwrap(), "traced at frame 0 vs at frame 3");
    }
}
