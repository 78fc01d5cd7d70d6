//! Seed 002: shaver handles dropped on a flat belt under a top-down 2D camera (Tsarouchi et al.
//! 2016: the POI height per stable pose comes from the CAD, the pose from blue-band contrast).
//!
//! Base frame: on the belt's top surface under the camera, x along the belt, y across, z up.
//!
//! The handle is a procedural triangle mesh ([`shaver_mesh`]), 125 mm long: a grip (17 × 11 mm
//! section, rounded back, flatter front) over 10–75 mm, a waisted neck and a smaller head. A blue
//! rubber band covers the back and upper sides of the grip (20–65 mm). Object frame: origin on the
//! handle's axis at mid-length, x towards the head, z out of the back (the band side), y = z × x.
//! Because every extreme of the section lies on the grip, each stable pose rests on a line along
//! the grip, as the paper's three poses (Fig. 5b):
//!
//! | pose | lying on | band seen from above | axis (and POI) height |
//! | --- | --- | --- | --- |
//! | `back_up` (1) | its front | all of it | 4.5 mm |
//! | `side` (2) | a side (±) | the upper side, ≈ 60 % | 8.5 mm |
//! | `back_down` (3) | its back | slivers at the edges | 6.5 mm |
//!
//! `poi` is the grasp point: on the axis at the middle of the band (x = −20.0 mm in the object
//! frame); `height_m` is its height above the belt in the object's pose, as the paper reads it from
//! the CAD. `poi_top` is the surface point above it seen by the camera.
//!
//! The CAD of the handle: [`write_shaver`] writes the rendered mesh as `shaver.stl` (millimetres)
//! and its catalog entry `shaver.json` ([`ShaverEntry`]: the POI and the band in the object frame)
//! into the scene folder. Its stable poses (`sightline-cad`, test `shaver_cad`) are not quite the
//! three above: each line the simulator rests the handle on is a hull edge between two facets of
//! the 36-sided section, and the part settles on a facet beside it, rolled 1.5° (`back_up`), 3.7°
//! or 5.3° (`side`, towards the back or the front) or 2.2° (`back_down`), with its POI at 4.4985,
//! 8.4823 or 8.4633, and 6.4954 mm: within 0.04 mm of the table's.
//!
//! Placement: uniform in the camera's view (minus a margin) with a random yaw; footprints (convex
//! hulls of the posed mesh seen from above) never overlap, so objects never interpenetrate; with
//! `touching`, half the objects are pushed against a placed one until their hulls are ≤ 0.5 mm
//! apart.

use super::{CellScene, GtItem, check_range, frame_seed, look_at};
use crate::desc::{Light, Material, MeshSource, SceneDesc, Shape, TextureDesc};
use crate::sensor::color::ColorSensor;
use crate::{CameraDesc, CellKind, SimError};
use nalgebra::UnitQuaternion;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sightline_cad::{Mesh, convex_hull_2d};
use sightline_geometry::{PinholeCamera, Point3, RigidTransform, Vector3};
use sightline_scene::GtObject;

/// The stable poses, in the paper's order.
pub const SHAVER_POSES: [&str; 3] = ["back_up", "side", "back_down"];

/// Knobs of the belt cell (all settable by name as `key=value`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BeltConfig {
    /// Number of shaver handles.
    pub count: u32,
    /// Poses allowed (drawn uniformly), or one per object in order when `count` are given.
    pub poses: Vec<String>,
    /// Let half the objects touch a neighbour (never interpenetrating).
    pub touching: bool,
    /// `N` (diffuse lamp bank), `dim`, or `glare` (a bare lamp beside the camera: highlights).
    pub lighting: String,
    /// Camera height above the belt, metres.
    pub camera_height_m: f64,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// Image width, pixels.
    pub image_width_px: u32,
    /// Image height, pixels.
    pub image_height_px: u32,
    /// Keep-out margin at the image border, metres on the belt.
    pub margin_m: f64,
    /// Color exposure.
    pub exposure: f64,
    /// Sensor noise on or off.
    pub noise: bool,
    /// Optical blur σ, pixels.
    pub blur_px: f64,
}

impl Default for BeltConfig {
    fn default() -> Self {
        Self {
            count: 6,
            poses: Vec::new(),
            touching: true,
            lighting: "N".into(),
            camera_height_m: 0.8,
            hfov_deg: 40.0,
            image_width_px: 1280,
            image_height_px: 960,
            margin_m: 0.02,
            exposure: 1.2,
            noise: true,
            blur_px: 0.6,
        }
    }
}

/// Handle length and grip half-extents (half width, back, front), metres.
const LENGTH: f64 = 0.125;
const GRIP: [f64; 3] = [0.0085, 0.0065, 0.0045];
/// Band along the handle (from the butt end), metres, and how far down the sides it wraps (sin φ).
const BAND: [f64; 2] = [0.020, 0.065];
const BAND_SIN_MIN: f64 = -0.35;

impl BeltConfig {
    /// The defaults with `key=value` overrides applied and checked.
    pub fn from_overrides(overrides: &[(String, String)]) -> Result<Self, SimError> {
        let config: Self = crate::knobs::apply("belt", &Self::default(), overrides)?;
        config.validate()?;
        Ok(config)
    }

    /// Checks every knob's range.
    pub fn validate(&self) -> Result<(), SimError> {
        if !(1..=40).contains(&self.count) {
            return Err(SimError::bad("count", self.count, "expected 1–40 objects"));
        }
        if let Some(p) = self.poses.iter().find(|p| !SHAVER_POSES.contains(&p.as_str())) {
            return Err(SimError::bad("poses", p, "expected back_up, side or back_down"));
        }
        if !["N", "dim", "glare"].contains(&self.lighting.as_str()) {
            return Err(SimError::bad("lighting", &self.lighting, "expected N, dim or glare"));
        }
        check_range("camera_height_m", self.camera_height_m, 0.3, 2.5)?;
        check_range("hfov_deg", self.hfov_deg, 10.0, 90.0)?;
        for (key, v) in [("image_width_px", self.image_width_px), ("image_height_px", self.image_height_px)] {
            if !(16..=4096).contains(&v) {
                return Err(SimError::bad(key, v, "expected 16–4096 pixels"));
            }
        }
        check_range("margin_m", self.margin_m, 0.0, 0.2)?;
        check_range("exposure", self.exposure, 0.01, 100.0)?;
        check_range("blur_px", self.blur_px, 0.0, 10.0)?;
        Ok(())
    }

    /// The top-down color camera.
    fn camera(&self) -> Result<CameraDesc, SimError> {
        let (w, h) = (self.image_width_px, self.image_height_px);
        let vfov = 2.0 * ((0.5 * self.hfov_deg).to_radians().tan() * h as f64 / w as f64).atan().to_degrees();
        let eye = Point3::new(0.0, 0.0, self.camera_height_m);
        Ok(camera_2d(PinholeCamera::from_fov(w, h, self.hfov_deg, vfov), look_at(eye, Point3::origin(), Vector3::x())?))
    }

    pub(crate) fn scene(&self, seed: u64, frame_index: usize) -> Result<CellScene, SimError> {
        let fseed = frame_seed(seed, CellKind::Belt, frame_index);
        let mut rng = ChaCha8Rng::seed_from_u64(fseed);
        let color = self.camera()?;
        let intr = color.intrinsics;
        // Placement region: the view's footprint on the belt, minus the margin and a half length
        // (image columns run along world −y, rows along world −x).
        let hx = (self.camera_height_m * intr.cy / intr.fy - self.margin_m - LENGTH / 2.0).max(0.0);
        let hy = (self.camera_height_m * intr.cx / intr.fx - self.margin_m - LENGTH / 2.0).max(0.0);
        let (vertices, body_tris, band_tris) = shaver_mesh();
        let mut d = SceneDesc { background: [0.1, 0.1, 0.1], ..Default::default() };
        let belt = d.add_material(Material::matte([0.07, 0.08, 0.075]).with_ir(0.1).with_texture(TextureDesc::Grain {
            seed: 31,
            texels_u: 256,
            texels_v: 256,
            contrast: 0.25,
        }));
        d.add(
            Shape::Box { size: [4.0, 1.2, 0.01] },
            belt,
            RigidTransform::from_translation(Vector3::new(0.0, 0.0, -0.005)),
        );
        let body = d.add_material(Material::glossy([0.80, 0.80, 0.82], 0.08, 40.0));
        let band = d.add_material(Material::glossy(BAND_ALBEDO.map(|c| c as f32), 0.05, 15.0));
        let mut placed: Vec<Vec<[f64; 2]>> = Vec::new();
        let mut items = Vec::new();
        let camera_from_world = color.world_from_camera.inverse();
        let pixel = |p: &Point3| intr.project(&camera_from_world.transform_point(p));
        for k in 0..self.count as usize {
            let pose = if self.poses.len() == self.count as usize {
                self.poses[k].clone()
            } else if self.poses.is_empty() {
                SHAVER_POSES[rng.random_range(0..3)].to_string()
            } else {
                self.poses[rng.random_range(0..self.poses.len())].clone()
            };
            let roll_sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            let (roll, lift) = match pose.as_str() {
                "back_up" => (0.0, GRIP[2]),
                "side" => (roll_sign * std::f64::consts::FRAC_PI_2, GRIP[0]),
                _ => (std::f64::consts::PI, GRIP[1]),
            };
            let yaw: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
                * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll);
            let flat: Vec<[f64; 2]> = vertices
                .iter()
                .map(|v| {
                    let p = rotation * Vector3::new(v[0], v[1], v[2]);
                    [p.x, p.y]
                })
                .collect();
            let hull: Vec<[f64; 2]> = convex_hull_2d(&flat).into_iter().map(|i| flat[i]).collect();
            let at = |c: [f64; 2]| hull.iter().map(|p| [p[0] + c[0], p[1] + c[1]]).collect::<Vec<_>>();
            let free = |c: [f64; 2]| placed.iter().all(|q| !overlap(&at(c), q));
            let inside = |c: [f64; 2]| c[0].abs() <= hx && c[1].abs() <= hy;
            let mut centre = None;
            if self.touching && !placed.is_empty() && rng.random_bool(0.5) {
                // Push towards a placed object from a random side until the hulls nearly touch
                // (a few tries: near the border many directions leave the view).
                for _ in 0..12 {
                    let other = &placed[rng.random_range(0..placed.len())];
                    let oc = centroid(other);
                    let a: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                    let dir = [a.cos(), a.sin()];
                    let (mut near, mut far) = (0.0, 0.16);
                    let pos = |s: f64| [oc[0] + dir[0] * s, oc[1] + dir[1] * s];
                    if !free(pos(far)) {
                        continue;
                    }
                    while far - near > 0.0005 {
                        let mid = 0.5 * (near + far);
                        if free(pos(mid)) { far = mid } else { near = mid }
                    }
                    if inside(pos(far)) {
                        centre = Some(pos(far));
                        break;
                    }
                }
            }
            if centre.is_none() {
                for _ in 0..400 {
                    let c = [rng.random_range(-hx..=hx), rng.random_range(-hy..=hy)];
                    if free(c) {
                        centre = Some(c);
                        break;
                    }
                }
            }
            let Some(c) = centre else {
                return Err(SimError::bad(
                    "count",
                    self.count,
                    format!(
                        "placed only {k} shavers without overlap in the view; lower count or raise camera_height_m"
                    ),
                ));
            };
            placed.push(at(c));
            let base_from_object = RigidTransform::from_parts(rotation, Vector3::new(c[0], c[1], lift));
            let source =
                |tris: &[[u32; 3]]| MeshSource::Inline { vertices: vertices.clone(), triangles: tris.to_vec() };
            let tag = format!("shaver {}", k + 1);
            d.add_tagged(Shape::Mesh { source: source(&body_tris), scale: 1.0 }, body, base_from_object, tag.clone());
            d.add_tagged(Shape::Mesh { source: source(&band_tris), scale: 1.0 }, band, base_from_object, tag);

            let poi = base_from_object.transform_point(&poi_in_object());
            let poi_top = Point3::new(poi.x, poi.y, top_height(roll));
            let mut gt = GtObject::new(k as u32 + 1, "shaver", base_from_object);
            gt.state = Some(pose.clone());
            let index = SHAVER_POSES.iter().position(|p| *p == pose).map_or(0, |i| i + 1);
            gt.attributes.insert("pose_index".into(), serde_json::json!(index));
            gt.attributes.insert("height_m".into(), serde_json::json!(poi.z));
            gt.attributes.insert("length_m".into(), serde_json::json!(LENGTH));
            // Orientation of the major axis from the image x axis, counter-clockwise as displayed,
            // in (−90°, 90°] (MATLAB regionprops), and the heading towards the head in [0°, 360°).
            let tail = base_from_object.transform_point(&Point3::new(-LENGTH / 2.0, 0.0, 0.0));
            let head = base_from_object.transform_point(&Point3::new(LENGTH / 2.0, 0.0, 0.0));
            if let (Some(a), Some(b)) = (pixel(&tail), pixel(&head)) {
                let heading = (-(b.y - a.y)).atan2(b.x - a.x).to_degrees().rem_euclid(360.0);
                let mut orientation = heading;
                while orientation > 90.0 {
                    orientation -= 180.0;
                }
                while orientation <= -90.0 {
                    orientation += 180.0;
                }
                gt.attributes.insert("orientation_deg".into(), serde_json::json!(orientation));
                gt.attributes.insert("heading_deg".into(), serde_json::json!(heading));
            }
            let mut item = GtItem::new(gt);
            item.points.insert("poi".into(), poi);
            item.points.insert("poi_top".into(), poi_top);
            item.points.insert("centre".into(), base_from_object.transform_point(&Point3::origin()));
            item.points.insert("head".into(), head);
            item.points.insert("tail".into(), tail);
            items.push(item);
        }

        // Touching: hulls within 1 mm of another's.
        for (k, item) in items.iter_mut().enumerate() {
            let touching = placed.iter().enumerate().any(|(j, q)| j != k && hull_distance_below(&placed[k], q, 0.001));
            item.gt.attributes.insert("touching".into(), serde_json::json!(touching));
        }
        match self.lighting.as_str() {
            "dim" => d.lights.push(Light::Ambient { irradiance: [0.15, 0.15, 0.15] }),
            "glare" => {
                d.lights.push(Light::Ambient { irradiance: [0.25, 0.25, 0.25] });
                d.lights.push(Light::Point {
                    position: Point3::new(0.05, 0.1, self.camera_height_m - 0.02),
                    intensity: [0.45, 0.45, 0.43],
                    shadows: true,
                });
            }
            _ => d.lights.push(Light::Ambient { irradiance: [0.35, 0.35, 0.35] }),
        }
        if self.lighting != "glare" {
            let e = if self.lighting == "dim" { 0.2 } else { 0.5 };
            d.lights.push(Light::Directional {
                direction: Vector3::new(0.15, 0.1, -1.0),
                irradiance: [e, e, e * 0.97],
                shadows: true,
            });
        }
        let sensor = ColorSensor {
            exposure: self.exposure as f32,
            noise: self.noise,
            blur_px: self.blur_px as f32,
            ..ColorSensor::default()
        };
        Ok(CellScene { desc: d, color, sensor, depth: None, items })
    }
}

/// A 2D color camera (no depth) with the given intrinsics and pose.
pub(crate) fn camera_2d(intrinsics: PinholeCamera, world_from_camera: RigidTransform) -> CameraDesc {
    CameraDesc { intrinsics, world_from_camera }
}

/// The grasp point in the object frame: on the axis at the middle of the band (x = −20.0 mm).
fn poi_in_object() -> Point3 {
    Point3::new(0.5 * (BAND[0] + BAND[1]) - LENGTH / 2.0, 0.0, 0.0)
}

/// The shaver handle's catalog entry: what `sim belt` writes as `shaver.json` beside
/// `shaver.stl`, in the STL's object frame and units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShaverEntry {
    /// Object name, as in the ground truth (`shaver`).
    pub name: String,
    /// The mesh file, relative to this entry.
    pub stl: String,
    /// Length unit of the mesh and of every figure here (`mm`).
    pub units: String,
    /// Point of interest (grasp point), object frame.
    pub poi: [f64; 3],
    /// Length along the object's x axis.
    pub length: f64,
    /// The blue band.
    pub band: BandEntry,
}

/// Where the band lies on the handle, object frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BandEntry {
    /// Extent along x, `[from, to]`.
    pub x: [f64; 2],
    /// Part of the section covered: angles φ about x (from +y towards +z, the back) with
    /// sin φ above this value: the back and the upper sides.
    pub sin_phi_min: f64,
    /// Albedo, linear RGB in 0–1, as rendered.
    pub albedo_linear_rgb: [f64; 3],
}

/// Linear RGB albedo of the band (a blue rubber).
const BAND_ALBEDO: [f64; 3] = [0.04, 0.16, 0.62];

/// The handle's mesh as rendered (body and band triangles together), object frame, millimetres.
pub fn shaver_cad_mesh() -> Result<Mesh, SimError> {
    let (vertices, body, band) = shaver_mesh();
    let vertices = vertices.iter().map(|v| Point3::new(v[0], v[1], v[2]) * 1000.0).collect();
    Ok(Mesh::new("the simulator's shaver", vertices, [body, band].concat())?)
}

/// The handle's catalog entry, millimetres.
pub fn shaver_entry() -> ShaverEntry {
    let mm = |m: f64| m * 1000.0;
    let poi = poi_in_object();
    ShaverEntry {
        name: "shaver".into(),
        stl: "shaver.stl".into(),
        units: "mm".into(),
        poi: [mm(poi.x), mm(poi.y), mm(poi.z)],
        length: mm(LENGTH),
        band: BandEntry {
            x: BAND.map(|x| mm(x - LENGTH / 2.0)),
            sin_phi_min: BAND_SIN_MIN,
            albedo_linear_rgb: BAND_ALBEDO,
        },
    }
}

/// Writes `shaver.stl` and `shaver.json` ([`shaver_entry`]) into `dir`.
pub fn write_shaver(dir: &std::path::Path) -> Result<(), SimError> {
    let entry = shaver_entry();
    shaver_cad_mesh()?.write_stl(&dir.join(&entry.stl))?;
    let path = dir.join("shaver.json");
    let text = serde_json::to_string_pretty(&entry).map_err(|e| SimError::InvalidScene(e.to_string()))?;
    std::fs::write(&path, text + "\n").map_err(|source| SimError::Io { action: "writing", path, source })
}

/// Height of the upper surface above the belt at the POI after rolling by `roll` about the
/// handle's axis: the section's full height on its front or back, its width on a side.
fn top_height(roll: f64) -> f64 {
    let [a, back, front] = GRIP;
    if (roll.abs() - std::f64::consts::FRAC_PI_2).abs() < 1e-9 { 2.0 * a } else { back + front }
}

/// Half extents (half width, back, front) of the section at `x` from the butt end.
fn section(x: f64) -> [f64; 3] {
    let smooth = |t: f64| {
        let t = t.clamp(0.0, 1.0);
        t * t * (3.0 - 2.0 * t)
    };
    let neck = [0.0050, 0.0042, 0.0030];
    let head = [0.0075, 0.0040, 0.0030];
    let mut s = if x < 0.075 {
        GRIP
    } else if x < 0.085 {
        let t = smooth((x - 0.075) / 0.010);
        [0, 1, 2].map(|k| GRIP[k] + (neck[k] - GRIP[k]) * t)
    } else if x < 0.097 {
        let t = smooth((x - 0.085) / 0.012);
        [0, 1, 2].map(|k| neck[k] + (head[k] - neck[k]) * t)
    } else {
        head
    };
    // Rounded ends.
    let end = |u: f64| (1.0 - (1.0 - u.clamp(0.0, 1.0)).powi(2)).sqrt();
    let f = end(x / 0.010).min(end((LENGTH - x) / 0.006));
    for v in &mut s {
        *v *= f.max(0.05);
    }
    s
}

/// Vertices, body triangles, band triangles.
pub(crate) type ShaverMesh = (Vec<[f64; 3]>, Vec<[u32; 3]>, Vec<[u32; 3]>);

/// The shaver handle in its object frame: vertices, body triangles, band triangles (sharing the
/// vertices). Rings of a superellipse section (exponent 2.5) along x, closed by end-cap fans.
pub(crate) fn shaver_mesh() -> ShaverMesh {
    let (rings, around) = (64usize, 36usize);
    let xs: Vec<f64> = (0..rings)
        .map(|i| {
            // Denser near the rounded ends.
            let u = i as f64 / (rings - 1) as f64;
            LENGTH * (0.5 - 0.5 * (std::f64::consts::PI * u).cos())
        })
        .collect();
    let expo = 2.0 / 2.5;
    let sgnpow = |v: f64| v.signum() * v.abs().powf(expo);
    let mut vertices = Vec::with_capacity(rings * around + 2);
    for &x in &xs {
        let [a, back, front] = section(x);
        for j in 0..around {
            let phi = j as f64 / around as f64 * std::f64::consts::TAU;
            let (c, s) = (phi.cos(), phi.sin());
            let b = if s >= 0.0 { back } else { front };
            vertices.push([x - LENGTH / 2.0, a * sgnpow(c), b * sgnpow(s)]);
        }
    }
    let tail = vertices.len() as u32;
    vertices.push([-LENGTH / 2.0, 0.0, 0.0]);
    let head = vertices.len() as u32;
    vertices.push([LENGTH / 2.0, 0.0, 0.0]);
    let (mut body, mut band) = (Vec::new(), Vec::new());
    let idx = |i: usize, j: usize| (i * around + j % around) as u32;
    for i in 0..rings - 1 {
        for j in 0..around {
            // Counter-clockwise seen from outside: φ runs from +y to +z (right-handed about +x).
            let quad = [[idx(i, j), idx(i, j + 1), idx(i + 1, j)], [idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j)]];
            let x = 0.5 * (xs[i] + xs[i + 1]);
            let phi = (j as f64 + 0.5) / around as f64 * std::f64::consts::TAU;
            let in_band = (BAND[0]..=BAND[1]).contains(&x) && phi.sin() > BAND_SIN_MIN;
            (if in_band { &mut band } else { &mut body }).extend(quad);
        }
    }
    for j in 0..around {
        body.push([tail, idx(0, j + 1), idx(0, j)]);
        body.push([head, idx(rings - 1, j), idx(rings - 1, j + 1)]);
    }
    (vertices, body, band)
}

/// Mean of a polygon's vertices.
fn centroid(poly: &[[f64; 2]]) -> [f64; 2] {
    let n = poly.len().max(1) as f64;
    let (x, y) = poly.iter().fold((0.0, 0.0), |(x, y), p| (x + p[0], y + p[1]));
    [x / n, y / n]
}

/// Separating-axis test of two convex polygons (touching counts as not overlapping).
fn overlap(a: &[[f64; 2]], b: &[[f64; 2]]) -> bool {
    !separated_by(a, b, 0.0) && !separated_by(b, a, 0.0)
}

/// True when the hulls are closer than `gap` (but not overlapping) — they touch.
fn hull_distance_below(a: &[[f64; 2]], b: &[[f64; 2]], gap: f64) -> bool {
    !separated_by(a, b, gap) && !separated_by(b, a, gap)
}

/// True when an edge normal of `a` separates the polygons by more than `gap`.
fn separated_by(a: &[[f64; 2]], b: &[[f64; 2]], gap: f64) -> bool {
    (0..a.len()).any(|i| {
        let (p, q) = (a[i], a[(i + 1) % a.len()]);
        let n = [q[1] - p[1], p[0] - q[0]];
        let len = (n[0] * n[0] + n[1] * n[1]).sqrt();
        if len < 1e-15 {
            return false;
        }
        let proj = |v: &[f64; 2]| (v[0] * n[0] + v[1] * n[1]) / len;
        let max_a = a.iter().map(proj).fold(f64::NEG_INFINITY, f64::max);
        let min_b = b.iter().map(proj).fold(f64::INFINITY, f64::min);
        min_b - max_a > gap
    })
}
