//! Pre-processing of seed 003 §3.2: the temporal median of N consecutive depth frames, computed
//! only where every frame has a reading (Fig. 4: more holes, but every kept depth is backed by
//! all N frames), and the world-frame region-of-interest crop (points outside x, y, z bounds
//! around the sheet, after Eq. 2 back-projection and Eq. 3 `base_from_camera`, are discarded).

use crate::TaskError;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sightline_geometry::{DepthImage, PinholeCamera, RigidTransform};

/// Largest number of frames [`temporal_median`] accepts.
pub const MAX_MEDIAN_FRAMES: usize = 32;

/// Per-pixel median of `depths` where every frame is valid, NaN elsewhere. For an even count
/// the median is the mean of the two middle values. All images must have the same size.
pub fn temporal_median(depths: &[&DepthImage]) -> Result<DepthImage, TaskError> {
    let Some(first) = depths.first() else {
        return Err(TaskError::BadInput { source_name: "temporal median".into(), message: "no frames".into() });
    };
    if depths.len() > MAX_MEDIAN_FRAMES {
        return Err(TaskError::BadInput {
            source_name: "temporal median".into(),
            message: format!("{} frames; at most {MAX_MEDIAN_FRAMES}", depths.len()),
        });
    }
    let (w, h) = (first.width(), first.height());
    for (i, d) in depths.iter().enumerate() {
        if d.width() != w || d.height() != h {
            return Err(TaskError::BadFrame {
                index: i,
                what: format!("depth is {}x{} but frame 0 of the median is {w}x{h}", d.width(), d.height()),
            });
        }
    }
    let n = depths.len();
    if n == 1 {
        return Ok((*first).clone());
    }
    let slices: Vec<&[f32]> = depths.iter().map(|d| d.as_slice()).collect();
    let mut out = vec![f32::NAN; w as usize * h as usize];
    out.par_chunks_mut(w.max(1) as usize).enumerate().for_each(|(row, chunk)| {
        let offset = row * w as usize;
        let mut values = [0f32; MAX_MEDIAN_FRAMES];
        'pixel: for (x, value) in chunk.iter_mut().enumerate() {
            for (k, s) in slices.iter().enumerate() {
                let z = s[offset + x];
                if z.is_nan() {
                    continue 'pixel;
                }
                values[k] = z;
            }
            *value = median_in_place(&mut values[..n]);
        }
    });
    DepthImage::new(w, h, out).map_err(TaskError::from)
}

/// Median of a short slice (sorted in place); a 3-element network for the common case.
#[inline]
fn median_in_place(values: &mut [f32]) -> f32 {
    match values.len() {
        3 => {
            let (a, b, c) = (values[0], values[1], values[2]);
            a.max(b).min(a.min(b).max(c))
        }
        n => {
            values.sort_unstable_by(f32::total_cmp);
            if n % 2 == 1 { values[n / 2] } else { 0.5 * (values[n / 2 - 1] + values[n / 2]) }
        }
    }
}

/// Axis-aligned box in the sheet (base) frame, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Roi {
    /// Lower corner `[x, y, z]`.
    pub min_m: [f64; 3],
    /// Upper corner `[x, y, z]`.
    pub max_m: [f64; 3],
}

impl Roi {
    /// True when the point lies inside (bounds included).
    #[inline]
    pub fn contains(&self, p: [f64; 3]) -> bool {
        (0..3).all(|k| p[k] >= self.min_m[k] && p[k] <= self.max_m[k])
    }
}

/// Sets to NaN every depth pixel whose point (Eq. 2, then `base_from_camera`, Eq. 3) falls
/// outside `roi`. The depth image must have the camera's size.
pub fn crop_to_roi(
    depth: &DepthImage,
    camera: &PinholeCamera,
    base_from_camera: &RigidTransform,
    roi: &Roi,
) -> Result<DepthImage, TaskError> {
    if depth.width() != camera.width || depth.height() != camera.height {
        return Err(TaskError::BadFrame {
            index: 0,
            what: format!(
                "depth is {}x{} but the depth camera is {}x{}",
                depth.width(),
                depth.height(),
                camera.width,
                camera.height
            ),
        });
    }
    let rays = RayTable::new(camera);
    let m = base_from_camera.to_matrix();
    let w = camera.width as usize;
    let mut out = depth.as_slice().to_vec();
    out.par_chunks_mut(w.max(1)).enumerate().for_each(|(row, chunk)| {
        for (x, z) in chunk.iter_mut().enumerate() {
            if z.is_nan() {
                continue;
            }
            let (rx, ry) = rays.get(row * w + x);
            let zc = *z as f64;
            let (px, py, pz) = (rx * zc, ry * zc, zc);
            let p = [
                m[(0, 0)] * px + m[(0, 1)] * py + m[(0, 2)] * pz + m[(0, 3)],
                m[(1, 0)] * px + m[(1, 1)] * py + m[(1, 2)] * pz + m[(1, 3)],
                m[(2, 0)] * px + m[(2, 1)] * py + m[(2, 2)] * pz + m[(2, 3)],
            ];
            if !roi.contains(p) {
                *z = f32::NAN;
            }
        }
    });
    DepthImage::new(camera.width, camera.height, out).map_err(TaskError::from)
}

/// Normalized, undistorted ray `(x/z, y/z)` of every pixel of a camera (pixel centres at integer
/// coordinates), computed once.
#[derive(Debug, Clone)]
pub struct RayTable {
    camera: PinholeCamera,
    rays: Vec<(f64, f64)>,
}

impl RayTable {
    /// Computes the table.
    pub fn new(camera: &PinholeCamera) -> Self {
        let mut rays = Vec::with_capacity(camera.pixel_count());
        for v in 0..camera.height {
            for u in 0..camera.width {
                rays.push(camera.normalized(&sightline_geometry::Pixel::new(u as f64, v as f64)));
            }
        }
        Self { camera: *camera, rays }
    }

    /// The camera.
    pub fn camera(&self) -> &PinholeCamera {
        &self.camera
    }

    /// Ray of pixel index `v * width + u`.
    #[inline]
    pub fn get(&self, index: usize) -> (f64, f64) {
        self.rays[index]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_only_where_every_frame_is_valid() {
        let a = DepthImage::new(3, 1, vec![1.0, 1.0, f32::NAN]).unwrap();
        let b = DepthImage::new(3, 1, vec![2.0, 5.0, 1.0]).unwrap();
        let c = DepthImage::new(3, 1, vec![3.0, 0.0, 1.0]).unwrap();
        let m = temporal_median(&[&a, &b, &c]).unwrap();
        assert_eq!(m.get(0, 0), Some(2.0));
        assert_eq!(m.get(1, 0), None, "0 is invalid in frame 2");
        assert_eq!(m.get(2, 0), None);
        let even = temporal_median(&[&a, &b]).unwrap();
        assert_eq!(even.get(0, 0), Some(1.5));
    }

    #[test]
    fn median_rejects_mixed_sizes() {
        let a = DepthImage::new(3, 1, vec![1.0; 3]).unwrap();
        let b = DepthImage::new(1, 3, vec![1.0; 3]).unwrap();
        let err = temporal_median(&[&a, &b]).unwrap_err().to_string();
        assert!(err.contains("frame 1") && err.contains("1x3"), "{err}");
    }

    #[test]
    fn median_network_matches_sort() {
        for v in [[1.0, 2.0, 3.0], [3.0, 1.0, 2.0], [2.0, 3.0, 1.0], [1.0, 1.0, 0.5], [5.0, -1.0, 5.0]] {
            let mut a = v;
            let mut s = v.to_vec();
            s.sort_by(f32::total_cmp);
            assert_eq!(median_in_place(&mut a), s[1], "{v:?}");
        }
    }

    #[test]
    fn roi_crop_removes_points_outside() {
        let camera = PinholeCamera::new(4, 1, 100.0, 100.0, 1.5, 0.0);
        let depth = DepthImage::new(4, 1, vec![1.0, 1.0, 2.0, 1.0]).unwrap();
        let roi = Roi { min_m: [-1.0, -1.0, 0.5], max_m: [1.0, 1.0, 1.5] };
        let cropped = crop_to_roi(&depth, &camera, &RigidTransform::identity(), &roi).unwrap();
        assert_eq!(cropped.get(0, 0), Some(1.0));
        assert_eq!(cropped.get(2, 0), None);
        let wrong = DepthImage::new(2, 2, vec![1.0; 4]).unwrap();
        let err = crop_to_roi(&wrong, &camera, &RigidTransform::identity(), &roi).unwrap_err().to_string();
        assert!(err.contains("2x2") && err.contains("4x1"), "{err}");
    }
}
