//! The least squares of a part's plane in disparity space, `1/z = a·x/z + b·y/z + c` (step 3 of
//! [`super::analyzer`]), on the points of the median moved to the temporal mean's depth.

use nalgebra::{Matrix3, Point3, Vector3};
use sightline_geometry::DepthImage;
use sightline_geometry::DepthNoiseModel;
use sightline_geometry::cloud::OrganizedCloud;

/// The temporal mean behind a median ([`temporal_mean`](super::temporal_mean)) and how many
/// frames it averages: the finer depth for the planes' least squares and for the floor below an
/// empty cut-out ([`super::analyzer`], steps 3 and 6). It may average more frames than the median
/// (a second look at an empty cut-out, [`SheetConfig::second_look_frames`](super::SheetConfig::second_look_frames)).
#[derive(Debug, Clone, Copy)]
pub struct FrameMean<'a> {
    /// Per-pixel mean depth, the median's size.
    pub depth: &'a DepthImage,
    /// Frames averaged.
    pub frames: usize,
}

/// The median's point `i` moved along its ray to the temporal mean's depth ([`super::analyzer`],
/// steps 3 and 6). The median's point without a mean, or where the mean lies more than one raw count
/// from the median (one step of the depth `noise`): a stray reading in one frame drags the mean but not the median.
#[inline]
pub(super) fn at_mean_depth(
    (cloud, mean): (&OrganizedCloud, Option<FrameMean<'_>>),
    noise: &DepthNoiseModel,
    i: usize,
) -> Point3<f32> {
    let point = cloud.points[i];
    match mean.map(|m| m.depth.as_slice()[i]) {
        Some(z) if ((z - point.z) as f64).abs() <= noise.step_m(point.z as f64) => point * (z / point.z),
        _ => point,
    }
}

/// Sums for the disparity-space plane `1/z = a·x/z + b·y/z + c`.
#[derive(Default)]
pub(super) struct DisparitySums {
    ata: Matrix3<f64>,
    atb: Vector3<f64>,
}

impl DisparitySums {
    #[inline]
    pub(super) fn add(&mut self, p: &Point3<f32>) {
        let z = p.z as f64;
        if z.is_nan() || z <= 0.0 {
            return;
        }
        let row = Vector3::new(p.x as f64 / z, p.y as f64 / z, 1.0);
        self.ata += row * row.transpose();
        self.atb += row / z;
    }

    /// Normal (unit) and offset of `n·p + d = 0` in the camera frame.
    pub(super) fn solve(&self) -> Option<(Vector3<f64>, f64)> {
        let abc = self.ata.lu().solve(&self.atb)?;
        let norm = abc.norm();
        (norm.is_finite() && norm > 1e-12).then(|| (abc / norm, -1.0 / norm))
    }
}

/// The disparity-space plane of `points[inliers]`.
pub(super) fn disparity_plane(points: &[Point3<f32>], inliers: &[usize]) -> Option<(Vector3<f64>, f64)> {
    let mut sums = DisparitySums::default();
    for &i in inliers {
        sums.add(&points[i]);
    }
    sums.solve()
}
