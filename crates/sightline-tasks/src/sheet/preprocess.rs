//! Pre-processing of seed 003 §3.2: the temporal median of N consecutive depth frames, computed
//! only where every frame has a reading (Fig. 4: more holes, but every kept depth is backed by
//! all N frames), and the world-frame region-of-interest crop (points outside x, y, z bounds
//! around the sheet, after Eq. 2 back-projection and Eq. 3 `base_from_camera`, are discarded).
//! The back-projection is sightline-geometry's [`BackProjector`] (rays computed once per camera).

use crate::TaskError;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sightline_geometry::cloud::{BackProjector, OrganizedCloud};
use sightline_geometry::{DepthImage, PinholeCamera, RigidTransform, median_in_place};

/// Largest number of frames [`temporal_median`] and [`temporal_mean`] accept.
pub const MAX_MEDIAN_FRAMES: usize = 32;

/// Per-pixel median of `depths` where every frame is valid, NaN elsewhere. For an even count
/// the median is the mean of the two middle values. All images must have the same size.
pub fn temporal_median(depths: &[&DepthImage]) -> Result<DepthImage, TaskError> {
    temporal_reduce(depths, "temporal median", |values| median_in_place(values).unwrap_or(f32::NAN))
}

/// Per-pixel mean of `depths` where every frame is valid, NaN elsewhere (the pixels of
/// [`temporal_median`]). Not robust to a stray reading as the median is, but not quantized: the
/// Kinect v1 rounds disparity after its noise, so the mean of N frames resolves depth steps
/// finer than one raw count, which the median (a raw count's depth) cannot.
pub fn temporal_mean(depths: &[&DepthImage]) -> Result<DepthImage, TaskError> {
    temporal_reduce(depths, "temporal mean", |values| values.iter().sum::<f32>() / values.len() as f32)
}

/// `reduce` over each pixel's values in `depths` where every frame is valid (at most
/// [`MAX_MEDIAN_FRAMES`], all of one size; `what` names the filter in errors).
fn temporal_reduce(
    depths: &[&DepthImage],
    what: &str,
    reduce: impl Fn(&mut [f32]) -> f32 + Sync,
) -> Result<DepthImage, TaskError> {
    let Some(first) = depths.first() else {
        return Err(TaskError::BadInput { source_name: what.into(), message: "no frames".into() });
    };
    if depths.len() > MAX_MEDIAN_FRAMES {
        return Err(TaskError::BadInput {
            source_name: what.into(),
            message: format!("{} frames; at most {MAX_MEDIAN_FRAMES}", depths.len()),
        });
    }
    let (w, h) = (first.width(), first.height());
    for (i, d) in depths.iter().enumerate() {
        if d.width() != w || d.height() != h {
            return Err(TaskError::BadFrame {
                index: i,
                what: format!("depth is {}x{} but frame 0 of the {what} is {w}x{h}", d.width(), d.height()),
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
            *value = reduce(&mut values[..n]);
        }
    });
    DepthImage::new(w, h, out).map_err(TaskError::from)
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

/// Back-projects `depth` (Eq. 2, with `projector`'s precomputed rays — sightline-geometry's
/// [`BackProjector`]) into `cloud` (camera frame, buffers reused) and marks invalid every point
/// that falls outside `roi` once moved to the base frame by `base_from_camera` (Eq. 3). The depth
/// image must have the projector camera's size. Runs on the current rayon pool.
pub fn crop_to_roi_into(
    depth: &DepthImage,
    projector: &BackProjector,
    base_from_camera: &RigidTransform,
    roi: &Roi,
    cloud: &mut OrganizedCloud,
) -> Result<(), TaskError> {
    let camera = projector.camera();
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
    projector.project_into(depth, cloud)?;
    let m = base_from_camera.to_matrix().cast::<f32>();
    let (lo, hi) = (roi.min_m.map(|v| v as f32), roi.max_m.map(|v| v as f32));
    const CHUNK: usize = 8192;
    cloud.points.par_chunks(CHUNK).zip(cloud.valid.par_chunks_mut(CHUNK)).for_each(|(points, valid)| {
        for (p, ok) in points.iter().zip(valid.iter_mut()) {
            if !*ok {
                continue;
            }
            let b = [
                m[(0, 0)] * p.x + m[(0, 1)] * p.y + m[(0, 2)] * p.z + m[(0, 3)],
                m[(1, 0)] * p.x + m[(1, 1)] * p.y + m[(1, 2)] * p.z + m[(1, 3)],
                m[(2, 0)] * p.x + m[(2, 1)] * p.y + m[(2, 2)] * p.z + m[(2, 3)],
            ];
            *ok = (0..3).all(|k| b[k] >= lo[k] && b[k] <= hi[k]);
        }
    });
    Ok(())
}

/// As [`crop_to_roi_into`], returning the cropped depth (NaN outside the ROI or without a
/// reading). Builds a [`BackProjector`] per call: keep one (or a
/// [`super::SheetAnalyzer`]) for streams.
pub fn crop_to_roi(
    depth: &DepthImage,
    camera: &PinholeCamera,
    base_from_camera: &RigidTransform,
    roi: &Roi,
) -> Result<DepthImage, TaskError> {
    let projector = BackProjector::new(camera);
    let mut cloud = OrganizedCloud { width: 0, height: 0, points: Vec::new(), valid: Vec::new() };
    crop_to_roi_into(depth, &projector, base_from_camera, roi, &mut cloud)?;
    cloud_depth(&cloud)
}

/// The camera-frame z of each valid point of an organized cloud, NaN elsewhere (the cropped
/// depth map, for Fig. 6b).
pub fn cloud_depth(cloud: &OrganizedCloud) -> Result<DepthImage, TaskError> {
    let z = cloud.points.iter().zip(&cloud.valid).map(|(p, v)| if *v { p.z } else { f32::NAN }).collect();
    DepthImage::new(cloud.width, cloud.height, z).map_err(TaskError::from)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three frames of three pixels: valid in all at the first, 0 (invalid) in the third frame
    /// at the second, NaN in the first frame at the third.
    fn three_frames() -> [DepthImage; 3] {
        [vec![1.0, 1.0, f32::NAN], vec![2.0, 5.0, 1.0], vec![3.0, 0.0, 1.0]].map(|v| DepthImage::new(3, 1, v).unwrap())
    }

    #[test]
    fn median_only_where_every_frame_is_valid() {
        let [a, b, c] = three_frames();
        let m = temporal_median(&[&a, &b, &c]).unwrap();
        assert_eq!(m.get(0, 0), Some(2.0));
        assert_eq!(m.get(1, 0), None, "0 is invalid in frame 2");
        assert_eq!(m.get(2, 0), None);
        let even = temporal_median(&[&a, &b]).unwrap();
        assert_eq!(even.get(0, 0), Some(1.5));
    }

    #[test]
    fn mean_where_the_median_is() {
        let [a, b, c] = three_frames();
        let m = temporal_mean(&[&a, &b, &c]).unwrap();
        assert_eq!(m.get(0, 0), Some(2.0));
        assert_eq!((m.get(1, 0), m.get(2, 0)), (None, None));
        // Three readings a raw count apart: the median is one of them, the mean between.
        let steps = [1.700, 1.708, 1.708].map(|z| DepthImage::new(1, 1, vec![z]).unwrap());
        let frames: Vec<&DepthImage> = steps.iter().collect();
        assert_eq!(temporal_median(&frames).unwrap().get(0, 0), Some(1.708));
        let mean = temporal_mean(&frames).unwrap().get(0, 0).unwrap();
        assert!((mean - 1.70533).abs() < 1e-4, "{mean}");
        let err = temporal_mean(&[&a, &DepthImage::new(1, 3, vec![1.0; 3]).unwrap()]).unwrap_err().to_string();
        assert!(err.contains("temporal mean") && err.contains("1x3"), "{err}");
    }

    #[test]
    fn median_rejects_mixed_sizes() {
        let a = DepthImage::new(3, 1, vec![1.0; 3]).unwrap();
        let b = DepthImage::new(1, 3, vec![1.0; 3]).unwrap();
        let err = temporal_median(&[&a, &b]).unwrap_err().to_string();
        assert!(err.contains("frame 1") && err.contains("1x3"), "{err}");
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
