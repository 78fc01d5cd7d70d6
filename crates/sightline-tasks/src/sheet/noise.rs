//! The Kinect v1 depth noise the sheet analysis sizes its tolerances by: the axial σ at normal
//! incidence (Nguyen et al. 2012) and the depth step of one raw count (the derivative of seed 003's
//! Eq. 1), for the RANSAC threshold, the floor-level band and the standard error of [`super::landing`].

/// Kinect v1 axial σ (Nguyen et al. 2012, at normal incidence) plus half the Eq. 1 quantisation
/// step, for the default RANSAC threshold.
pub fn kinect_v1_threshold_m(z: f64) -> f64 {
    (3.0 * kinect_v1_sigma_m(z) + 0.5 * kinect_v1_step_m(z)).max(0.004)
}

/// Kinect v1 axial σ at depth `z` and normal incidence (Nguyen et al. 2012), metres.
pub fn kinect_v1_sigma_m(z: f64) -> f64 {
    0.0012 + 0.0019 * (z - 0.4).powi(2)
}

/// Depth step of one Kinect v1 raw count at depth `z` (Eq. 1's derivative), metres.
pub(super) fn kinect_v1_step_m(z: f64) -> f64 {
    0.1236 / 2842.5 * (1.0 + (z / 0.1236).powi(2))
}
