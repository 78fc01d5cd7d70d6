//! Per-keypoint measures of ORB (Rublee et al., "ORB: an efficient alternative to SIFT or
//! SURF", ICCV 2011), following OpenCV's `orb.cpp` function by function:
//! * [`harris_response`] — `HarrisResponses`: 7x7 block, Sobel-like gradients, `k = 0.04`;
//! * [`ic_angle`] — `IC_Angle`: intensity centroid over the radius-15 disc, `atan2(m01, m10)`;
//! * [`steered_brief`] — `computeOrbDescriptors`: 256 point pairs rotated by the keypoint angle,
//!   each rounded to the nearest pixel of the σ = 2 blurred level, bit = `I(a) < I(b)`.
//!
//! The pair pattern departs from OpenCV: instead of the learned `bit_pattern_31_` table, it is
//! BRIEF's "G II" pattern (Calonder et al., ECCV 2010): both points i.i.d. isotropic Gaussian
//! with σ² = S²/25 for the S = 31 patch, rounded and clipped to `[−13, 13]`, drawn from a
//! SplitMix64 stream with a fixed seed, so it is the same on every machine and every run.
//! Descriptors are therefore **not** interchangeable with OpenCV's.
//!
//! Speed (all bit-exact with the straightforward loops): the moments are summed per disc
//! column in 16-bit lanes (exact, see [`ic_angle`]) and the Harris sums in `i32`, over
//! fixed-width rows with precomputed disc masks, so they vectorise; with AVX2 ([`Kernel::Avx2`]
//! and above, on a CPU that has it), [`steered_brief_avx2`] rotates 8 pattern pairs at a time
//! in registers, fetches the 512 pixels without bounds checks and compares 32 pairs per
//! instruction. [`describe_level`] runs them over a level's chosen keypoints.

use super::pyramid::{self, PATCH, PATCH_RADIUS, PATCH_STRIDE, blur_patch};
use super::{Candidate, Descriptor, KeyPoint, Level};
use crate::kernel::Kernel;
use std::sync::OnceLock;

/// Radius of the orientation disc (OpenCV `HALF_PATCH_SIZE`).
pub(crate) const HALF_PATCH: usize = 15;
/// Largest pattern coordinate, px.
const PATTERN_LIMIT: i32 = 13;
/// Seed of the pattern stream ("sightline" in ASCII, hex).
const PATTERN_SEED: u64 = 0x7369_6768_746c_696e;

/// One BRIEF test: compare the pixel at `a` with the pixel at `b` (offsets from the keypoint).
pub(crate) type Pair = [(i8, i8); 2];

/// SplitMix64 (Steele, Lea & Flood 2014): tiny, portable, exactly reproducible.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in (0, 1].
    fn next_unit(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }

    /// Standard normal by Box–Muller (one of the pair).
    fn next_gaussian(&mut self) -> f64 {
        let u = self.next_unit();
        let v = self.next_unit();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// The 256 BRIEF pairs, generated once.
pub(crate) fn pattern() -> &'static [Pair; 256] {
    static PATTERN: OnceLock<[Pair; 256]> = OnceLock::new();
    PATTERN.get_or_init(|| {
        let sigma = 31.0 / 5.0;
        let mut rng = SplitMix64(PATTERN_SEED);
        let mut coord = || {
            let v = (rng.next_gaussian() * sigma).round() as i32;
            v.clamp(-PATTERN_LIMIT, PATTERN_LIMIT) as i8
        };
        let mut out = [[(0i8, 0i8); 2]; 256];
        for pair in out.iter_mut() {
            loop {
                let a = (coord(), coord());
                let b = (coord(), coord());
                if a != b {
                    *pair = [a, b];
                    break;
                }
            }
        }
        out
    })
}

/// Half-widths of the orientation disc's rows (OpenCV's symmetric `umax`).
fn disc_half_widths() -> [usize; HALF_PATCH + 1] {
    let mut umax = [0usize; HALF_PATCH + 1];
    let r = HALF_PATCH as f64;
    let vmax = (r * std::f64::consts::SQRT_2 / 2.0 + 1.0).floor() as usize;
    let vmin = (r * std::f64::consts::SQRT_2 / 2.0).ceil() as usize;
    for (v, u) in umax.iter_mut().enumerate().take(vmax + 1) {
        *u = (r * r - (v * v) as f64).sqrt().round() as usize;
    }
    // Make the disc symmetric under transposition.
    let mut v0 = 0;
    for v in (vmin..=HALF_PATCH).rev() {
        while umax[v0] == umax[v0 + 1] {
            v0 += 1;
        }
        umax[v] = v0;
        v0 += 1;
    }
    umax
}

/// Harris corner response at `(x, y)` over a 7x7 block (needs 4 px of margin, 5 on the right).
/// Each block row is 8 lanes (the 8th masked off) so that it vectorises; the sums are exact in
/// `i32` (at most 49 · 1020², below 2³¹).
#[inline(always)]
pub(crate) fn harris_response(img: &[u8], width: usize, x: usize, y: usize, k: f32) -> f32 {
    const BLOCK: usize = 7;
    const LANES: usize = 8;
    let w = width;
    let (mut a, mut b, mut c) = ([0i32; LANES], [0i32; LANES], [0i32; LANES]);
    for yy in y - BLOCK / 2..=y + BLOCK / 2 {
        // Rows yy − 1, yy, yy + 1 from column x − 4: lane j is the gradient at x − 3 + j.
        let row = |r: usize| -> [i32; LANES + 2] {
            let start = r * w + x - BLOCK / 2 - 1;
            let px: &[u8; LANES + 2] = img[start..start + LANES + 2].try_into().expect("10 pixels");
            px.map(i32::from)
        };
        let (up, mid, down) = (row(yy - 1), row(yy), row(yy + 1));
        for j in 0..LANES {
            let live = i32::from(j < BLOCK);
            let ix = ((mid[j + 2] - mid[j]) * 2 + (up[j + 2] - up[j]) + (down[j + 2] - down[j])) * live;
            let iy = ((down[j + 1] - up[j + 1]) * 2 + (down[j] - up[j]) + (down[j + 2] - up[j + 2])) * live;
            a[j] += ix * ix;
            b[j] += iy * iy;
            c[j] += ix * iy;
        }
    }
    let scale = 1.0 / (4.0 * BLOCK as f64 * 255.0);
    let s4 = scale * scale * scale * scale;
    let sum = |v: [i32; LANES]| f64::from(v.iter().sum::<i32>());
    let (a, b, c) = (sum(a), sum(b), sum(c));
    ((a * b - c * c - f64::from(k) * (a + b) * (a + b)) * s4) as f32
}

/// Columns read per disc row by [`ic_angle`]: the disc's 31 plus one, a whole AVX2 register.
const DISC_SPAN: usize = 32;

/// The orientation disc over fixed 32-pixel rows starting 15 px left of the centre, so that
/// [`ic_angle`] is branch-free fixed-length loops: for disc row `dv` (0..=15, above and below
/// the centre alike), `inside[dv][u]` is all ones inside the disc and 0 outside, and
/// `dy[dv][u] = dv` inside, 0 outside.
struct DiscWeights {
    inside: [[u16; DISC_SPAN]; HALF_PATCH + 1],
    dy: [[i16; DISC_SPAN]; HALF_PATCH + 1],
}

fn disc_weights() -> &'static DiscWeights {
    static DISC: OnceLock<DiscWeights> = OnceLock::new();
    DISC.get_or_init(|| {
        let umax = disc_half_widths();
        let inside = |dv: usize, u: usize| (u as i32 - HALF_PATCH as i32).unsigned_abs() as usize <= umax[dv];
        DiscWeights {
            inside: std::array::from_fn(|dv| std::array::from_fn(|u| if inside(dv, u) { u16::MAX } else { 0 })),
            dy: std::array::from_fn(|dv| std::array::from_fn(|u| if inside(dv, u) { dv as i16 } else { 0 })),
        }
    })
}

/// Intensity-centroid orientation at `(x, y)`, radians, `atan2(m01, m10)` in image axes
/// (x right, y down). Needs [`HALF_PATCH`] px of margin above, below and left, 16 px right.
///
/// Summed per column first, in 16-bit lanes: `Σ_v I` over a disc column is at most
/// 31 · 255 = 7905 and `Σ_v v · (I(u, v) − I(u, −v))` at most 255 · (1 + … + 15) = 30 600,
/// both exact in `i16`; then `m10 = Σ_u u · colsum(u)` and `m01 = Σ_u` of the second, in `i32`.
#[inline(always)]
pub(crate) fn ic_angle(img: &[u8], width: usize, x: usize, y: usize) -> f32 {
    let disc = disc_weights();
    let start = y * width + x - HALF_PATCH;
    let row = |r: usize| -> &[u8; DISC_SPAN] { img[r..r + DISC_SPAN].try_into().expect("32 pixels") };
    let mut colsum: [u16; DISC_SPAN] = std::array::from_fn(|u| u16::from(row(start)[u]) & disc.inside[0][u]);
    let mut coldiff = [0i16; DISC_SPAN];
    for dv in 1..=HALF_PATCH {
        let (below, above) = (row(start + dv * width), row(start - dv * width));
        for u in 0..DISC_SPAN {
            let (p, q) = (u16::from(below[u]), u16::from(above[u]));
            colsum[u] += (p + q) & disc.inside[dv][u];
            coldiff[u] += (p as i16 - q as i16) * disc.dy[dv][u];
        }
    }
    let m10: i32 = colsum.iter().enumerate().map(|(u, &c)| (u as i32 - HALF_PATCH as i32) * i32::from(c)).sum();
    let m01: i32 = coldiff.iter().map(|&d| i32::from(d)).sum();
    f64::from(m01).atan2(f64::from(m10)) as f32
}

/// The pattern as four coordinate arrays (first x, first y, second x, second y), so that the
/// rotation of all 256 pairs is one vectorisable loop.
struct PatternSoa {
    ax: [f32; 256],
    ay: [f32; 256],
    bx: [f32; 256],
    by: [f32; 256],
}

fn pattern_soa() -> &'static PatternSoa {
    static SOA: OnceLock<PatternSoa> = OnceLock::new();
    SOA.get_or_init(|| {
        let p = pattern();
        PatternSoa {
            ax: std::array::from_fn(|i| f32::from(p[i][0].0)),
            ay: std::array::from_fn(|i| f32::from(p[i][0].1)),
            bx: std::array::from_fn(|i| f32::from(p[i][1].0)),
            by: std::array::from_fn(|i| f32::from(p[i][1].1)),
        }
    })
}

/// Offsets `round(R(angle)·(x, y))` as linear indices for a row stride `w`. Rounds half away
/// from zero, like `f32::round` (and OpenCV's `cvRound` on these values), by adding ±0.5 and
/// truncating; the truncated value (|v| ≤ 19) is turned into an integer by adding 1.5 · 2²³,
/// which puts it in the low mantissa bits, so that the loop vectorises (an `as i32` cast
/// saturates and is compiled lane by lane).
#[inline(always)]
fn rotated_offsets(xs: &[f32; 256], ys: &[f32; 256], cos: f32, sin: f32, w: i32) -> [i32; 256] {
    const MAGIC: f32 = 12_582_912.0;
    let to_int = |v: f32| (v.trunc() + MAGIC).to_bits() as i32 - MAGIC.to_bits() as i32;
    let mut out = [0i32; 256];
    for ((o, &x), &y) in out.iter_mut().zip(xs).zip(ys) {
        let fx = x * cos - y * sin;
        let fy = x * sin + y * cos;
        let rx = to_int(fx + 0.5f32.copysign(fx));
        let ry = to_int(fy + 0.5f32.copysign(fy));
        *o = ry * w + rx;
    }
    out
}

/// `(sin, cos)` of the angle BRIEF is steered by: `angle`'s, or angle 0's for a NaN or infinite
/// `angle`, which gives no rotation to steer by (as [`ic_angle`] gives 0 for a patch whose
/// centroid is its centre). [`ic_angle`] itself always gives a finite angle.
#[inline(always)]
fn steering(angle: f32) -> (f32, f32) {
    if angle.is_finite() { angle.sin_cos() } else { (0.0, 1.0) }
}

/// Steered BRIEF descriptor at `(x, y)` of the blurred level (needs 19 px of margin).
/// Bit `i` (word `i / 64`, bit `i % 64`) is set when pair `i`'s first point is darker. A NaN
/// or infinite `angle` is described unrotated ([`steering`]).
#[inline(always)]
pub(crate) fn steered_brief(blurred: &[u8], width: usize, x: usize, y: usize, angle: f32) -> [u64; 4] {
    let (sin, cos) = steering(angle);
    let soa = pattern_soa();
    let w = width as i32;
    let off_a = rotated_offsets(&soa.ax, &soa.ay, cos, sin, w);
    let off_b = rotated_offsets(&soa.bx, &soa.by, cos, sin, w);
    let center = y * width + x;
    let mut desc = [0u64; 4];
    // Each word built in a register (not or-ed into memory bit by bit).
    for (word, (a, b)) in desc.iter_mut().zip(off_a.chunks_exact(64).zip(off_b.chunks_exact(64))) {
        let mut bits = 0u64;
        for (i, (&a, &b)) in a.iter().zip(b).enumerate() {
            let va = blurred[center.wrapping_add_signed(a as isize)];
            let vb = blurred[center.wrapping_add_signed(b as isize)];
            bits |= u64::from(va < vb) << i;
        }
        *word = bits;
    }
    desc
}

/// Farthest a rotated pattern point lands from the keypoint along either axis, px:
/// `round(13 · √2)`.
const PATTERN_REACH: usize = 18;

/// [`steered_brief`] with AVX2: the rotation and rounding 8 pairs at a time in registers (the
/// same `f32` operations in the same order, so the same offsets), the 512 pixels fetched by
/// scalar loads into two 256-byte rows, and each 32 comparisons one `vpmaxub`/`vpcmpeqb` and a
/// `vpmovmskb`. Scalar loads rather than gathers: on an AMD Zen 3 (machine C of BENCHMARKS.md) 2.62 ms
/// against 3.21 ms for 8000 keypoints, the same descriptors (on the Xeon before it, scalar
/// loads were within the noise of the gathers). A NaN or infinite `angle` is described
/// unrotated, as by [`steered_brief`].
///
/// # Safety
///
/// The CPU must support AVX2. (Nothing else: the pixel reads are bounds-checked up front,
/// whatever the angle; see the comments in the body.)
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn steered_brief_avx2(blurred: &[u8], width: usize, x: usize, y: usize, angle: f32) -> [u64; 4] {
    use std::arch::x86_64::{
        __m256, __m256i, _MM_FROUND_NO_EXC, _MM_FROUND_TO_ZERO, _mm256_add_epi32, _mm256_add_ps, _mm256_and_ps,
        _mm256_cmpeq_epi8, _mm256_cvttps_epi32, _mm256_loadu_ps, _mm256_loadu_si256, _mm256_max_epi32, _mm256_max_epu8,
        _mm256_min_epi32, _mm256_movemask_epi8, _mm256_mul_ps, _mm256_mullo_epi32, _mm256_or_ps, _mm256_round_ps,
        _mm256_set1_epi32, _mm256_set1_ps, _mm256_storeu_si256, _mm256_sub_ps,
    };
    // Non-finite angles are steered by 0, so `sin` and `cos` are finite and in [−1, 1].
    let (sin, cos) = steering(angle);
    let soa = pattern_soa();
    let center = y * width + x;
    let reach = PATTERN_REACH * width + PATTERN_REACH;
    // Every sample is within `reach` of the centre (each rounded coordinate is clamped to
    // ±PATTERN_REACH below).
    assert!(center >= reach && center + reach < blurred.len(), "BRIEF samples outside the image");
    // The indices are computed in i32 lanes: an image of 2³¹ bytes or more goes scalar (the
    // same descriptor). Below that, `center`, `reach` and every index fit in an i32.
    if i32::try_from(blurred.len()).is_err() {
        return steered_brief(blurred, width, x, y, angle);
    }
    let (cos_v, sin_v) = (_mm256_set1_ps(cos), _mm256_set1_ps(sin));
    let (half, sign) = (_mm256_set1_ps(0.5), _mm256_set1_ps(-0.0));
    let (w, center_v) = (_mm256_set1_epi32(width as i32), _mm256_set1_epi32(center as i32));
    let limit = PATTERN_REACH as i32;
    let (low, high) = (_mm256_set1_epi32(-limit), _mm256_set1_epi32(limit));
    // `center + round(R·(x, y))` as a linear index, rounded exactly as `rotated_offsets`. Each
    // rounded coordinate is then clamped to ±PATTERN_REACH, which changes none: with
    // |sin|, |cos| ≤ 1 and sin² + cos² = 1, |R·(x, y)| ≤ 13·√2 < 18.5 (so the descriptor is
    // `steered_brief`'s), and the clamp keeps every index within `reach` of `center` whatever
    // the floating-point values (a NaN converts to i32::MIN, clamped to −18).
    let offsets = |xs: &[f32], ys: &[f32]| -> __m256i {
        // SAFETY: `xs[..8]` and `ys[..8]` are 8 floats each (the slicing panics on fewer);
        // unaligned loads.
        let (px, py) = unsafe { (_mm256_loadu_ps(xs[..8].as_ptr()), _mm256_loadu_ps(ys[..8].as_ptr())) };
        let fx = _mm256_sub_ps(_mm256_mul_ps(px, cos_v), _mm256_mul_ps(py, sin_v));
        let fy = _mm256_add_ps(_mm256_mul_ps(px, sin_v), _mm256_mul_ps(py, cos_v));
        let round = |v: __m256| {
            let shifted = _mm256_add_ps(v, _mm256_or_ps(_mm256_and_ps(v, sign), half));
            let rounded = _mm256_cvttps_epi32(_mm256_round_ps::<{ _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC }>(shifted));
            _mm256_min_epi32(_mm256_max_epi32(rounded, low), high)
        };
        _mm256_add_epi32(_mm256_add_epi32(_mm256_mullo_epi32(round(fy), w), round(fx)), center_v)
    };
    let (mut index_a, mut index_b) = ([0u32; 256], [0u32; 256]);
    for (g, (((ax, ay), bx), by)) in soa
        .ax
        .chunks_exact(8)
        .zip(soa.ay.chunks_exact(8))
        .zip(soa.bx.chunks_exact(8))
        .zip(soa.by.chunks_exact(8))
        .enumerate()
    {
        // SAFETY: `index_a[8g..][..8]` and `index_b[8g..][..8]` are 8 u32 each (g < 32, and
        // the slicing panics otherwise); unaligned stores.
        unsafe {
            _mm256_storeu_si256(index_a[8 * g..][..8].as_mut_ptr().cast::<__m256i>(), offsets(ax, ay));
            _mm256_storeu_si256(index_b[8 * g..][..8].as_mut_ptr().cast::<__m256i>(), offsets(bx, by));
        }
    }
    let (mut first, mut second) = ([0u8; 256], [0u8; 256]);
    for ((a, b), (&ia, &ib)) in first.iter_mut().zip(second.iter_mut()).zip(index_a.iter().zip(&index_b)) {
        // SAFETY: every index is `center + dy·width + dx` with |dx|, |dy| ≤ PATTERN_REACH (the
        // clamp in `offsets`), so within `reach` of `center`; no i32 lane overflows, as every
        // partial sum is at most `center + reach < blurred.len() < 2³¹` in magnitude. The
        // assertion above keeps `center ± reach` inside `blurred`.
        unsafe { (*a, *b) = (*blurred.get_unchecked(ia as usize), *blurred.get_unchecked(ib as usize)) };
    }
    // Bits `32h..32h + 32`: first < second, i.e. not max(first, second) == first.
    let bits = |h: usize| {
        // SAFETY: `first[32h..][..32]` and `second[32h..][..32]` are 32 bytes each (h < 8, and
        // the slicing panics otherwise); unaligned loads.
        let (a, b) = unsafe {
            (
                _mm256_loadu_si256(first[32 * h..][..32].as_ptr().cast::<__m256i>()),
                _mm256_loadu_si256(second[32 * h..][..32].as_ptr().cast::<__m256i>()),
            )
        };
        u64::from(!(_mm256_movemask_epi8(_mm256_cmpeq_epi8(_mm256_max_epu8(a, b), a)) as u32))
    };
    std::array::from_fn(|word| bits(2 * word) | bits(2 * word + 1) << 32)
}

/// Orientation and steered BRIEF of the chosen keypoints, each from its own blurred patch:
/// BRIEF by [`steered_brief_avx2`] for `kernel` ≥ [`Kernel::Avx2`] on a CPU with AVX2, by
/// [`steered_brief`] otherwise (the same descriptors).
pub(super) fn describe_level(
    level: &Level<'_>,
    chosen: &[Candidate],
    out: &mut Vec<(KeyPoint, Descriptor)>,
    kernel: Kernel,
) {
    #[cfg(target_arch = "x86_64")]
    if kernel >= Kernel::Avx2 && std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 detected on the line above, all that `describe_level_avx2` asks for.
        unsafe { describe_level_avx2(level, chosen, out) };
        return;
    }
    let _ = kernel;
    describe_level_with(level, chosen, out, steered_brief);
}

/// [`describe_level_with`] compiled with AVX2, BRIEF by [`steered_brief_avx2`].
///
/// # Safety
///
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn describe_level_avx2(level: &Level<'_>, chosen: &[Candidate], out: &mut Vec<(KeyPoint, Descriptor)>) {
    // SAFETY: the caller guarantees AVX2 (this function's `# Safety`), all that
    // `steered_brief_avx2` asks for; the closure inherits this function's AVX2, so that the
    // kernel is inlined into the loop.
    describe_level_with(level, chosen, out, |img, w, x, y, angle| unsafe { steered_brief_avx2(img, w, x, y, angle) });
}

#[inline(always)]
fn describe_level_with(
    level: &Level<'_>,
    chosen: &[Candidate],
    out: &mut Vec<(KeyPoint, Descriptor)>,
    brief: impl Fn(&[u8], usize, usize, usize, f32) -> Descriptor,
) {
    let (w, h) = (level.width, level.height);
    let size = 2.0 * HALF_PATCH as f32 + 1.0;
    let mut patch = [0u8; PATCH * PATCH_STRIDE];
    // Blurring each keypoint's patch costs about as much per pixel as blurring the level, so
    // dense levels (small images, many keypoints) blur the level once instead: same values.
    let whole = (chosen.len() * PATCH * PATCH > w * h).then(|| pyramid::gaussian_blur(level.data, w, h));
    out.reserve(chosen.len());
    for c in chosen {
        let (x, y) = (c.x as usize, c.y as usize);
        let angle = ic_angle(level.data, w, x, y);
        let desc = match &whole {
            Some(blurred) => brief(blurred, w, x, y, angle),
            None => {
                blur_patch(level.data, w, h, x, y, &mut patch);
                brief(&patch, PATCH_STRIDE, PATCH_RADIUS, PATCH_RADIUS, angle)
            }
        };
        let kp = KeyPoint {
            x: (c.x as f32 + 0.5) * level.scale_x - 0.5,
            y: (c.y as f32 + 0.5) * level.scale_y - 0.5,
            angle,
            response: c.score,
            level: level.index,
            size: size * level.scale_x,
        };
        out.push((kp, desc));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pattern_is_deterministic_and_inside_the_patch() {
        let p = pattern();
        assert!(p.iter().all(|[a, b]| a != b));
        let inside = |v: i8| (-PATTERN_LIMIT..=PATTERN_LIMIT).contains(&i32::from(v));
        assert!(p.iter().all(|[a, b]| inside(a.0) && inside(a.1) && inside(b.0) && inside(b.1)));
        // Spread close to σ = 6.2 (clipping at 13 shrinks it a little).
        let n = (p.len() * 4) as f64;
        let var: f64 = p.iter().flat_map(|[a, b]| [a.0, a.1, b.0, b.1]).map(|v| f64::from(v).powi(2)).sum::<f64>() / n;
        assert!((4.5..6.5).contains(&var.sqrt()), "sigma {}", var.sqrt());
        // Same values on a second generation (pinned: first pair).
        let mut rng = SplitMix64(PATTERN_SEED);
        let first = (rng.next_gaussian() * 6.2).round().clamp(-13.0, 13.0) as i8;
        assert_eq!(p[0][0].0, first);
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_brief_equals_the_scalar_one() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        // A noise patch laid out as `describe_level` does (37 x 37, nothing past it), and a
        // wider image sampled near its bottom-right corner, at many angles.
        let side = 2 * PATTERN_REACH + 1;
        let mut state = 99u32;
        let img: Vec<u8> = (0..side * side)
            .map(|_| {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (state >> 24) as u8
            })
            .collect();
        let (w, h) = (61usize, 45usize);
        let wide: Vec<u8> = (0..w * h).map(|i| (i * 37 % 251) as u8 ^ (i / w * 11) as u8).collect();
        for k in 0..720 {
            let angle = (k as f32 - 360.0).to_radians() * 0.5 + 0.0123;
            let r = PATTERN_REACH;
            let scalar = steered_brief(&img, side, r, r, angle);
            // SAFETY: AVX2 is available, checked above.
            let avx2 = unsafe { steered_brief_avx2(&img, side, r, r, angle) };
            assert_eq!(scalar, avx2, "patch, angle {angle}");
            let (x, y) = (w - 20, h - 20);
            // SAFETY: as above.
            assert_eq!(steered_brief(&wide, w, x, y, angle), unsafe { steered_brief_avx2(&wide, w, x, y, angle) });
        }
    }

    /// A NaN or infinite angle is described unrotated by both kernels, on the smallest image
    /// that holds the pattern (any read past the samples of angle 0 would be out of bounds or,
    /// for the AVX2 kernel, undefined behaviour); huge finite angles agree too.
    #[test]
    fn a_non_finite_angle_is_described_unrotated() {
        let side = 2 * PATTERN_REACH + 1;
        let img: Vec<u8> = (0..side * side).map(|i| (i * 97 % 251) as u8).collect();
        let r = PATTERN_REACH;
        let unrotated = steered_brief(&img, side, r, r, 0.0);
        assert_ne!(unrotated, [0; 4]);
        for angle in [f32::NAN, -f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            assert_eq!(steered_brief(&img, side, r, r, angle), unrotated, "{angle}");
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            for angle in [f32::NAN, -f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 0.0] {
                // SAFETY: AVX2 detected just above.
                assert_eq!(unsafe { steered_brief_avx2(&img, side, r, r, angle) }, unrotated, "{angle}");
            }
            for angle in [1e30f32, -3.4e38, f32::MAX, 16_777_217.0] {
                // SAFETY: as above.
                let avx2 = unsafe { steered_brief_avx2(&img, side, r, r, angle) };
                assert_eq!(avx2, steered_brief(&img, side, r, r, angle), "{angle}");
            }
        }
    }

    #[test]
    fn disc_matches_opencv_umax() {
        // OpenCV's umax for HALF_PATCH_SIZE = 15.
        assert_eq!(disc_half_widths(), [15, 15, 15, 15, 14, 14, 14, 13, 13, 12, 11, 10, 9, 8, 6, 3]);
    }

    #[test]
    fn orientation_points_to_the_bright_side() {
        let (w, h) = (41usize, 41usize);
        for (dx, dy, expect) in
            [(1i32, 0i32, 0.0f32), (0, 1, std::f32::consts::FRAC_PI_2), (-1, 0, std::f32::consts::PI)]
        {
            let img: Vec<u8> = (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as i32 - 20, (i / w) as i32 - 20);
                    (128 + 4 * (dx * x + dy * y)).clamp(0, 255) as u8
                })
                .collect();
            let a = ic_angle(&img, w, 20, 20);
            let d = (a - expect).rem_euclid(std::f32::consts::TAU);
            let diff = d.min(std::f32::consts::TAU - d);
            assert!(diff < 1e-3, "gradient ({dx},{dy}): angle {a} vs {expect}");
        }
    }
}
