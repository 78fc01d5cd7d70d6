//! Analytic synthetic sheets for tests and the Table 1 evaluation, independent of the full
//! simulator: the sheet plane `z = 0` with a hole per part, support slats (their tips
//! `slat_depth_m` below the sheet every `slat_spacing_m` along x), a floor far below, and each
//! part as a planar rectangle or disc — in place (`aligned`), turned by its tilt about an axis
//! through its centre lying in the sheet plane (`tilted`), lying `fallen_depth_m` below the sheet
//! (`fallen`) or missing (`absent`). Depth is ray-cast exactly through the [`PinholeCamera`]
//! (Eq. 2 inverted) and then degraded like a Kinect v1, following sightline-sim's `kinect_v1`
//! model: axial σ_z = 0.0012 + 0.0019 (z − 0.4)² m (Nguyen et al. 2012) *including* the Eq. 1
//! quantisation, half of the noise variance a smooth field bilinear over an 8-pixel lattice (the
//! 9×9 correlation window), rounding to 11-bit disparity through Eq. 1, valid 0.8–4 m, 0.2 %
//! random dropout. Every draw comes from ChaCha8 streams seeded by `(seed, frame, row)`.

use super::analysis::PartState;
use super::layout::{Layout, Part, PartShape};
use crate::TaskError;
use nalgebra::{Point3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use sightline_geometry::depth::DepthRange;
use sightline_geometry::{DepthEncoding, DepthImage, PinholeCamera, RigidTransform};
use sightline_scene::{CameraRig, Frame, GtObject};

/// One part of a synthetic sheet with its true state.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthPart {
    /// The part as the layout knows it.
    pub part: Part,
    /// True state (`aligned`, `tilted`, `fallen`, `absent`).
    pub state: PartState,
    /// True tilt against the sheet, degrees.
    pub tilt_deg: f64,
    /// Direction the part slopes down to, degrees from base x.
    pub tilt_direction_deg: f64,
}

impl SynthPart {
    fn normal(&self) -> Vector3<f64> {
        let (t, p) = (self.tilt_deg.to_radians(), self.tilt_direction_deg.to_radians());
        Vector3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
    }

    fn rotation(&self) -> UnitQuaternion<f64> {
        let p = self.tilt_direction_deg.to_radians();
        let axis = nalgebra::Unit::new_normalize(Vector3::new(-p.sin(), p.cos(), 0.0));
        UnitQuaternion::from_axis_angle(&axis, self.tilt_deg.to_radians())
    }
}

/// Kinect v1 degradation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinectNoise {
    /// False renders exact depth.
    pub enabled: bool,
    /// Share of the noise variance in the smooth field.
    pub correlated_fraction: f64,
    /// Lattice spacing of the smooth field, pixels.
    pub lattice_px: u32,
    /// Random dropout probability.
    pub dropout: f64,
}

impl Default for KinectNoise {
    fn default() -> Self {
        Self { enabled: true, correlated_fraction: 0.5, lattice_px: 8, dropout: 0.002 }
    }
}

/// A synthetic laser-cut sheet seen by one depth camera.
#[derive(Debug, Clone)]
pub struct SynthSheet {
    /// The depth camera (Kinect v1: 640×480, 57°×43°).
    pub camera: PinholeCamera,
    /// `base_from_camera`.
    pub base_from_camera: RigidTransform,
    /// Parts with their true states.
    pub parts: Vec<SynthPart>,
    /// Sheet extent `([x_min, y_min], [x_max, y_max])`, metres.
    pub sheet_bounds: ([f64; 2], [f64; 2]),
    /// Sensor degradation.
    pub noise: KinectNoise,
    /// Slat pitch along x, metres.
    pub slat_spacing_m: f64,
    /// Slat tip width, metres.
    pub slat_width_m: f64,
    /// Slat tips below the sheet, metres.
    pub slat_depth_m: f64,
    /// Where fallen parts lie below the sheet, metres.
    pub fallen_depth_m: f64,
    /// Floor below the sheet, metres (outside the default ROI).
    pub floor_depth_m: f64,
}

/// Kinect v1 depth camera: 640×480, 57° × 43°.
pub fn kinect_v1_camera() -> PinholeCamera {
    PinholeCamera::from_fov(640, 480, 57.0, 43.0)
}

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

impl SynthSheet {
    /// A sheet with default slats, floor and Kinect noise.
    pub fn new(camera: PinholeCamera, base_from_camera: RigidTransform, parts: Vec<SynthPart>) -> Self {
        let layout_bounds = bounds(&parts);
        Self {
            camera,
            base_from_camera,
            parts,
            sheet_bounds: (
                [layout_bounds.0[0] - 0.1, layout_bounds.0[1] - 0.1],
                [layout_bounds.1[0] + 0.1, layout_bounds.1[1] + 0.1],
            ),
            noise: KinectNoise::default(),
            slat_spacing_m: 0.05,
            slat_width_m: 0.003,
            slat_depth_m: 0.003,
            fallen_depth_m: 0.12,
            floor_depth_m: 0.5,
        }
    }

    /// Seed 003 Table 1: four tilted square parts of side `size_m` (true tilts 20°, 25°, 22°,
    /// 21°) at 1.0, 1.23, 1.47 and 1.7 m from a Kinect 0.9 m above the sheet looking obliquely.
    pub fn table1(size_m: f64) -> Result<Self, TaskError> {
        let camera = kinect_v1_camera();
        let eye = Point3::new(0.0, 0.0, 0.9);
        let base_from_camera = RigidTransform::look_at(eye, Point3::new(0.0, 0.95, 0.0), Vector3::z())?;
        let tilts = [20.0, 25.0, 22.0, 21.0];
        let directions = [0.0, 90.0, 200.0, 315.0];
        let parts = TABLE1_DISTANCES_M
            .iter()
            .enumerate()
            .map(|(i, &d)| SynthPart {
                part: Part {
                    id: i as u32 + 1,
                    x_m: 0.0,
                    y_m: (d * d - 0.81f64).sqrt(),
                    shape: PartShape::Rectangle,
                    width_m: size_m,
                    height_m: size_m,
                    outline_m: Vec::new(),
                },
                state: PartState::Tilted,
                tilt_deg: tilts[i],
                tilt_direction_deg: directions[i],
            })
            .collect();
        Ok(Self::new(camera, base_from_camera, parts))
    }

    /// A random sheet of `cols × rows` parts on a 0.22 m grid (rectangles and discs of 0.09–0.15
    /// m), states drawn 40 % aligned (0–2°), 30 % tilted (9–30°), 15 % fallen, 15 % absent, seen
    /// by a Kinect 1.25 m above the sheet centre, slightly oblique. Ids start at `first_id`.
    pub fn random(seed: u64, cols: usize, rows: usize, first_id: u32) -> Result<Self, TaskError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let pitch = 0.22;
        let mut parts = Vec::with_capacity(cols * rows);
        for r in 0..rows {
            for c in 0..cols {
                let size = rng.random_range(0.09..0.15);
                let circle = rng.random_bool(0.3);
                let x = (c as f64 - (cols as f64 - 1.0) / 2.0) * pitch;
                let y = (r as f64 - (rows as f64 - 1.0) / 2.0) * pitch;
                let draw: f64 = rng.random_range(0.0..1.0);
                let (state, tilt) = if draw < 0.4 {
                    (PartState::Aligned, rng.random_range(0.0..2.0))
                } else if draw < 0.7 {
                    (PartState::Tilted, rng.random_range(9.0..30.0))
                } else if draw < 0.85 {
                    (PartState::Fallen, rng.random_range(0.0..15.0))
                } else {
                    (PartState::Absent, 0.0)
                };
                parts.push(SynthPart {
                    part: Part {
                        id: first_id + parts.len() as u32,
                        x_m: x,
                        y_m: y,
                        shape: if circle { PartShape::Circle } else { PartShape::Rectangle },
                        width_m: size,
                        height_m: if circle { size } else { size * rng.random_range(0.8..1.0) },
                        outline_m: Vec::new(),
                    },
                    state,
                    tilt_deg: tilt,
                    tilt_direction_deg: rng.random_range(0.0..360.0),
                });
            }
        }
        let eye = Point3::new(0.05, -0.35, 1.25);
        let base_from_camera = RigidTransform::look_at(eye, Point3::new(0.0, 0.0, 0.0), Vector3::y())?;
        Ok(Self::new(kinect_v1_camera(), base_from_camera, parts))
    }

    /// The layout the cutting job would give.
    pub fn layout(&self) -> Result<Layout, TaskError> {
        let mut layout = Layout::new(self.parts.iter().map(|p| p.part.clone()).collect())?;
        layout.source = "synthetic sheet".into();
        Ok(layout)
    }

    /// Ground truth as the simulator writes it (class `part`, state, tilt, `part_centre`).
    pub fn ground_truth(&self) -> Vec<GtObject> {
        self.parts
            .iter()
            .map(|p| {
                let z = match p.state {
                    PartState::Fallen => -self.fallen_depth_m,
                    _ => 0.0,
                };
                let centre = Vector3::new(p.part.x_m, p.part.y_m, z);
                let mut gt = GtObject::new(p.part.id, "part", RigidTransform::from_parts(p.rotation(), centre));
                gt.state = Some(p.state.name().to_string());
                gt.tilt_deg = Some(p.tilt_deg);
                gt.points_of_interest.insert("part_centre".into(), [centre.x, centre.y, centre.z]);
                gt
            })
            .collect()
    }

    /// Distance from the camera to each part's centre, metres.
    pub fn distance_m(&self, index: usize) -> f64 {
        let eye = self.base_from_camera.translation();
        let p = &self.parts[index].part;
        (Vector3::new(p.x_m, p.y_m, 0.0) - eye).norm()
    }

    /// Renders the depth of frame `frame` of noise stream `seed`.
    pub fn render_depth(&self, seed: u64, frame: usize) -> Result<DepthImage, TaskError> {
        let cam = self.camera;
        let (w, h) = (cam.width as usize, cam.height as usize);
        let rot = self.base_from_camera.rotation_matrix();
        let eye = self.base_from_camera.translation();
        let stream = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (frame as u64).wrapping_mul(0xD1B5_4A32_D192_ED03);
        // Smooth field on a lattice.
        let lattice = self.noise.lattice_px.max(1) as usize;
        let (lw, lh) = (w / lattice + 2, h / lattice + 2);
        let mut field_rng = ChaCha8Rng::seed_from_u64(stream ^ 0xF1E1D);
        let field: Vec<f64> = (0..lw * lh).map(|_| gaussian(&mut field_rng)).collect();
        let rotations: Vec<(UnitQuaternion<f64>, Vector3<f64>)> =
            self.parts.iter().map(|p| (p.rotation(), p.normal())).collect();
        let encoding = DepthEncoding::KinectV1Raw;
        let range = DepthRange::KINECT_V1;
        let mut out = vec![f32::NAN; w * h];
        out.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
            let mut rng = ChaCha8Rng::seed_from_u64(stream ^ (v as u64 + 1).wrapping_mul(0xA076_1D64_78BD_642F));
            for (u, value) in row.iter_mut().enumerate() {
                let (xn, yn) = cam.normalized(&sightline_geometry::Pixel::new(u as f64, v as f64));
                let d = rot * Vector3::new(xn, yn, 1.0);
                let Some(z) = self.trace(&eye, &d, &rotations) else { continue };
                let mut z = z;
                if self.noise.enabled {
                    let sigma = 0.0012 + 0.0019 * (z - 0.4).powi(2);
                    let step = 0.1236 / 2842.5 * (1.0 + (z / 0.1236).powi(2));
                    let pre = (sigma * sigma - step * step / 12.0).max(0.0).sqrt();
                    let c = self.noise.correlated_fraction.clamp(0.0, 1.0);
                    let (fx, fy) = (u as f64 / lattice as f64, v as f64 / lattice as f64);
                    let (ix, iy) = (fx as usize, fy as usize);
                    let (ax, ay) = (fx - ix as f64, fy - iy as f64);
                    let at = |x: usize, y: usize| field[y * lw + x];
                    let smooth = (1.0 - ay) * ((1.0 - ax) * at(ix, iy) + ax * at(ix + 1, iy))
                        + ay * ((1.0 - ax) * at(ix, iy + 1) + ax * at(ix + 1, iy + 1));
                    z += pre * (c.sqrt() * smooth + (1.0 - c).sqrt() * gaussian(&mut rng));
                    if rng.random_bool(self.noise.dropout.clamp(0.0, 1.0)) {
                        continue;
                    }
                    let Some(raw) = encoding.encode(z) else { continue };
                    let Some(decoded) = encoding.decode(raw) else { continue };
                    z = decoded;
                }
                if range.contains(z) {
                    *value = z as f32;
                }
            }
        });
        DepthImage::new(cam.width, cam.height, out).map_err(TaskError::from)
    }

    /// Depth (camera z) of the nearest surface along `eye + t·d` (d has camera-z component 1).
    fn trace(
        &self,
        eye: &Vector3<f64>,
        d: &Vector3<f64>,
        rotations: &[(UnitQuaternion<f64>, Vector3<f64>)],
    ) -> Option<f64> {
        let mut best = f64::INFINITY;
        let plane_t = |z0: f64| if d.z.abs() > 1e-12 { (z0 - eye.z) / d.z } else { f64::NAN };
        // Sheet, unless the hit lies in a hole.
        let t_sheet = plane_t(0.0);
        if t_sheet > 0.0 {
            let (x, y) = (eye.x + t_sheet * d.x, eye.y + t_sheet * d.y);
            let (lo, hi) = self.sheet_bounds;
            let on_sheet = x >= lo[0] && x <= hi[0] && y >= lo[1] && y <= hi[1];
            if on_sheet && !self.parts.iter().any(|p| footprint_contains(&p.part, x - p.part.x_m, y - p.part.y_m)) {
                best = t_sheet;
            }
        }
        // Parts (in place, tilted or fallen).
        for (p, (rotation, normal)) in self.parts.iter().zip(rotations) {
            let z0 = match p.state {
                PartState::Absent | PartState::NotVisible => continue,
                PartState::Fallen => -self.fallen_depth_m,
                _ => 0.0,
            };
            let c = Vector3::new(p.part.x_m, p.part.y_m, z0);
            let denominator = normal.dot(d);
            if denominator.abs() < 1e-12 {
                continue;
            }
            let t = normal.dot(&(c - eye)) / denominator;
            if !(t > 0.0 && t < best) {
                continue;
            }
            let local = rotation.inverse_transform_vector(&(eye + t * d - c));
            if footprint_contains(&p.part, local.x, local.y) {
                best = t;
            }
        }
        // Slat tips and floor.
        let t_slat = plane_t(-self.slat_depth_m);
        if t_slat > 0.0 && t_slat < best {
            let x = eye.x + t_slat * d.x;
            if x.rem_euclid(self.slat_spacing_m) < self.slat_width_m {
                best = t_slat;
            }
        }
        let t_floor = plane_t(-self.floor_depth_m);
        if t_floor > 0.0 && t_floor < best {
            best = t_floor;
        }
        best.is_finite().then_some(best)
    }

    /// `n` consecutive frames (indices `first..first + n`) of noise stream `seed`.
    pub fn frames(&self, seed: u64, first: usize, n: usize) -> Result<Vec<Frame>, TaskError> {
        (first..first + n)
            .map(|index| {
                Ok(Frame {
                    index,
                    timestamp_s: index as f64 / 30.0,
                    color: image::RgbImage::new(self.camera.width, self.camera.height),
                    depth: Some(self.render_depth(seed, index)?),
                    rig: CameraRig::registered(self.camera),
                    base_from_camera: self.base_from_camera,
                })
            })
            .collect()
    }
}

fn footprint_contains(part: &Part, dx: f64, dy: f64) -> bool {
    match part.shape {
        PartShape::Circle => {
            let r = 0.5 * part.width_m;
            dx * dx + dy * dy <= r * r
        }
        _ => dx.abs() <= 0.5 * part.width_m && dy.abs() <= 0.5 * part.height_m,
    }
}

fn bounds(parts: &[SynthPart]) -> ([f64; 2], [f64; 2]) {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in parts {
        lo[0] = lo[0].min(p.part.x_m - 0.5 * p.part.width_m);
        lo[1] = lo[1].min(p.part.y_m - 0.5 * p.part.height_m);
        hi[0] = hi[0].max(p.part.x_m + 0.5 * p.part.width_m);
        hi[1] = hi[1].max(p.part.y_m + 0.5 * p.part.height_m);
    }
    if parts.is_empty() { ([0.0; 2], [0.0; 2]) } else { (lo, hi) }
}

/// Camera-to-part distances of seed 003 Table 1, metres.
pub const TABLE1_DISTANCES_M: [f64; 4] = [1.0, 1.2333, 1.4667, 1.7];
