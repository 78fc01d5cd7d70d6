//! Depth sensor models. Each renders the exact z of the scene along the depth camera's rays first
//! (`DepthTrace`, noise-free, once per static scene), then turns it into what the sensor reports
//! for one frame (its noise drawn from the frame's seed, one stream per row). `z` is the distance
//! along the optical axis; θ the angle between the surface normal and the ray;
//! `a = ρ_IR · (1 − k_s) · cos θ / z²` the relative returned IR signal (ρ_IR the material's
//! near-IR reflectance, k_s its specular fraction).
//!
//! # `ideal`
//! Exact z, NaN where no surface is hit. For tests.
//!
//! # `kinect_v1` — structured light (PrimeSense), 640×480, 57°×43°
//! | effect | model | figures and source |
//! | --- | --- | --- |
//! | range | reading valid for 0.8 m ≤ z ≤ 4 m | Microsoft default mode ([`DepthRange::KINECT_V1`]) |
//! | raw value | 11-bit disparity `d_k = 2842.5 (atan(z / 0.1236) − 1.1863)`, rounded: the quantisation step `q(z) = 0.1236/2842.5 · (1 + (z/0.1236)²)` grows with z² (2.9 mm at 1 m, 11.4 mm at 2 m, 45 mm at 4 m) | seed 003 Eq. 1 (Magnenat's fit), [`KinectV1Noise`] in sightline-geometry's `depth_noise` (one model for the simulator and the applications) |
//! | axial noise | total σ_z(z, θ) = 0.0012 + 0.0019 (z − 0.4)² + 0.0001/√z · θ²/(π/2 − θ)² m (1.6 mm at 1 m, 6.1 mm at 2 m, at θ = 0) — *including* quantisation: Gaussian noise of σ = √(σ_z² − q²/12) is added to the continuous disparity before rounding | Nguyen, Izadi & Lovell 2012 ([`KinectV1Noise::sigma_m`]; coefficients settable as `noise`) |
//! | spatial correlation | half the noise variance is a smooth field (bilinear over a lattice of 8 px): disparity comes from matching 9×9 windows, so neighbours share their error and a plane fit does not average it away | Khoshelham & Elberink 2012 (9×9 correlation window); split 50/50 is our estimate |
//! | projector shadow | invalid where the IR projector, 7.5 cm to the IR camera's +x side (the RGB camera sits between them, 2.5 cm from the IR camera), does not see the point | Kinect v1 baseline 7.5 cm (Khoshelham & Elberink 2012) |
//! | depth edges | invalid with probability 0.6 where a 4-neighbour's true depth differs by > 2 % | the correlation window straddles the edge; our estimate from published depth maps |
//! | grazing | invalid above θ = 75° | Nguyen et al. 2012 measure up to ≈ 70–80° |
//! | dark / specular | invalid with probability 1/(1 + e^{(a − a₀)/(0.25 a₀)}), a₀ = 0.01 (e.g. black plastic ρ_IR = 0.04 at 2 m, a mirror) | speckle contrast lost; our estimate |
//! | random dropout | 0.2 % of the remaining pixels | our estimate |
//!
//! # `kinect_v2` — time of flight, 512×424, 70.6°×60°
//! | effect | model | figures and source |
//! | --- | --- | --- |
//! | range | nothing below 0.5 m, valid to 4.5 m | seed 000 Table 1; Fankhauser et al. 2015 ([`DepthRange::KINECT_V2`]) |
//! | output | millimetres, integer | Kinect v2 SDK |
//! | axial noise | total σ_z(z, θ) = 1.5 − 0.5 z + 0.3 z² + 0.1 z^{3/2} θ²/(π/2 − θ)² mm (1.3 mm at 1 m, 1.7 mm at 2 m, 2.7 mm at 3 m), per-pixel independent; the 1 mm rounding is part of it (σ_pre = √(σ_z² − 1/12 mm²)) | Fankhauser et al. 2015, "Kinect v2 for mobile robot navigation: evaluation and modeling"; Sarbolandi et al. 2015 agree on 1–2 mm at 1–2 m |
//! | flying pixels | where a 4-neighbour's true depth differs by > 3 %, the pixel's depth is the amplitude-weighted mean of 2×2 sub-pixel rays (foreground and background mixed), and kept with probability 0.5 (the SDK filters the rest) | Sarbolandi et al. 2015 (mixed pixels at discontinuities) |
//! | dark surfaces | invalid with probability 1/(1 + e^{(a − a₀)/(0.25 a₀)}), a₀ = 0.006 | Sarbolandi et al. 2015 (low-reflectance dropout); our threshold |
//! | specular surfaces | invalid where the mirror lobe sends the illuminator back: k_s (g + 8)/8 cos^g θ > 2 (saturation) | our model of the saturation the papers describe |
//! | grazing | invalid above θ = 78° | Fankhauser et al. 2015 (valid measurements up to ≈ 75–80°) |
//! | random dropout | 0.1 % | our estimate |
//!
//! Not modelled (known to be missing): Kinect v1's systematic low-frequency depth distortion and
//! lateral noise; Kinect v2 multipath interference and its distance-dependent bias; sunlight on ToF.

use crate::CompiledScene;
use crate::desc::CameraDesc;
use crate::noise::{Normals, Stream, rng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sightline_geometry::depth::DepthRange;
use sightline_geometry::{DepthEncoding, DepthImage, KinectV1Noise, Pixel, Point3};

/// Which depth sensor to simulate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum DepthModel {
    /// Exact z.
    Ideal,
    /// Structured light.
    KinectV1(KinectV1Params),
    /// Time of flight.
    KinectV2(KinectV2Params),
}

impl DepthModel {
    /// Kinect v1 with the published figures.
    pub fn kinect_v1() -> Self {
        Self::KinectV1(KinectV1Params::default())
    }

    /// Kinect v2 with the published figures.
    pub fn kinect_v2() -> Self {
        Self::KinectV2(KinectV2Params::default())
    }

    /// Parses `ideal`, `kinect_v1`, `kinect_v2`.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "ideal" => Some(Self::Ideal),
            "kinect_v1" => Some(Self::kinect_v1()),
            "kinect_v2" => Some(Self::kinect_v2()),
            _ => None,
        }
    }

    /// Largest angle between a surface's normal and the ray that still returns depth, degrees
    /// (90 for `ideal`).
    pub fn grazing_max_deg(&self) -> f64 {
        match self {
            Self::Ideal => 90.0,
            Self::KinectV1(p) => p.grazing_max_deg,
            Self::KinectV2(p) => p.grazing_max_deg,
        }
    }

    /// Valid range of the model.
    pub fn range(&self) -> DepthRange {
        match self {
            Self::Ideal => DepthRange::ANY,
            Self::KinectV1(p) => p.range,
            Self::KinectV2(p) => p.range,
        }
    }
}

/// Kinect v1 figures (see the module doc for their sources).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KinectV1Params {
    /// Valid range.
    pub range: DepthRange,
    /// Eq. 1 and the axial σ (Nguyen et al. 2012 by default).
    pub noise: KinectV1Noise,
    /// Fraction of the noise variance that is spatially correlated.
    pub correlated_fraction: f64,
    /// Lattice spacing of the correlated field, pixels.
    pub correlation_px: f64,
    /// IR projector offset along the depth camera's +x axis, metres.
    pub projector_baseline_m: f64,
    /// Relative depth jump to a 4-neighbour that marks an edge.
    pub edge_jump: f64,
    /// Probability that an edge pixel is invalid.
    pub edge_invalid: f64,
    /// Incidence angle above which nothing is measured, degrees.
    pub grazing_max_deg: f64,
    /// Signal `a` at which half the pixels drop out.
    pub dark_a0: f64,
    /// Random dropout probability.
    pub dropout: f64,
}

impl Default for KinectV1Params {
    fn default() -> Self {
        Self {
            range: DepthRange::KINECT_V1,
            noise: KinectV1Noise::NGUYEN_2012,
            correlated_fraction: 0.5,
            correlation_px: 8.0,
            projector_baseline_m: 0.075,
            edge_jump: 0.02,
            edge_invalid: 0.6,
            grazing_max_deg: 75.0,
            dark_a0: 0.01,
            dropout: 0.002,
        }
    }
}

impl KinectV1Params {
    /// Stated probability that a pixel is invalid, away from edges and shadows.
    pub fn invalid_probability(&self, z: f64, theta: f64, ir: f64, specular: f64) -> f64 {
        if !self.range.contains(z) || theta.to_degrees() > self.grazing_max_deg {
            return 1.0;
        }
        let a = signal(z, theta, ir, specular);
        let dark = logistic_drop(a, self.dark_a0);
        1.0 - (1.0 - dark) * (1.0 - self.dropout)
    }
}

/// Kinect v2 figures (see the module doc for their sources).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KinectV2Params {
    /// Valid range.
    pub range: DepthRange,
    /// Relative depth jump to a 4-neighbour that makes a mixed pixel.
    pub flying_jump: f64,
    /// Probability that a mixed pixel survives the SDK's filter.
    pub flying_keep: f64,
    /// Incidence angle above which nothing is measured, degrees.
    pub grazing_max_deg: f64,
    /// Signal `a` at which half the pixels drop out.
    pub dark_a0: f64,
    /// Specular return above which the pixel saturates.
    pub saturation: f64,
    /// Random dropout probability.
    pub dropout: f64,
}

impl Default for KinectV2Params {
    fn default() -> Self {
        Self {
            range: DepthRange::KINECT_V2,
            flying_jump: 0.03,
            flying_keep: 0.5,
            grazing_max_deg: 78.0,
            dark_a0: 0.006,
            saturation: 2.0,
            dropout: 0.001,
        }
    }
}

impl KinectV2Params {
    /// Stated total axial σ at distance z and incidence θ (radians), metres (Fankhauser et al. 2015).
    pub fn sigma_z(&self, z: f64, theta: f64) -> f64 {
        let angular = 0.1 * z.powf(1.5) * theta * theta / (std::f64::consts::FRAC_PI_2 - theta).max(1e-3).powi(2);
        (1.5 - 0.5 * z + 0.3 * z * z + angular) * 1e-3
    }

    /// Stated probability that a pixel is invalid, away from depth edges.
    pub fn invalid_probability(&self, z: f64, theta: f64, ir: f64, specular: f64, glossiness: f64) -> f64 {
        if !self.range.contains(z) || theta.to_degrees() > self.grazing_max_deg {
            return 1.0;
        }
        if specular * (glossiness + 8.0) / 8.0 * theta.cos().powf(glossiness) > self.saturation {
            return 1.0;
        }
        let dark = logistic_drop(signal(z, theta, ir, specular), self.dark_a0);
        1.0 - (1.0 - dark) * (1.0 - self.dropout)
    }
}

fn signal(z: f64, theta: f64, ir: f64, specular: f64) -> f64 {
    ir * (1.0 - specular) * theta.cos() / (z * z)
}

fn logistic_drop(a: f64, a0: f64) -> f64 {
    1.0 / (1.0 + ((a - a0) / (0.25 * a0)).exp())
}

/// What the depth sensor gave.
#[derive(Debug, Clone)]
pub struct DepthOutput {
    /// Depth in metres (NaN = no reading).
    pub image: DepthImage,
    /// Kinect v1 raw 11-bit values (0 = no reading), when the model is `kinect_v1`.
    pub raw: Option<Vec<u16>>,
}

#[derive(Debug, Clone, Copy)]
struct Sample {
    z: f64,
    theta: f32,
    ir: f32,
    specular: f32,
    glossiness: f32,
    /// Seen by the projector (Kinect v1); true otherwise.
    lit: bool,
    /// A 4-neighbour's true depth differs by more than the model's edge jump (finite z only).
    edge: bool,
}

const EMPTY: Sample =
    Sample { z: f64::NAN, theta: 0.0, ir: 0.0, specular: 0.0, glossiness: 1.0, lit: false, edge: false };

/// Renders what a depth sensor reports: the noise-free trace, then one noise draw.
pub fn render_depth(
    scene: &CompiledScene,
    camera: &CameraDesc,
    model: &DepthModel,
    seed: u64,
) -> Result<DepthOutput, crate::SimError> {
    DepthTrace::new(scene, camera, model).draw(model, seed)
}

/// The noise-free half of a depth frame, for one camera and model: per pixel the exact z, the
/// incidence angle, the material's IR reflectance and gloss, whether the projector sees the point
/// and whether it sits on a depth edge (32 bytes a pixel), plus for `kinect_v2` the mixed depth of
/// each edge pixel (24 bytes per edge pixel). [`DepthTrace::draw`] draws the noise and
/// dropout of one frame from a seed, one stream per row.
#[derive(Debug, Clone)]
pub(crate) struct DepthTrace {
    width: usize,
    height: usize,
    samples: Vec<Sample>,
    /// `kinect_v2` edge pixels (row-major index, sorted) and their amplitude-weighted mean depth
    /// over 2×2 sub-pixel rays, `None` where none of them returns.
    mixed: Vec<(u32, Option<f64>)>,
}

impl DepthTrace {
    /// Ray-casts every pixel of `camera` (and, for `kinect_v2`, the sub-pixels of depth edges).
    pub fn new(scene: &CompiledScene, camera: &CameraDesc, model: &DepthModel) -> Self {
        let intr = &camera.intrinsics;
        let (w, h) = (intr.width as usize, intr.height as usize);
        let wfc = camera.world_from_camera;
        let eye = wfc.transform_point(&Point3::origin());
        let projector = match model {
            DepthModel::KinectV1(p) => Some(wfc.transform_point(&Point3::new(p.projector_baseline_m, 0.0, 0.0))),
            _ => None,
        };
        let rays = crate::render::ray_table(intr);
        let cast = |u: f64, v: f64| -> Sample {
            let d_cam = if u.fract() == 0.0 && v.fract() == 0.0 {
                let [x, y] = rays[v as usize * w + u as usize];
                sightline_geometry::Vector3::new(x, y, 1.0).normalize()
            } else {
                intr.ray_direction(&Pixel::new(u, v))
            };
            let dir = wfc.transform_vector(&d_cam);
            let Some(hit) = scene.tracer.intersect(&eye, &dir, f64::INFINITY) else {
                return EMPTY;
            };
            let m = scene.material_of(&hit);
            let lit = match projector {
                None => true,
                Some(p) => {
                    let to = p - hit.point;
                    let r = to.norm();
                    let l = to / r;
                    hit.normal.dot(&l) > 0.0 && !scene.tracer.occluded(&(hit.point + hit.normal * 2e-5), &l, r)
                }
            };
            Sample {
                z: hit.t * d_cam.z,
                theta: hit.normal.dot(&-dir).clamp(-1.0, 1.0).acos() as f32,
                ir: m.ir,
                specular: m.specular,
                glossiness: m.glossiness,
                lit,
                edge: false,
            }
        };
        let mut samples = vec![EMPTY; w * h];
        samples.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
            for (u, s) in row.iter_mut().enumerate() {
                *s = cast(u as f64, v as f64);
            }
        });
        let jump = match model {
            DepthModel::Ideal => None,
            DepthModel::KinectV1(p) => Some(p.edge_jump),
            DepthModel::KinectV2(p) => Some(p.flying_jump),
        };
        let mut mixed = Vec::new();
        if let Some(jump) = jump {
            let edges: Vec<Vec<bool>> = (0..h)
                .into_par_iter()
                .map(|v| {
                    (0..w).map(|u| samples[v * w + u].z.is_finite() && is_edge(&samples, w, h, u, v, jump)).collect()
                })
                .collect();
            for (s, edge) in samples.iter_mut().zip(edges.into_iter().flatten()) {
                s.edge = edge;
            }
            if matches!(model, DepthModel::KinectV2(_)) {
                let samples = &samples;
                mixed = (0..h)
                    .into_par_iter()
                    .flat_map_iter(|v| {
                        (0..w).filter(move |u| samples[v * w + u].edge).map(move |u| {
                            // Mixed pixel: amplitude-weighted mean over a 2×2 sub-pixel footprint.
                            let (mut acc, mut wsum) = (0.0, 0.0);
                            for (du, dv) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                                let sub = cast(u as f64 + du, v as f64 + dv);
                                if sub.z.is_finite() {
                                    let a =
                                        signal(sub.z, sub.theta as f64, sub.ir as f64, sub.specular as f64).max(0.0);
                                    acc += a * sub.z;
                                    wsum += a;
                                }
                            }
                            ((v * w + u) as u32, (wsum > 0.0).then(|| acc / wsum))
                        })
                    })
                    .collect();
            }
        }
        Self { width: w, height: h, samples, mixed }
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.samples.len() * std::mem::size_of::<Sample>()
            + self.mixed.len() * std::mem::size_of::<(u32, Option<f64>)>()
    }

    /// What the sensor reports for one frame: `model`'s noise and dropout drawn from `seed`. The
    /// model must be the one the trace was made with (its projector and edge jump are traced).
    pub fn draw(&self, model: &DepthModel, seed: u64) -> Result<DepthOutput, crate::SimError> {
        let (w, h) = (self.width, self.height);
        let samples = &self.samples;
        let mut metres = vec![f32::NAN; w * h];
        let mut raw = matches!(model, DepthModel::KinectV1(_)).then(|| vec![0u16; w * h]);
        match model {
            DepthModel::Ideal => {
                for (m, s) in metres.iter_mut().zip(samples) {
                    *m = s.z as f32;
                }
            }
            DepthModel::KinectV1(p) => {
                let field = CorrelatedField::new(seed, w, h, p.correlation_px);
                let raw_out = raw.get_or_insert_with(Vec::new);
                metres.par_chunks_mut(w).zip(raw_out.par_chunks_mut(w)).enumerate().for_each(|(v, (row, raw_row))| {
                    let mut r_noise = rng(seed, Stream::DepthNoise, v as u64);
                    let mut r_drop = rng(seed, Stream::DepthDropout, v as u64);
                    let mut normals = Normals::new(&mut r_noise);
                    let mut uniforms = Normals::new(&mut r_drop);
                    for u in 0..w {
                        let s = samples[v * w + u];
                        let drop_draw = uniforms.uniform();
                        let edge_draw = uniforms.uniform();
                        let white = normals.next() as f64;
                        if !s.z.is_finite() || !s.lit {
                            continue;
                        }
                        let theta = s.theta as f64;
                        if drop_draw < p.invalid_probability(s.z, theta, s.ir as f64, s.specular as f64) {
                            continue;
                        }
                        if edge_draw < p.edge_invalid && s.edge {
                            continue;
                        }
                        let sigma = p.noise.sigma_m(s.z, theta);
                        let q = KinectV1Noise::step_m(s.z);
                        let sigma_pre = (sigma * sigma - q * q / 12.0).max(0.01 * sigma * sigma).sqrt();
                        let c = p.correlated_fraction.clamp(0.0, 1.0);
                        let n = (1.0 - c).sqrt() * white + c.sqrt() * field.at(u, v);
                        let disparity = KinectV1Noise::disparity(s.z) + n * sigma_pre / q;
                        let count = disparity.round();
                        if !(1.0..=2046.0).contains(&count) {
                            continue;
                        }
                        let Some(z) = DepthEncoding::KinectV1Raw.decode(count as u16) else { continue };
                        if !p.range.contains(z) {
                            continue;
                        }
                        row[u] = z as f32;
                        raw_row[u] = count as u16;
                    }
                });
            }
            DepthModel::KinectV2(p) => {
                metres.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
                    let mut r_noise = rng(seed, Stream::DepthNoise, v as u64);
                    let mut r_drop = rng(seed, Stream::DepthDropout, v as u64);
                    let mut normals = Normals::new(&mut r_noise);
                    let mut uniforms = Normals::new(&mut r_drop);
                    for u in 0..w {
                        let s = samples[v * w + u];
                        let drop_draw = uniforms.uniform();
                        let fly_draw = uniforms.uniform();
                        let white = normals.next() as f64;
                        if !s.z.is_finite() {
                            continue;
                        }
                        let theta = s.theta as f64;
                        let mut z = s.z;
                        if s.edge {
                            if fly_draw >= p.flying_keep {
                                continue;
                            }
                            let index = (v * w + u) as u32;
                            let found = self.mixed.binary_search_by_key(&index, |m| m.0).ok();
                            let Some(mixed) = found.and_then(|k| self.mixed[k].1) else { continue };
                            z = mixed;
                        } else if drop_draw
                            < p.invalid_probability(s.z, theta, s.ir as f64, s.specular as f64, s.glossiness as f64)
                        {
                            continue;
                        }
                        if !p.range.contains(z) {
                            continue;
                        }
                        let sigma = p.sigma_z(z, theta);
                        let sigma_pre = (sigma * sigma - 1e-6 / 12.0).max(0.01 * sigma * sigma).sqrt();
                        let mm = ((z + white * sigma_pre) * 1000.0).round();
                        if mm >= 1.0 {
                            row[u] = (mm / 1000.0) as f32;
                        }
                    }
                });
            }
        }
        Ok(DepthOutput { image: DepthImage::new(w as u32, h as u32, metres)?, raw })
    }
}

fn is_edge(samples: &[Sample], w: usize, h: usize, u: usize, v: usize, jump: f64) -> bool {
    let z = samples[v * w + u].z;
    let check = |uu: usize, vv: usize| {
        let n = samples[vv * w + uu].z;
        !n.is_finite() || (n - z).abs() > jump * z
    };
    (u > 0 && check(u - 1, v))
        || (u + 1 < w && check(u + 1, v))
        || (v > 0 && check(u, v - 1))
        || (v + 1 < h && check(u, v + 1))
}

/// Unit-variance Gaussian field, bilinear over a lattice, normalized per pixel so its variance is
/// exactly 1 everywhere.
struct CorrelatedField {
    lattice: Vec<f64>,
    cols: usize,
    spacing: f64,
}

impl CorrelatedField {
    fn new(seed: u64, w: usize, h: usize, spacing: f64) -> Self {
        let spacing = spacing.max(1.0);
        let cols = (w as f64 / spacing).ceil() as usize + 2;
        let rows = (h as f64 / spacing).ceil() as usize + 2;
        let mut r = rng(seed, Stream::DepthField, 0);
        let mut normals = Normals::new(&mut r);
        let lattice = (0..cols * rows).map(|_| normals.next() as f64).collect();
        Self { lattice, cols, spacing }
    }

    fn at(&self, u: usize, v: usize) -> f64 {
        let x = u as f64 / self.spacing;
        let y = v as f64 / self.spacing;
        let (x0, y0) = (x as usize, y as usize); // x, y ≥ 0: truncation is floor
        let (ax, ay) = (x - x0 as f64, y - y0 as f64);
        let g = |i: usize, j: usize| self.lattice[j * self.cols + i];
        let w = [(1.0 - ax) * (1.0 - ay), ax * (1.0 - ay), (1.0 - ax) * ay, ax * ay];
        let val = w[0] * g(x0, y0) + w[1] * g(x0 + 1, y0) + w[2] * g(x0, y0 + 1) + w[3] * g(x0 + 1, y0 + 1);
        val / (w.iter().map(|x| x * x).sum::<f64>()).sqrt()
    }
}
