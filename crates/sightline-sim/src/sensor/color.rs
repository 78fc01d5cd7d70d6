//! Color sensor: scene radiance → optical blur → exposure and vignetting → photon shot noise and
//! read noise → clipping at full well (glare saturates) → sRGB transfer → 8 bits. The first two
//! steps are noise-free and done once per scene (`ColorTrace`); the rest is drawn per frame.
//!
//! | parameter | default | source |
//! | --- | --- | --- |
//! | `full_well_e` | 4000 e⁻ at full scale | small-pixel consumer CMOS (Kinect V2 color, webcams): 4–10 k e⁻ full well; with it mid grey has SNR ≈ 27, i.e. σ ≈ 2 DN after the sRGB curve, as measured on such cameras |
//! | `read_noise` | 0.002 of full scale | ≈ 8 e⁻ at 4000 e⁻ |
//! | `blur_px` | 0.6 px σ | lens + demosaicing of a Bayer sensor; 0 disables |
//! | `vignetting` | 0.25 | brightness 25 % lower in the image corners (cos⁴-like fall-off of a wide lens) |
//!
//! The Kinect V2's exposure is automatic and cannot be set (seed 000 §4.1): `exposure` is fixed
//! per cell so that frames are reproducible; strong light therefore saturates, as in the paper.

use crate::CompiledScene;
use crate::desc::CameraDesc;
use crate::noise::{Normals, Stream, rng};
use image::RgbImage;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sightline_marks::linear_to_srgb;
use std::sync::OnceLock;

/// Color sensor parameters (see the module table for the defaults' origin).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ColorSensor {
    /// Radiance that maps to full scale is `1 / exposure`.
    pub exposure: f32,
    /// Electrons at full scale (shot noise).
    pub full_well_e: f32,
    /// Read noise σ, fraction of full scale.
    pub read_noise: f32,
    /// Optical blur σ, pixels.
    pub blur_px: f32,
    /// Relative brightness loss in the image corners.
    pub vignetting: f32,
    /// Add shot and read noise.
    pub noise: bool,
}

impl Default for ColorSensor {
    fn default() -> Self {
        Self { exposure: 1.0, full_well_e: 4000.0, read_noise: 0.002, blur_px: 0.6, vignetting: 0.25, noise: true }
    }
}

impl ColorSensor {
    /// No noise, no blur, no vignetting: exact shading, for tests.
    pub fn ideal() -> Self {
        Self { exposure: 1.0, full_well_e: 4000.0, read_noise: 0.0, blur_px: 0.0, vignetting: 0.0, noise: false }
    }
}

const GAMMA_LUT_SIZE: usize = 1 << 14;

fn gamma_lut() -> &'static [u8] {
    static LUT: OnceLock<Vec<u8>> = OnceLock::new();
    LUT.get_or_init(|| {
        (0..GAMMA_LUT_SIZE)
            .map(|i| (linear_to_srgb((i as f32 + 0.5) / GAMMA_LUT_SIZE as f32) * 255.0).round() as u8)
            .collect()
    })
}

/// Renders the 8-bit color image a camera would give: the noise-free trace, then one noise draw.
pub fn render_color(scene: &CompiledScene, camera: &CameraDesc, sensor: &ColorSensor, seed: u64) -> RgbImage {
    ColorTrace::new(scene, camera, sensor.blur_px).draw(sensor, seed)
}

/// The noise-free half of a color frame: the linear radiance of every pixel after the optical
/// blur, 12 bytes a pixel. [`ColorTrace::draw`] adds exposure, vignetting, noise and the 8-bit
/// sRGB output; its noise depends only on the seed and the row, so one trace serves every frame
/// of a static scene.
#[derive(Debug, Clone)]
pub(crate) struct ColorTrace {
    width: usize,
    height: usize,
    /// Principal point, for vignetting.
    centre: [f64; 2],
    /// Interleaved RGB, row-major.
    linear: Vec<f32>,
}

impl ColorTrace {
    /// Ray-casts every pixel of `camera` and blurs by `blur_px` (σ, pixels; ≤ 0.05 = none).
    pub fn new(scene: &CompiledScene, camera: &CameraDesc, blur_px: f32) -> Self {
        let intr = &camera.intrinsics;
        let (w, h) = (intr.width as usize, intr.height as usize);
        let world_from_camera = camera.world_from_camera;
        let eye = world_from_camera.transform_point(&sightline_geometry::Point3::origin());
        let pixel_angle = 1.0 / intr.fx.max(intr.fy);
        let rays = crate::render::ray_table(intr);
        let mut linear = vec![0.0f32; w * h * 3];
        linear.par_chunks_mut(w * 3).enumerate().for_each(|(v, row)| {
            for u in 0..w {
                let [x, y] = rays[v * w + u];
                let d = sightline_geometry::Vector3::new(x, y, 1.0).normalize();
                let dir = world_from_camera.transform_vector(&d);
                let rad = scene.radiance(&eye, &dir, pixel_angle);
                row[u * 3..u * 3 + 3].copy_from_slice(&rad);
            }
        });
        if blur_px > 0.05 {
            gaussian_blur(&mut linear, w, h, blur_px);
        }
        Self { width: w, height: h, centre: [intr.cx, intr.cy], linear }
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.linear.len() * std::mem::size_of::<f32>()
    }

    /// The 8-bit image of one frame: `sensor`'s exposure, vignetting and (with `sensor.noise`)
    /// shot and read noise drawn from `seed`, one stream per row. `sensor.blur_px` is not used
    /// here (the trace is blurred).
    pub fn draw(&self, sensor: &ColorSensor, seed: u64) -> RgbImage {
        let (w, h) = (self.width, self.height);
        let lut = gamma_lut();
        let mut out = vec![0u8; w * h * 3];
        let [cx, cy] = self.centre;
        let r_corner2 = (cx.max(w as f64 - cx)).powi(2) + (cy.max(h as f64 - cy)).powi(2);
        out.par_chunks_mut(w * 3).zip(self.linear.par_chunks(w * 3)).enumerate().for_each(|(v, (dst, src))| {
            let mut r = rng(seed, Stream::ColorNoise, v as u64);
            let mut normals = Normals::new(&mut r);
            let dy2 = (v as f64 - cy).powi(2);
            for u in 0..w {
                let rr = ((u as f64 - cx).powi(2) + dy2) / r_corner2;
                let gain = sensor.exposure * (1.0 - sensor.vignetting * rr as f32);
                for c in 0..3 {
                    let mut x = src[u * 3 + c] * gain;
                    if sensor.noise {
                        let signal = x.clamp(0.0, 1.0);
                        let sigma = (signal / sensor.full_well_e + sensor.read_noise * sensor.read_noise).sqrt();
                        x += sigma * normals.next();
                    }
                    let idx = (x.clamp(0.0, 1.0) * (GAMMA_LUT_SIZE - 1) as f32) as usize;
                    dst[u * 3 + c] = lut[idx];
                }
            }
        });
        // The buffer has exactly w × h × 3 bytes, so this cannot fail; fall back to black if it did.
        RgbImage::from_raw(w as u32, h as u32, out).unwrap_or_else(|| RgbImage::new(w as u32, h as u32))
    }
}

/// Separable Gaussian blur of an interleaved RGB f32 image, edges clamped.
pub(crate) fn gaussian_blur(buf: &mut [f32], w: usize, h: usize, sigma: f32) {
    let radius = (3.0 * sigma).ceil() as isize;
    let mut kernel: Vec<f32> = (-radius..=radius).map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp()).collect();
    let sum: f32 = kernel.iter().sum();
    kernel.iter_mut().for_each(|k| *k /= sum);
    let mut tmp = vec![0.0f32; buf.len()];
    // Horizontal.
    tmp.par_chunks_mut(w * 3).zip(buf.par_chunks(w * 3)).for_each(|(dst, src)| {
        for u in 0..w as isize {
            let mut acc = [0.0f32; 3];
            for (k, wgt) in kernel.iter().enumerate() {
                let x = (u + k as isize - radius).clamp(0, w as isize - 1) as usize;
                for c in 0..3 {
                    acc[c] += wgt * src[x * 3 + c];
                }
            }
            dst[u as usize * 3..u as usize * 3 + 3].copy_from_slice(&acc);
        }
    });
    // Vertical.
    let tmp = &tmp;
    buf.par_chunks_mut(w * 3).enumerate().for_each(|(v, dst)| {
        dst.fill(0.0);
        for (k, wgt) in kernel.iter().enumerate() {
            let y = (v as isize + k as isize - radius).clamp(0, h as isize - 1) as usize;
            let src = &tmp[y * w * 3..(y + 1) * w * 3];
            for (d, s) in dst.iter_mut().zip(src) {
                *d += wgt * s;
            }
        }
    });
}
