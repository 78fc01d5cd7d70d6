//! Depth noise models: how finely a depth sensor reports distance (its output step at z) and how
//! much a reading scatters (its axial σ at z and incidence θ), and from both the inlier band a
//! plane fit on its points needs. One model per sensor, shared by the simulator's depth sensor
//! and the applications that set thresholds from it; serde names it in a cell or config file
//! (`model = "kinect_v1"`, `model = "ideal"`, `model = "fixed"`).
//!
//! | figure | value | source |
//! | --- | --- | --- |
//! | Kinect v1 raw disparity | `d_k = 2842.5 (atan(z / 0.1236) − 1.1863)`, `z = 0.1236 tan(d_k / 2842.5 + 1.1863)`, 11 bits (0 and 2047 = no reading) | seed 003 Eq. 1 (Magnenat's fit) |
//! | Kinect v1 step | `q(z) = 0.1236 / 2842.5 · (1 + (z / 0.1236)²)`: 2.9 mm at 1 m, 11.4 mm at 2 m, 45 mm at 4 m | Eq. 1 differentiated; Khoshelham & Elberink 2012 report the same z² growth of the depth resolution |
//! | Kinect v1 σ | `σ(z, θ) = 0.0012 + 0.0019 (z − 0.4)² + 0.0001 / √z · θ² / (π/2 − θ)²` m (1.6 mm at 1 m, 6.1 mm at 2 m, at θ = 0), the total spread of the output, quantisation included | Nguyen, Izadi & Lovell 2012, fitted to Kinect v1 output; σ ∝ z² as Khoshelham & Elberink 2012 |

use crate::{DepthEncoding, GeometryError};
use serde::{Deserialize, Serialize};

/// Kinect v1 (PrimeSense structured light): Eq. 1 between raw disparity and depth, its step, and
/// the Nguyen et al. σ with settable coefficients (see the module table for the figures).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KinectV1Noise {
    /// σ at `sigma_z0`, normal incidence, metres (Nguyen et al. 2012: 0.0012).
    pub sigma_a: f64,
    /// Growth of σ with (z − `sigma_z0`)², 1/m (Nguyen et al. 2012: 0.0019).
    pub sigma_b: f64,
    /// Depth of the smallest σ, metres (Nguyen et al. 2012: 0.4).
    pub sigma_z0: f64,
}

impl Default for KinectV1Noise {
    fn default() -> Self {
        Self::NGUYEN_2012
    }
}

impl KinectV1Noise {
    /// Eq. 1's scale: raw counts per radian.
    pub const COUNTS_PER_RAD: f64 = 2842.5;
    /// Eq. 1's length, metres.
    pub const LENGTH_M: f64 = 0.1236;
    /// Eq. 1's offset, radians.
    pub const OFFSET_RAD: f64 = 1.1863;
    /// The coefficients Nguyen, Izadi & Lovell 2012 fitted to Kinect v1 output.
    pub const NGUYEN_2012: Self = Self { sigma_a: 0.0012, sigma_b: 0.0019, sigma_z0: 0.4 };

    /// Raw disparity of depth `z` (metres) by Eq. 1, before rounding to a count.
    pub fn disparity(z: f64) -> f64 {
        Self::COUNTS_PER_RAD * ((z / Self::LENGTH_M).atan() - Self::OFFSET_RAD)
    }

    /// Depth, metres, of a raw disparity by Eq. 1 (the inverse of [`KinectV1Noise::disparity`]).
    pub fn depth_m(disparity: f64) -> f64 {
        Self::LENGTH_M * (disparity / Self::COUNTS_PER_RAD + Self::OFFSET_RAD).tan()
    }

    /// The 11-bit raw value of depth `z`, `None` when it cannot be encoded
    /// ([`DepthEncoding::KinectV1Raw`]).
    pub fn encode(z: f64) -> Option<u16> {
        DepthEncoding::KinectV1Raw.encode(z)
    }

    /// Depth, metres, of an 11-bit raw value, `None` for "no reading"
    /// ([`DepthEncoding::KinectV1Raw`]).
    pub fn decode(raw: u16) -> Option<f64> {
        DepthEncoding::KinectV1Raw.decode(raw)
    }

    /// Depth step of one raw count at `z` (Eq. 1 differentiated), metres.
    pub fn step_m(z: f64) -> f64 {
        Self::LENGTH_M / Self::COUNTS_PER_RAD * (1.0 + (z / Self::LENGTH_M).powi(2))
    }

    /// Total axial σ at depth `z` and incidence `theta` (radians from the surface normal),
    /// quantisation included, metres.
    pub fn sigma_m(&self, z: f64, theta: f64) -> f64 {
        let angular = if theta > 0.0 {
            0.0001 / z.sqrt() * theta * theta / (std::f64::consts::FRAC_PI_2 - theta).max(1e-3).powi(2)
        } else {
            0.0
        };
        self.sigma_a + self.sigma_b * (z - self.sigma_z0).powi(2) + angular
    }
}

/// A depth sensor's output step and axial noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum DepthNoiseModel {
    /// Exact depth: no step, no noise.
    Ideal,
    /// The same step and σ at every depth and incidence (e.g. a sensor specified as "1 mm
    /// resolution, ±2 mm").
    Fixed {
        /// Output step, metres (0 = continuous).
        step_m: f64,
        /// Axial σ, metres.
        sigma_m: f64,
    },
    /// Kinect v1 structured light.
    KinectV1(KinectV1Noise),
}

impl DepthNoiseModel {
    /// Kinect v1 with the Nguyen et al. 2012 coefficients.
    pub const KINECT_V1: Self = Self::KinectV1(KinectV1Noise::NGUYEN_2012);

    /// Depth step of the output at `z`, metres (0 for continuous output).
    pub fn step_m(&self, z: f64) -> f64 {
        match self {
            Self::Ideal => 0.0,
            Self::Fixed { step_m, .. } => *step_m,
            Self::KinectV1(_) => KinectV1Noise::step_m(z),
        }
    }

    /// Total axial σ at depth `z` and incidence `theta` (radians), metres.
    pub fn sigma_m(&self, z: f64, theta: f64) -> f64 {
        match self {
            Self::Ideal => 0.0,
            Self::Fixed { sigma_m, .. } => *sigma_m,
            Self::KinectV1(k) => k.sigma_m(z, theta),
        }
    }

    /// Half-width of the band around a plane that holds its points at depth `z`:
    /// `sigmas` σ at normal incidence plus half a step, metres.
    pub fn inlier_band_m(&self, z: f64, sigmas: f64) -> f64 {
        sigmas * self.sigma_m(z, 0.0) + 0.5 * self.step_m(z)
    }

    /// How the sensor stores its readings in 16 bits: Kinect v1 raw disparity, one count per step
    /// for a fixed step, `None` for continuous output.
    pub fn encoding(&self) -> Option<DepthEncoding> {
        match self {
            Self::Ideal => None,
            Self::Fixed { step_m, .. } => (*step_m > 0.0).then_some(DepthEncoding::Scaled { metres_per_unit: *step_m }),
            Self::KinectV1(_) => Some(DepthEncoding::KinectV1Raw),
        }
    }

    /// Checks every figure is finite and not negative (for a model read from a file).
    pub fn validate(&self) -> Result<(), GeometryError> {
        let figures: Vec<(&'static str, f64)> = match self {
            Self::Ideal => vec![],
            Self::Fixed { step_m, sigma_m } => vec![("step_m", *step_m), ("sigma_m", *sigma_m)],
            Self::KinectV1(k) => vec![("sigma_a", k.sigma_a), ("sigma_b", k.sigma_b), ("sigma_z0", k.sigma_z0)],
        };
        match figures.into_iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
            Some((field, value)) => Err(GeometryError::InvalidDepthNoise { field, value }),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinect_v1_figures_of_the_module_table() {
        let k = DepthNoiseModel::KINECT_V1;
        for (z, step_mm) in [(1.0, 2.9), (2.0, 11.4), (4.0, 45.0)] {
            assert!((k.step_m(z) * 1e3 / step_mm - 1.0).abs() < 0.02, "step at {z} m: {}", k.step_m(z));
        }
        assert!((k.sigma_m(1.0, 0.0) - 0.001884).abs() < 1e-9);
        assert!((k.sigma_m(2.0, 0.0) - 0.006064).abs() < 1e-9);
        assert!(k.sigma_m(1.0, 1.0) > k.sigma_m(1.0, 0.5));
        // One count of Eq. 1 is one step.
        let z = 1.5;
        let d = KinectV1Noise::disparity(z);
        assert!((KinectV1Noise::depth_m(d) - z).abs() < 1e-12);
        assert!(((KinectV1Noise::depth_m(d + 1.0) - z) / KinectV1Noise::step_m(z) - 1.0).abs() < 0.01);
        let raw = KinectV1Noise::encode(z).unwrap();
        assert_eq!(raw as f64, d.round());
        assert!((KinectV1Noise::decode(raw).unwrap() - z).abs() < KinectV1Noise::step_m(z));
        assert_eq!(k.inlier_band_m(z, 3.0), 3.0 * k.sigma_m(z, 0.0) + 0.5 * k.step_m(z));
    }

    /// The sheet application's own Kinect v1 formulas, bit for bit.
    #[test]
    fn kinect_v1_matches_the_sheet_formulas_exactly() {
        let k = DepthNoiseModel::KINECT_V1;
        for z in [0.8f64, 1.0, 1.234_567, 1.7, 2.5, 4.0] {
            let sigma = 0.0012 + 0.0019 * (z - 0.4).powi(2);
            let step = 0.1236 / 2842.5 * (1.0 + (z / 0.1236).powi(2));
            assert_eq!(k.sigma_m(z, 0.0).to_bits(), sigma.to_bits());
            assert_eq!(k.step_m(z).to_bits(), step.to_bits());
            assert_eq!(k.inlier_band_m(z, 3.0).to_bits(), (3.0 * sigma + 0.5 * step).to_bits());
        }
    }

    #[test]
    fn ideal_and_fixed_models() {
        assert_eq!(DepthNoiseModel::Ideal.inlier_band_m(2.0, 3.0), 0.0);
        assert_eq!(DepthNoiseModel::Ideal.encoding(), None);
        let fixed = DepthNoiseModel::Fixed { step_m: 0.001, sigma_m: 0.002 };
        assert!((fixed.inlier_band_m(7.0, 3.0) - 0.0065).abs() < 1e-15);
        assert_eq!(fixed.encoding(), Some(DepthEncoding::MILLIMETRES));
        assert_eq!(DepthNoiseModel::Fixed { step_m: 0.0, sigma_m: 0.002 }.encoding(), None);
    }

    #[test]
    fn models_are_named_in_files_and_checked() {
        let k: DepthNoiseModel = serde_json::from_str(r#"{"model": "kinect_v1"}"#).unwrap();
        assert_eq!(k, DepthNoiseModel::KINECT_V1);
        let k: DepthNoiseModel = serde_json::from_str(r#"{"model": "kinect_v1", "sigma_b": 0.002}"#).unwrap();
        assert_eq!(k, DepthNoiseModel::KinectV1(KinectV1Noise { sigma_b: 0.002, ..KinectV1Noise::NGUYEN_2012 }));
        for model in [DepthNoiseModel::Ideal, DepthNoiseModel::Fixed { step_m: 0.001, sigma_m: 0.0015 }, k] {
            let text = serde_json::to_string(&model).unwrap();
            assert_eq!(serde_json::from_str::<DepthNoiseModel>(&text).unwrap(), model, "{text}");
            assert_eq!(model.validate(), Ok(()));
        }
        assert!(serde_json::from_str::<DepthNoiseModel>(r#"{"model": "kinect_v1", "sigma": 1}"#).is_err());
        assert!(serde_json::from_str::<DepthNoiseModel>(r#"{"model": "sonar"}"#).is_err());
        let bad = DepthNoiseModel::Fixed { step_m: 0.001, sigma_m: f64::NAN };
        assert!(matches!(bad.validate(), Err(GeometryError::InvalidDepthNoise { field: "sigma_m", .. })));
    }
}
