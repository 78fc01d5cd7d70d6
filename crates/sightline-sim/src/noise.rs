//! Seeded randomness for rendering: one ChaCha8 stream per (seed, purpose, image row), so a row's
//! noise does not depend on which thread renders it, and a fast standard normal from a table of
//! 4096 equal-probability bins (each bin's conditional mean, rescaled to unit variance exactly).

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::OnceLock;

/// Purposes, so streams for different effects never coincide.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Stream {
    ColorNoise = 1,
    DepthNoise = 2,
    DepthDropout = 3,
    DepthField = 4,
    Scene = 5,
}

/// A generator for one row (or one scene) of one purpose.
pub(crate) fn rng(seed: u64, stream: Stream, index: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&(stream as u64).to_le_bytes());
    key[16..24].copy_from_slice(&index.to_le_bytes());
    key[24..32].copy_from_slice(b"sightsim");
    ChaCha8Rng::from_seed(key)
}

const TABLE_BITS: u32 = 12;
const TABLE_SIZE: usize = 1 << TABLE_BITS;

fn table() -> &'static [f32; TABLE_SIZE] {
    static TABLE: OnceLock<Box<[f32; TABLE_SIZE]>> = OnceLock::new();
    TABLE.get_or_init(|| {
        // Conditional mean of N(0,1) over the bin [q_i, q_{i+1}] of equal probability 1/n:
        // E = n (φ(q_i) − φ(q_{i+1})).
        let n = TABLE_SIZE as f64;
        let phi = |x: f64| (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt();
        let q: Vec<f64> = (0..=TABLE_SIZE)
            .map(|i| {
                if i == 0 {
                    f64::NEG_INFINITY
                } else if i == TABLE_SIZE {
                    f64::INFINITY
                } else {
                    inverse_normal_cdf(i as f64 / n)
                }
            })
            .collect();
        let means: Vec<f64> = (0..TABLE_SIZE)
            .map(|i| {
                let a = if q[i].is_finite() { phi(q[i]) } else { 0.0 };
                let b = if q[i + 1].is_finite() { phi(q[i + 1]) } else { 0.0 };
                n * (a - b)
            })
            .collect();
        let var = means.iter().map(|m| m * m).sum::<f64>() / n;
        let scale = 1.0 / var.sqrt();
        let mut t = Box::new([0.0f32; TABLE_SIZE]);
        for (dst, m) in t.iter_mut().zip(&means) {
            *dst = (m * scale) as f32;
        }
        t
    })
}

/// Acklam's rational approximation of the standard normal quantile (relative error < 1.2e-9).
fn inverse_normal_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -39.696_830_286_653_76,
        220.946_098_424_520_5,
        -275.928_510_446_968_7,
        138.357_751_867_269,
        -30.664_798_066_147_16,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -54.476_098_798_224_06,
        161.585_836_858_040_9,
        -155.698_979_859_886_6,
        66.801_311_887_719_72,
        -13.280_681_552_885_72,
    ];
    const C: [f64; 6] = [
        -0.007_784_894_002_430_293,
        -0.322_396_458_041_136_5,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] =
        [0.007_784_695_709_041_462, 0.322_467_129_070_039_8, 2.445_134_137_142_996, 3.754_408_661_907_416];
    let low = 0.02425;
    if p < low {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - low {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -inverse_normal_cdf(1.0 - p)
    }
}

/// Draws standard normals five at a time from one 64-bit word.
pub(crate) struct Normals<'a, R: RngCore> {
    rng: &'a mut R,
    word: u64,
    left: u32,
    table: &'static [f32; TABLE_SIZE],
}

impl<'a, R: RngCore> Normals<'a, R> {
    pub fn new(rng: &'a mut R) -> Self {
        Self { rng, word: 0, left: 0, table: table() }
    }

    #[inline]
    pub fn next(&mut self) -> f32 {
        if self.left == 0 {
            self.word = self.rng.next_u64();
            self.left = 5;
        }
        let index = (self.word & (TABLE_SIZE as u64 - 1)) as usize;
        self.word >>= TABLE_BITS;
        self.left -= 1;
        self.table[index]
    }

    /// A uniform in [0, 1).
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// Standard normal CDF (Abramowitz–Stegun 7.1.26 erf, |error| < 1.5e-7).
pub(crate) fn normal_cdf(x: f64) -> f64 {
    let z = x.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * z);
    let poly =
        t * (0.254_829_592 + t * (-0.284_496_736 + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erf = 1.0 - poly * (-z * z).exp();
    if x >= 0.0 { 0.5 * (1.0 + erf) } else { 0.5 * (1.0 - erf) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_normals_have_unit_variance_and_zero_mean() {
        let mut r = rng(7, Stream::Scene, 0);
        let mut normals = Normals::new(&mut r);
        let n = 200_000;
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let x = normals.next() as f64;
            s += x;
            s2 += x * x;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "var {var}");
        assert!((normal_cdf(1.0) - 0.841_344_7).abs() < 1e-6);
    }
}
