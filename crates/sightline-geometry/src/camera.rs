//! Pinhole camera with Brown–Conrady distortion (k1 k2 p1 p2 k3, OpenCV's ordering).
//!
//! `project` maps a point in the camera frame (x right, y down, z forward) to a pixel;
//! `unproject` inverts it for a known depth, undistorting iteratively (fixed-point iteration on
//! the normalized coordinates, as OpenCV's `undistortPoints`). `UndistortMap` caches, for every
//! pixel of the undistorted image, where to sample the distorted one, so `undistort_image` is a
//! bilinear remap without recomputation.

use crate::{GeometryError, Pixel, Point3, Vector3};
use serde::{Deserialize, Serialize};

/// Brown–Conrady lens distortion coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Distortion {
    /// Radial r².
    #[serde(default)]
    pub k1: f64,
    /// Radial r⁴.
    #[serde(default)]
    pub k2: f64,
    /// Tangential 1.
    #[serde(default)]
    pub p1: f64,
    /// Tangential 2.
    #[serde(default)]
    pub p2: f64,
    /// Radial r⁶.
    #[serde(default)]
    pub k3: f64,
}

impl Distortion {
    /// True when every coefficient is zero.
    pub fn is_zero(&self) -> bool {
        *self == Self::default()
    }

    /// Applies the distortion to normalized image coordinates.
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        let xd = x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
        (xd, yd)
    }

    /// Inverts [`Distortion::distort`] by fixed-point iteration (20 rounds, stops at 1e-12).
    pub fn undistort(&self, xd: f64, yd: f64) -> (f64, f64) {
        if self.is_zero() {
            return (xd, yd);
        }
        let (mut x, mut y) = (xd, yd);
        for _ in 0..20 {
            let r2 = x * x + y * y;
            let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
            let dx = 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
            let dy = self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
            let nx = (xd - dx) / radial;
            let ny = (yd - dy) / radial;
            let step = (nx - x).abs() + (ny - y).abs();
            x = nx;
            y = ny;
            if step < 1e-12 {
                break;
            }
        }
        (x, y)
    }
}

/// Narrowest field of view [`PinholeCamera::validate`] accepts, degrees (a 0.01° telescope).
pub const MIN_FOV_DEG: f64 = 0.01;
/// Widest field of view [`PinholeCamera::validate`] accepts, degrees (a pinhole model ends at 180°).
pub const MAX_FOV_DEG: f64 = 179.0;
/// Largest factor by which a lens's distortion may scale a corner's radius, either way.
pub const MAX_DISTORTION_SCALE: f64 = 4.0;

/// A pinhole camera: image size, intrinsics and distortion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PinholeCamera {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length x, pixels.
    pub fx: f64,
    /// Focal length y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Lens distortion.
    #[serde(default, skip_serializing_if = "Distortion::is_zero")]
    pub distortion: Distortion,
}

impl PinholeCamera {
    /// An undistorted camera.
    pub fn new(width: u32, height: u32, fx: f64, fy: f64, cx: f64, cy: f64) -> Self {
        Self { width, height, fx, fy, cx, cy, distortion: Distortion::default() }
    }

    /// An undistorted camera with the principal point at the image centre and the given full
    /// horizontal and vertical fields of view in degrees.
    pub fn from_fov(width: u32, height: u32, hfov_deg: f64, vfov_deg: f64) -> Self {
        let fx = 0.5 * width as f64 / (0.5 * hfov_deg.to_radians()).tan();
        let fy = 0.5 * height as f64 / (0.5 * vfov_deg.to_radians()).tan();
        Self::new(width, height, fx, fy, (width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0)
    }

    /// The same camera with distortion coefficients.
    pub fn with_distortion(mut self, distortion: Distortion) -> Self {
        self.distortion = distortion;
        self
    }

    /// Checks that the parameters describe a real lens on this image: size non-zero, a field of
    /// view between [`MIN_FOV_DEG`] and [`MAX_FOV_DEG`] on each axis, the principal point within
    /// one image size of the image, and a distortion that neither folds the image over (the
    /// distorted radius grows with the true one out to the image corners) nor scales a corner by
    /// more than [`MAX_DISTORTION_SCALE`] either way. Each bound is far outside any calibrated
    /// camera, so only a typing or unit error trips it; the message names the value.
    pub fn validate(&self) -> Result<(), GeometryError> {
        let invalid = |what: String| Err(GeometryError::InvalidCamera(what));
        if self.width == 0 || self.height == 0 {
            return invalid(format!("size {}x{}", self.width, self.height));
        }
        for (name, focal, size) in [("fx", self.fx, self.width), ("fy", self.fy, self.height)] {
            let fov_deg = 2.0 * (0.5 * size as f64 / focal).atan().to_degrees();
            if !(focal.is_finite() && focal > 0.0 && (MIN_FOV_DEG..=MAX_FOV_DEG).contains(&fov_deg)) {
                return invalid(format!(
                    "{name} = {focal} px gives a {fov_deg:.3}° field of view over {size} px \
                     (a lens has {MIN_FOV_DEG}–{MAX_FOV_DEG}°)"
                ));
            }
        }
        for (name, centre, size) in [("cx", self.cx, self.width), ("cy", self.cy, self.height)] {
            let size = size as f64;
            if !(centre.is_finite() && (-size..=2.0 * size).contains(&centre)) {
                return invalid(format!("{name} = {centre} px is more than one image size ({size} px) off the image"));
            }
        }
        self.check_distortion()
    }

    /// The distortion check of [`PinholeCamera::validate`], along the rays to the four corners.
    fn check_distortion(&self) -> Result<(), GeometryError> {
        let d = &self.distortion;
        let coefficients = [("k1", d.k1), ("k2", d.k2), ("k3", d.k3), ("p1", d.p1), ("p2", d.p2)];
        if let Some((name, value)) = coefficients.iter().find(|(_, v)| !v.is_finite()) {
            return Err(GeometryError::InvalidCamera(format!("distortion {name} = {value}")));
        }
        if d.is_zero() {
            return Ok(());
        }
        let corners = [(0.0, 0.0), (self.width as f64 - 1.0, 0.0), (0.0, self.height as f64 - 1.0)];
        let corners = corners.into_iter().chain([(self.width as f64 - 1.0, self.height as f64 - 1.0)]);
        for (u, v) in corners {
            let (x, y) = ((u - self.cx) / self.fx, (v - self.cy) / self.fy);
            let mut previous = 0.0;
            for step in 1..=64 {
                let t = step as f64 / 64.0;
                let (xd, yd) = d.distort(t * x, t * y);
                let radius = xd.hypot(yd);
                let scale = radius / (t * x.hypot(y));
                if !(radius > previous && (1.0 / MAX_DISTORTION_SCALE..=MAX_DISTORTION_SCALE).contains(&scale)) {
                    return Err(GeometryError::InvalidCamera(format!(
                        "distortion k1={} k2={} k3={} p1={} p2={} folds or scales the image by {scale:.3} \
                         towards pixel ({u}, {v}) (at most {MAX_DISTORTION_SCALE}× either way)",
                        d.k1, d.k2, d.k3, d.p1, d.p2
                    )));
                }
                previous = radius;
            }
        }
        Ok(())
    }

    /// Number of pixels.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Horizontal field of view, degrees (undistorted model).
    pub fn hfov_deg(&self) -> f64 {
        2.0 * (0.5 * self.width as f64 / self.fx).atan().to_degrees()
    }

    /// Projects a point in the camera frame; `None` behind or on the camera plane.
    pub fn project(&self, point_in_camera: &Point3) -> Option<Pixel> {
        if point_in_camera.z.is_nan() || point_in_camera.z <= 0.0 {
            return None;
        }
        let x = point_in_camera.x / point_in_camera.z;
        let y = point_in_camera.y / point_in_camera.z;
        let (xd, yd) = self.distortion.distort(x, y);
        Some(Pixel::new(self.fx * xd + self.cx, self.fy * yd + self.cy))
    }

    /// Normalized, undistorted image coordinates of a pixel (the ray through it at z = 1).
    pub fn normalized(&self, pixel: &Pixel) -> (f64, f64) {
        let xd = (pixel.x - self.cx) / self.fx;
        let yd = (pixel.y - self.cy) / self.fy;
        self.distortion.undistort(xd, yd)
    }

    /// The point at depth `z` (along the optical axis) seen at `pixel`.
    pub fn unproject(&self, pixel: &Pixel, z: f64) -> Point3 {
        let (x, y) = self.normalized(pixel);
        Point3::new(x * z, y * z, z)
    }

    /// Unit direction of the ray through `pixel`, camera frame.
    pub fn ray_direction(&self, pixel: &Pixel) -> Vector3 {
        let (x, y) = self.normalized(pixel);
        Vector3::new(x, y, 1.0).normalize()
    }

    /// True when the pixel lies inside the image (centres at integers, edges at −0.5 and size−0.5).
    pub fn contains(&self, pixel: &Pixel) -> bool {
        pixel.x >= -0.5 && pixel.y >= -0.5 && pixel.x < self.width as f64 - 0.5 && pixel.y < self.height as f64 - 0.5
    }

    /// The same camera for an image scaled by `factor` (e.g. 0.5 for half resolution).
    pub fn scaled(&self, factor: f64) -> Self {
        Self {
            width: (self.width as f64 * factor).round() as u32,
            height: (self.height as f64 * factor).round() as u32,
            fx: self.fx * factor,
            fy: self.fy * factor,
            cx: (self.cx + 0.5) * factor - 0.5,
            cy: (self.cy + 0.5) * factor - 0.5,
            distortion: self.distortion,
        }
    }
}

/// For every pixel of the undistorted image, where to sample the distorted one.
#[derive(Debug, Clone)]
pub struct UndistortMap {
    width: u32,
    height: u32,
    source: Vec<(f32, f32)>,
}

impl UndistortMap {
    /// Builds the table for a camera: the output has the same size and intrinsics, no distortion.
    pub fn new(camera: &PinholeCamera) -> Self {
        let source = (0..camera.height)
            .flat_map(|v| (0..camera.width).map(move |u| (u, v)))
            .map(|(u, v)| {
                let x = (u as f64 - camera.cx) / camera.fx;
                let y = (v as f64 - camera.cy) / camera.fy;
                let (xd, yd) = camera.distortion.distort(x, y);
                ((camera.fx * xd + camera.cx) as f32, (camera.fy * yd + camera.cy) as f32)
            })
            .collect();
        Self { width: camera.width, height: camera.height, source }
    }

    /// Remaps an interleaved 8-bit image of `channels` channels; pixels that sample outside the
    /// source are 0. `src` and `dst` must both hold width × height × channels bytes.
    pub fn undistort_image(&self, src: &[u8], channels: usize, dst: &mut [u8]) -> Result<(), GeometryError> {
        let expected = self.width as usize * self.height as usize * channels;
        for (what, len) in [("source image", src.len()), ("destination image", dst.len())] {
            if len != expected {
                return Err(GeometryError::SizeMismatch {
                    what,
                    width: self.width,
                    height: self.height,
                    expected,
                    found: len,
                });
            }
        }
        let (w, h) = (self.width as usize, self.height as usize);
        for (i, &(sx, sy)) in self.source.iter().enumerate() {
            let out = &mut dst[i * channels..(i + 1) * channels];
            let (x0, y0) = (sx.floor(), sy.floor());
            if x0 < 0.0 || y0 < 0.0 || x0 as usize + 1 >= w || y0 as usize + 1 >= h {
                out.fill(0);
                continue;
            }
            let (ax, ay) = (sx - x0, sy - y0);
            let base = (y0 as usize * w + x0 as usize) * channels;
            let row = w * channels;
            for c in 0..channels {
                let p00 = src[base + c] as f32;
                let p10 = src[base + channels + c] as f32;
                let p01 = src[base + row + c] as f32;
                let p11 = src[base + row + channels + c] as f32;
                let top = p00 + (p10 - p00) * ax;
                let bottom = p01 + (p11 - p01) * ax;
                out[c] = (top + (bottom - top) * ay).round().clamp(0.0, 255.0) as u8;
            }
        }
        Ok(())
    }
}
