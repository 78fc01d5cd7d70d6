//! Bilinear resampling of a colour image through a fixed look-up table (OpenCV's `remap` with
//! `INTER_LINEAR` and 8-bit fixed-point weights): the caller maps each output pixel to a
//! source point once, and every frame is then one pass over the table. The labware top view
//! (sightline-tasks) is built on it.
//!
//! Weights are in 1/256 and the result rounds half up, `((t·(256 − w_y) + b·w_y + 2¹⁵) >> 16)`
//! with `t`, `b` the rows' horizontal blends. The grey output is the luma of that colour as
//! the `image` crate computes it (`(2126 R + 7152 G + 722 B) / 10000`), so that
//! [`BilinearMap::remap_luma`] equals converting [`BilinearMap::remap_rgb`] byte for byte.
//!
//! With AVX2 ([`Kernel::Avx2`] and above, on a CPU that has it, checked at run time), the grey
//! kernel takes eight output pixels at a time: four gathers fetch the
//! 2×2 neighbourhoods, the horizontal blends are one `vpmaddwd` per channel, and the luma's
//! division by 10 000 is an `f32` division, exact here (module tests). Hand-written because
//! the scalar loop does not vectorize (each pixel reads from its own source place) and no
//! crate offers a fixed-table remap.

use crate::kernel::{Kernel, default_kernel};
use image::{GrayImage, RgbImage};

/// A source point per output pixel (the default: an empty map), for [`BilinearMap::remap_rgb`] and
/// [`BilinearMap::remap_luma`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BilinearMap {
    width: u32,
    height: u32,
    source_width: u32,
    source_height: u32,
    /// Per output pixel: the top-left source pixel, `y · source_width + x` (`u32::MAX` = no
    /// source: black).
    index: Vec<u32>,
    /// Per output pixel: the weights of the right column and of the bottom row, in 1/256.
    weights: Vec<[u8; 2]>,
}

impl BilinearMap {
    /// The map of a `width × height` output from a `source_width × source_height` image:
    /// `point(u, v)` is the source point (pixel centres at integers) seen by output pixel
    /// `(u, v)`, or `None`. Points whose 2×2 neighbourhood leaves the source give black.
    pub fn new(
        (width, height): (u32, u32),
        (source_width, source_height): (u32, u32),
        mut point: impl FnMut(u32, u32) -> Option<(f64, f64)>,
    ) -> Self {
        let count = width as usize * height as usize;
        let (mut index, mut weights) = (Vec::with_capacity(count), Vec::with_capacity(count));
        let (right, bottom) = (f64::from(source_width) - 1.0, f64::from(source_height) - 1.0);
        for v in 0..height {
            for u in 0..width {
                let entry = point(u, v)
                    .filter(|&(x, y)| x >= 0.0 && y >= 0.0 && x < right && y < bottom)
                    .map(|(x, y)| {
                        let (x0, y0) = (x.floor(), y.floor());
                        let weight = |f: f64| (f * 256.0).round().min(255.0) as u8;
                        (y0 as u32 * source_width + x0 as u32, [weight(x - x0), weight(y - y0)])
                    })
                    .unwrap_or((u32::MAX, [0, 0]));
                index.push(entry.0);
                weights.push(entry.1);
            }
        }
        Self { width, height, source_width, source_height, index, weights }
    }

    /// Whether `image` has the source size this map was built for.
    fn fits(&self, image: &RgbImage) -> bool {
        image.dimensions() == (self.source_width, self.source_height)
    }

    /// The resampled colour image; all black when `image` is not of the source size.
    pub fn remap_rgb(&self, image: &RgbImage) -> RgbImage {
        let mut out = RgbImage::new(self.width, self.height);
        if self.fits(image) {
            let row = self.source_width as usize * 3;
            for (px, (&index, &weights)) in out.chunks_exact_mut(3).zip(self.index.iter().zip(&self.weights)) {
                if index != u32::MAX {
                    px.copy_from_slice(&sample(image.as_raw(), row, index, weights));
                }
            }
        }
        out
    }

    /// The resampled image in grey, equal to converting [`BilinearMap::remap_rgb`]'s; all black
    /// when `image` is not of the source size. With [`default_kernel`]'s code.
    pub fn remap_luma(&self, image: &RgbImage) -> GrayImage {
        self.remap_luma_with(image, default_kernel())
    }

    /// [`BilinearMap::remap_luma`] with `kernel`'s code: AVX2 for [`Kernel::Avx2`] and above
    /// on a CPU with AVX2, scalar otherwise. The same image for every kernel.
    pub fn remap_luma_with(&self, image: &RgbImage, kernel: Kernel) -> GrayImage {
        let mut out = GrayImage::new(self.width, self.height);
        if self.fits(image) {
            #[cfg(target_arch = "x86_64")]
            if kernel >= Kernel::Avx2 && std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: AVX2 detected on the line above, all that `remap_luma_avx2` asks for.
                unsafe { self.remap_luma_avx2(image.as_raw(), &mut out) };
                return out;
            }
            let _ = kernel;
            self.remap_luma_scalar(image.as_raw(), &mut out, 0);
        }
        out
    }

    /// Scalar grey resampling of output pixels `first..`.
    fn remap_luma_scalar(&self, src: &[u8], out: &mut [u8], first: usize) {
        let row = self.source_width as usize * 3;
        let pixels = self.index.iter().zip(&self.weights).skip(first);
        for (px, (&index, &weights)) in out[first..].iter_mut().zip(pixels) {
            if index != u32::MAX {
                *px = luma(sample(src, row, index, weights));
            }
        }
    }

    /// [`BilinearMap::remap_luma`] with AVX2, eight pixels at a time (module doc). Blocks whose
    /// last gather could read past the image's end, and the last `len % 8` pixels, go through
    /// the scalar loop.
    ///
    /// # Safety
    ///
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn remap_luma_avx2(&self, src: &[u8], out: &mut [u8]) {
        use std::arch::x86_64::{
            __m128i, __m256i, _mm_storel_epi64, _mm256_add_epi32, _mm256_and_si256, _mm256_andnot_si256,
            _mm256_castsi256_si128, _mm256_cmpeq_epi32, _mm256_cmpgt_epi32, _mm256_cvtepi32_ps, _mm256_cvtepu16_epi32,
            _mm256_cvttps_epi32, _mm256_div_ps, _mm256_i32gather_epi32, _mm256_loadu_si256, _mm256_madd_epi16,
            _mm256_movemask_epi8, _mm256_mullo_epi32, _mm256_or_si256, _mm256_packus_epi16, _mm256_packus_epi32,
            _mm256_permutevar8x32_epi32, _mm256_set1_epi32, _mm256_set1_ps, _mm256_setr_epi32, _mm256_slli_epi32,
            _mm256_srli_epi32, _mm256_sub_epi32,
        };
        // The stores below write `out[at..at + 8]` for every block of the table.
        assert_eq!(out.len(), self.index.len(), "one output byte per table entry");
        let row = self.source_width as usize * 3;
        // A gather element reads 4 bytes: the bottom-right one of pixel `i` reads up to byte
        // `3i + row + 6`, one past what the scalar loop reads. Blocks with a larger index go
        // scalar (in practice only a neighbourhood touching the image's last pixel). The
        // gathers take 32-bit signed byte offsets, so images of 2 GB and more go scalar too.
        let limit = src.len().checked_sub(row + 7).and_then(|n| i32::try_from(n / 3).ok());
        let Some(limit) = limit.filter(|_| i32::try_from(src.len()).is_ok()) else {
            self.remap_luma_scalar(src, out, 0);
            return;
        };
        let byte = _mm256_set1_epi32(0xFF);
        let (full, limit_v, none) = (_mm256_set1_epi32(256), _mm256_set1_epi32(limit), _mm256_set1_epi32(-1));
        let (three, row_v, round) = (_mm256_set1_epi32(3), _mm256_set1_epi32(row as i32), _mm256_set1_epi32(1 << 15));
        let luma_weights = [2126, 7152, 722].map(|w| _mm256_set1_epi32(w));
        let divisor = _mm256_set1_ps(10_000.0);
        // Byte 0 of each 32-bit lane, in order, after the two packs (which work per 128 bits).
        let order = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
        let base = src.as_ptr().cast::<i32>();
        let blocks = self.index.len() / 8;
        for k in 0..blocks {
            let at = 8 * k;
            // SAFETY: `at + 8 ≤ index.len() = weights.len()`: 32 bytes of u32 and 16 of
            // [u8; 2], unaligned loads.
            let (index, weights) = unsafe {
                (
                    _mm256_loadu_si256(self.index.as_ptr().add(at).cast::<__m256i>()),
                    _mm256_cvtepu16_epi32(std::ptr::read_unaligned(self.weights.as_ptr().add(at).cast::<__m128i>())),
                )
            };
            let outside = _mm256_cmpeq_epi32(index, none);
            // Signed compare: every index but `u32::MAX` is below 2³¹ (the image is).
            let too_far = _mm256_andnot_si256(outside, _mm256_cmpgt_epi32(index, limit_v));
            if _mm256_movemask_epi8(too_far) != 0 {
                self.remap_luma_scalar(src, &mut out[..at + 8], at);
                continue;
            }
            let top = _mm256_mullo_epi32(_mm256_andnot_si256(outside, index), three);
            let bottom = _mm256_add_epi32(top, row_v);
            // SAFETY: every lane's offset is `3i` (+ row) for `i ≤ limit`, or 0 for a pixel
            // without source, so each 4-byte read at offset + 3 ends within `src` (`limit`).
            let gather = |offsets: __m256i| unsafe { _mm256_i32gather_epi32::<1>(base, offsets) };
            let [top_left, top_right] = [gather(top), gather(_mm256_add_epi32(top, three))];
            let [bottom_left, bottom_right] = [gather(bottom), gather(_mm256_add_epi32(bottom, three))];
            let wx = _mm256_and_si256(weights, byte);
            let wy = _mm256_srli_epi32::<8>(weights);
            // (256 − wx, wx) as the two 16-bit halves of each lane, for `vpmaddwd`.
            let wx_pair = _mm256_or_si256(_mm256_sub_epi32(full, wx), _mm256_slli_epi32::<16>(wx));
            let wy_rest = _mm256_sub_epi32(full, wy);
            let mut sum = _mm256_set1_epi32(0);
            for (channel, weight) in luma_weights.iter().enumerate() {
                let shift = |v: __m256i| match channel {
                    0 => _mm256_and_si256(v, byte),
                    1 => _mm256_and_si256(_mm256_srli_epi32::<8>(v), byte),
                    _ => _mm256_and_si256(_mm256_srli_epi32::<16>(v), byte),
                };
                // (left, right) as 16-bit halves: one multiply-add gives the horizontal blend.
                let pair =
                    |left: __m256i, right: __m256i| _mm256_or_si256(shift(left), _mm256_slli_epi32::<16>(shift(right)));
                let t = _mm256_madd_epi16(pair(top_left, top_right), wx_pair);
                let b = _mm256_madd_epi16(pair(bottom_left, bottom_right), wx_pair);
                let blended = _mm256_add_epi32(
                    _mm256_add_epi32(_mm256_mullo_epi32(t, wy_rest), _mm256_mullo_epi32(b, wy)),
                    round,
                );
                sum = _mm256_add_epi32(sum, _mm256_mullo_epi32(_mm256_srli_epi32::<16>(blended), *weight));
            }
            let grey =
                _mm256_andnot_si256(outside, _mm256_cvttps_epi32(_mm256_div_ps(_mm256_cvtepi32_ps(sum), divisor)));
            let packed = _mm256_packus_epi16(_mm256_packus_epi32(grey, grey), _mm256_set1_epi32(0));
            let bytes = _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(packed, order));
            // SAFETY: `at + 8 ≤ index.len() = out.len()` (asserted above); an unaligned 8-byte
            // store.
            unsafe { _mm_storel_epi64(out.as_mut_ptr().add(at).cast::<__m128i>(), bytes) };
        }
        self.remap_luma_scalar(src, out, 8 * blocks);
    }
}

/// The bilinear colour at source pixel `index` with `weights` (module doc).
#[inline(always)]
fn sample(src: &[u8], row: usize, index: u32, [wx, wy]: [u8; 2]) -> [u8; 3] {
    let i = index as usize * 3;
    let (top, bottom) = (&src[i..i + 6], &src[i + row..i + row + 6]);
    let (wx, wy) = (u32::from(wx), u32::from(wy));
    // A plain loop: `std::array::from_fn` here was not inlined and cost as much again.
    let mut rgb = [0u8; 3];
    for (c, out) in rgb.iter_mut().enumerate() {
        let t = u32::from(top[c]) * (256 - wx) + u32::from(top[c + 3]) * wx;
        let b = u32::from(bottom[c]) * (256 - wx) + u32::from(bottom[c + 3]) * wx;
        *out = ((t * (256 - wy) + b * wy + (1 << 15)) >> 16) as u8;
    }
    rgb
}

/// The `image` crate's luma of an RGB pixel.
#[inline(always)]
fn luma([r, g, b]: [u8; 3]) -> u8 {
    ((2126 * u32::from(r) + 7152 * u32::from(g) + 722 * u32::from(b)) / 10_000) as u8
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{Pixel, Rgb};

    fn noise(width: u32, height: u32, seed: u32) -> RgbImage {
        let mut state = seed;
        RgbImage::from_fn(width, height, |_, _| {
            let mut next = || {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (state >> 24) as u8
            };
            Rgb([next(), next(), next()])
        })
    }

    /// A rotated, scaled view that runs off every side of the source, so that pixels without
    /// source and neighbourhoods at the last row and column (the gathers' limit) both occur.
    fn map(width: u32, height: u32, (sw, sh): (u32, u32)) -> BilinearMap {
        BilinearMap::new((width, height), (sw, sh), |u, v| {
            let (u, v) = (f64::from(u) - 3.0, f64::from(v) - 2.0);
            Some((0.93 * u - 0.31 * v + 0.017 * u * v / 10.0, 0.29 * u + 0.97 * v))
        })
    }

    #[test]
    fn the_grey_remap_is_the_colour_one_converted() {
        for (w, h, sw, sh) in [(101, 37, 90, 40), (64, 64, 61, 59), (13, 5, 12, 6), (203, 71, 180, 70)] {
            let image = noise(sw, sh, w * 7 + h);
            let map = map(w, h, (sw, sh));
            let colour = map.remap_rgb(&image);
            let blacks = map.index.iter().filter(|&&i| i == u32::MAX).count();
            assert!(blacks > 0 && blacks < map.index.len() / 2, "{blacks} pixels without source");
            let expected = image::imageops::grayscale(&colour);
            assert_eq!(map.remap_luma(&image), expected, "{w}x{h} from {sw}x{sh}");
            let mut scalar = GrayImage::new(w, h);
            map.remap_luma_scalar(image.as_raw(), &mut scalar, 0);
            assert_eq!(scalar, expected);
            for kernel in crate::kernel::available_kernels() {
                assert_eq!(map.remap_luma_with(&image, kernel), expected, "{kernel}: {w}x{h} from {sw}x{sh}");
            }
        }
    }

    #[test]
    fn the_gather_limit_is_reached() {
        // The last source neighbourhood (bottom-right 2×2) mapped into the middle of a block.
        let (sw, sh) = (16, 9);
        let last = (f64::from(sw) - 1.5, f64::from(sh) - 1.5);
        let map = BilinearMap::new((16, 2), (sw, sh), |u, v| {
            Some(if u == 5 { last } else { (f64::from(u) * 0.5, f64::from(v)) })
        });
        let image = noise(sw, sh, 3);
        assert_eq!(map.index[5], (sh - 2) * sw + sw - 2);
        let expected = image::imageops::grayscale(&map.remap_rgb(&image));
        for kernel in crate::kernel::available_kernels() {
            assert_eq!(map.remap_luma_with(&image, kernel), expected, "{kernel}");
        }
    }

    #[test]
    fn luma_is_the_image_crates() {
        for (r, g, b) in [(0, 0, 0), (255, 255, 255), (255, 0, 0), (0, 255, 0), (0, 0, 255), (17, 200, 99)] {
            assert_eq!(luma([r, g, b]), Rgb([r, g, b]).to_luma().0[0]);
        }
        // The f32 division of the AVX2 kernel floors every luma sum exactly.
        for sum in (0..=2_550_000u32).step_by(7).chain([10_000 * 255 - 1, 10_000 * 255, 9_999, 10_000]) {
            assert_eq!((sum as f32 / 10_000.0) as u32, sum / 10_000, "{sum}");
        }
    }

    #[test]
    fn a_wrong_sized_image_gives_black() {
        let map = map(20, 10, (30, 20));
        assert!(map.remap_luma(&noise(31, 20, 1)).iter().all(|&p| p == 0));
        assert!(map.remap_rgb(&noise(30, 21, 1)).iter().all(|&p| p == 0));
    }
}
