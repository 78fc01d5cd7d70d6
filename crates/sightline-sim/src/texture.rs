//! Textures as mip pyramids of linear RGB, sampled trilinearly at the level that matches the
//! pixel's footprint on the surface (the camera integrates over its pixel; without filtering a
//! minified print would alias into features no real camera sees).

use image::RgbImage;
use sightline_marks::srgb_to_linear_lut;

#[derive(Debug, Clone)]
struct Level {
    width: usize,
    height: usize,
    texels: Vec<[f32; 3]>,
}

/// A mip-mapped linear RGB texture.
#[derive(Debug, Clone)]
pub(crate) struct Texture {
    levels: Vec<Level>,
}

impl Texture {
    /// From linear texels.
    pub fn from_linear(width: usize, height: usize, texels: Vec<[f32; 3]>) -> Self {
        let mut levels = vec![Level { width, height, texels }];
        while let Some(last) = levels.last() {
            if last.width <= 1 && last.height <= 1 {
                break;
            }
            let (w, h) = ((last.width / 2).max(1), (last.height / 2).max(1));
            let mut texels = Vec::with_capacity(w * h);
            for y in 0..h {
                for x in 0..w {
                    let mut acc = [0.0f32; 3];
                    let mut n = 0.0;
                    for dy in 0..2 {
                        for dx in 0..2 {
                            let (sx, sy) = ((2 * x + dx).min(last.width - 1), (2 * y + dy).min(last.height - 1));
                            let t = last.texels[sy * last.width + sx];
                            for c in 0..3 {
                                acc[c] += t[c];
                            }
                            n += 1.0;
                        }
                    }
                    texels.push(acc.map(|v| v / n));
                }
            }
            levels.push(Level { width: w, height: h, texels });
        }
        Self { levels }
    }

    /// From an sRGB image.
    pub fn from_srgb(image: &RgbImage) -> Self {
        let lut = srgb_to_linear_lut();
        let texels = image.pixels().map(|p| [lut[p[0] as usize], lut[p[1] as usize], lut[p[2] as usize]]).collect();
        Self::from_linear(image.width() as usize, image.height() as usize, texels)
    }

    /// Size of the finest level.
    pub fn size(&self) -> (usize, usize) {
        (self.levels[0].width, self.levels[0].height)
    }

    /// Samples at uv (0–1, clamped; v down) for a footprint of `texels_per_pixel` finest texels.
    pub fn sample(&self, u: f64, v: f64, texels_per_pixel: f64) -> [f32; 3] {
        let lod = texels_per_pixel.max(1.0).log2().min((self.levels.len() - 1) as f64);
        let l0 = lod as usize; // lod ≥ 0: truncation is floor
        let a = (lod - l0 as f64) as f32;
        let s0 = self.bilinear(l0, u, v);
        if a <= 1e-3 || l0 + 1 >= self.levels.len() {
            return s0;
        }
        let s1 = self.bilinear(l0 + 1, u, v);
        [s0[0] + (s1[0] - s0[0]) * a, s0[1] + (s1[1] - s0[1]) * a, s0[2] + (s1[2] - s0[2]) * a]
    }

    fn bilinear(&self, level: usize, u: f64, v: f64) -> [f32; 3] {
        let l = &self.levels[level];
        // Texel centres at (i + 0.5) / width.
        let x = (u.clamp(0.0, 1.0) * l.width as f64 - 0.5).clamp(0.0, (l.width - 1) as f64);
        let y = (v.clamp(0.0, 1.0) * l.height as f64 - 0.5).clamp(0.0, (l.height - 1) as f64);
        let (x0, y0) = (x as usize, y as usize); // x, y ≥ 0: truncation is floor
        let (x1, y1) = ((x0 + 1).min(l.width - 1), (y0 + 1).min(l.height - 1));
        let (ax, ay) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
        let t = |xx: usize, yy: usize| l.texels[yy * l.width + xx];
        let (p00, p10, p01, p11) = (t(x0, y0), t(x1, y0), t(x0, y1), t(x1, y1));
        let mut out = [0.0f32; 3];
        for c in 0..3 {
            let top = p00[c] + (p10[c] - p00[c]) * ax;
            let bottom = p01[c] + (p11[c] - p01[c]) * ax;
            out[c] = top + (bottom - top) * ay;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coarse_levels_average_a_checker_to_grey() {
        let texels: Vec<[f32; 3]> =
            (0..64 * 64).map(|i| if ((i % 64) + (i / 64)) % 2 == 0 { [1.0; 3] } else { [0.0; 3] }).collect();
        let tex = Texture::from_linear(64, 64, texels);
        let fine = tex.sample(0.5 / 64.0, 0.5 / 64.0, 1.0);
        assert!((fine[0] - 1.0).abs() < 1e-6);
        let coarse = tex.sample(0.3, 0.7, 16.0);
        assert!((coarse[0] - 0.5).abs() < 1e-6);
    }
}
