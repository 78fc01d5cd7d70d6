//! Image pyramid (bilinear downscaling, OpenCV `resize(INTER_LINEAR)` geometry) and the 7x7,
//! σ = 2 Gaussian that ORB applies before sampling BRIEF pairs (OpenCV `ORB::detectAndCompute`).
//! Both in 8-bit fixed point. The resize runs on AVX2 intrinsics for [`Kernel::Avx2`] and
//! above when the CPU has them (horizontal: byte shuffles, 16 pixels per register; vertical:
//! `pmaddwd`, 32 pixels per step), with scalar loops as the fallback and for row ends; the blur is slice loops the
//! compiler vectorises. The per-keypoint patch blur works on rows padded to 48 columns and
//! sums 16 outputs at a time, so each pass is whole AVX2 registers with the sums kept in them.

use crate::kernel::Kernel;

/// Source index and weight (of the right/lower neighbour, 0..=256) for each destination pixel
/// along one axis, with pixel centres at integers: `src = (dst + 0.5) · ratio − 0.5`.
fn axis_map(src_len: usize, dst_len: usize) -> Vec<(usize, u32)> {
    let ratio = src_len as f64 / dst_len as f64;
    let last = src_len - 1;
    (0..dst_len)
        .map(|d| {
            let s = ((d as f64 + 0.5) * ratio - 0.5).clamp(0.0, last as f64);
            let i = (s.floor() as usize).min(last);
            let w = ((s - i as f64) * 256.0).round() as u32;
            if i == last { (last - 1, 256) } else { (i, w) }
        })
        .collect()
}

/// Bilinear resize of `src` (`src_w × src_h`) to `dst_w × dst_h` (all ≥ 2, no upscaling).
#[cfg(test)]
fn downscale(src: &[u8], src_w: usize, src_h: usize, dst_w: usize, dst_h: usize) -> Vec<u8> {
    let mut data = Vec::new();
    let mut scratch = ResizeScratch::default();
    downscale_into(src, src_w, src_h, dst_w, dst_h, &mut data, &mut scratch, crate::kernel::default_kernel());
    data
}

/// Buffers of [`downscale_into`], kept between calls.
#[derive(Debug, Default)]
pub(crate) struct ResizeScratch {
    /// Horizontally resampled source rows (×256, exact in u16), two of them.
    rows: [Vec<u16>; 2],
}

/// The horizontal resampling of one level pair, 8 destination pixels at a time: for group `g`
/// (destination pixels `8g..8g + 8`) the 16 source bytes from `base[g]` hold every pixel the
/// group reads, and `left[g]` / `right[g]` are `pshufb` controls that spread the left and right
/// neighbours of each destination pixel into u16 lanes.
struct HorizontalPlan {
    base: Vec<usize>,
    left: Vec<[u8; 16]>,
    right: Vec<[u8; 16]>,
    w_left: Vec<[u16; 8]>,
    w_right: Vec<[u16; 8]>,
}

impl HorizontalPlan {
    /// Groups from the start of the row while they fit in a 16-byte load; the rest of the row
    /// is left to the scalar loop.
    fn new(xs: &[(usize, u32)], src_w: usize) -> Self {
        let mut plan =
            Self { base: Vec::new(), left: Vec::new(), right: Vec::new(), w_left: Vec::new(), w_right: Vec::new() };
        for group in xs.chunks_exact(8) {
            let base = group[0].0;
            let fits = group.iter().all(|&(j, _)| j >= base && j + 1 - base < 16) && base + 16 <= src_w;
            if !fits {
                break;
            }
            let mut left = [0x80u8; 16];
            let mut right = [0x80u8; 16];
            for (k, &(j, _)) in group.iter().enumerate() {
                left[2 * k] = (j - base) as u8;
                right[2 * k] = (j + 1 - base) as u8;
            }
            plan.base.push(base);
            plan.left.push(left);
            plan.right.push(right);
            plan.w_left.push(std::array::from_fn(|k| (256 - group[k].1) as u16));
            plan.w_right.push(std::array::from_fn(|k| group[k].1 as u16));
        }
        plan
    }
}

/// `out[d] = row[j]·(256 − w) + row[j + 1]·w` for each destination pixel `d` with
/// `xs[d] = (j, w)`: exact in u16 (at most 255·256).
fn horizontal_scalar(row: &[u8], xs: &[(usize, u32)], out: &mut [u16]) {
    for (o, &(j, wx)) in out.iter_mut().zip(xs) {
        let (Some(&a), Some(&b)) = (row.get(j), row.get(j + 1)) else { continue };
        *o = u16::from(a) * (256 - wx) as u16 + u16::from(b) * wx as u16;
    }
}

/// [`horizontal_scalar`] with the plan's groups done by byte shuffles, two groups (16
/// destination pixels) per AVX2 register: each 128-bit lane shuffles its own group's 16
/// source bytes.
///
/// # Safety
///
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn horizontal_simd(row: &[u8], xs: &[(usize, u32)], plan: &HorizontalPlan, out: &mut [u16]) {
    use std::arch::x86_64::{
        __m128i, __m256i, _mm_loadu_si128, _mm256_add_epi16, _mm256_loadu_si256, _mm256_mullo_epi16, _mm256_set_m128i,
        _mm256_shuffle_epi8, _mm256_storeu_si256,
    };
    let pairs = plan.base.len().min(out.len() / 8) / 2;
    for p in 0..pairs {
        let g = 2 * p;
        let (b0, b1) = (plan.base[g], plan.base[g + 1]);
        let (Some(s0), Some(s1), Some(dst)) =
            (row.get(b0..b0 + 16), row.get(b1..b1 + 16), out.get_mut(8 * g..8 * g + 16))
        else {
            break;
        };
        let (Some(left), Some(right), Some(w_left), Some(w_right)) =
            (plan.left.get(g..g + 2), plan.right.get(g..g + 2), plan.w_left.get(g..g + 2), plan.w_right.get(g..g + 2))
        else {
            break;
        };
        // SAFETY: `s0`, `s1` are 16 readable bytes each and `dst` 16 writable u16 (32 bytes),
        // checked by the slicing above; `left`… are two consecutive 16-byte arrays each (32
        // contiguous bytes); unaligned loads and stores have no alignment requirement.
        unsafe {
            let v = _mm256_set_m128i(
                _mm_loadu_si128(s1.as_ptr().cast::<__m128i>()),
                _mm_loadu_si128(s0.as_ptr().cast::<__m128i>()),
            );
            let load = |p: *const u8| _mm256_loadu_si256(p.cast::<__m256i>());
            let a = _mm256_shuffle_epi8(v, load(left.as_ptr().cast()));
            let b = _mm256_shuffle_epi8(v, load(right.as_ptr().cast()));
            let r = _mm256_add_epi16(
                _mm256_mullo_epi16(a, load(w_left.as_ptr().cast())),
                _mm256_mullo_epi16(b, load(w_right.as_ptr().cast())),
            );
            _mm256_storeu_si256(dst.as_mut_ptr().cast::<__m256i>(), r);
        }
    }
    let done = 16 * pairs;
    horizontal_scalar(row, &xs[done..], &mut out[done..]);
}

/// `out = round((a·(256 − w) + b·w) / 65536)` per pixel.
#[inline(always)]
fn vertical_blend(a: &[u16], b: &[u16], wy: u32, out: &mut [u8]) {
    for ((o, &va), &vb) in out.iter_mut().zip(a).zip(b) {
        *o = ((u32::from(va) * (256 - wy) + u32::from(vb) * wy + (1 << 15)) >> 16) as u8;
    }
}

/// [`vertical_blend`] 32 pixels at a time with `pmaddwd`, which multiplies signed 16-bit
/// lanes: with `a' = a − 32768` (flipping the top bit), `a'·(256 − w) + b'·w` is the wanted
/// sum minus 32768 · 256 = 2²³, exact in `i32`, so adding 2²³ back gives the same integers.
///
/// # Safety
///
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn vertical_blend_avx2(a: &[u16], b: &[u16], wy: u32, out: &mut [u8]) {
    use std::arch::x86_64::{
        __m256i, _mm256_add_epi32, _mm256_loadu_si256, _mm256_madd_epi16, _mm256_packs_epi32, _mm256_packus_epi16,
        _mm256_permute4x64_epi64, _mm256_set1_epi16, _mm256_set1_epi32, _mm256_srli_epi32, _mm256_storeu_si256,
        _mm256_unpackhi_epi16, _mm256_unpacklo_epi16, _mm256_xor_si256,
    };
    const LANES: usize = 32;
    let n = out.len().min(a.len()).min(b.len());
    let blocks = n / LANES;
    // (256 − w, w) in each pair of 16-bit lanes (little endian: the low lane first).
    let weights = _mm256_set1_epi32(((wy << 16) | (256 - wy)) as i32);
    let (flip, bias) = (_mm256_set1_epi16(i16::MIN), _mm256_set1_epi32((1 << 23) + (1 << 15)));
    // 16 pixels: the rounded blends as i32 lanes, packed back to 16-bit lanes in order.
    let blend16 = |pa: &[u16], pb: &[u16]| {
        // SAFETY: `pa[..16]` and `pb[..16]` are 16 u16 each (the slicing panics on fewer), the
        // 32 bytes of an unaligned 256-bit load.
        let (va, vb) = unsafe {
            (
                _mm256_loadu_si256(pa[..16].as_ptr().cast::<__m256i>()),
                _mm256_loadu_si256(pb[..16].as_ptr().cast::<__m256i>()),
            )
        };
        let (va, vb) = (_mm256_xor_si256(va, flip), _mm256_xor_si256(vb, flip));
        let lo = _mm256_madd_epi16(_mm256_unpacklo_epi16(va, vb), weights);
        let hi = _mm256_madd_epi16(_mm256_unpackhi_epi16(va, vb), weights);
        let round = |v: __m256i| _mm256_srli_epi32::<16>(_mm256_add_epi32(v, bias));
        _mm256_packs_epi32(round(lo), round(hi))
    };
    for k in 0..blocks {
        let i = k * LANES;
        let (Some(sa), Some(sb), Some(dst)) = (a.get(i..i + LANES), b.get(i..i + LANES), out.get_mut(i..i + LANES))
        else {
            break;
        };
        let first = blend16(sa, sb);
        let second = blend16(&sa[16..], &sb[16..]);
        // `packus` interleaves the two registers' 128-bit halves; the permute restores order.
        let bytes = _mm256_permute4x64_epi64::<0b11_01_10_00>(_mm256_packus_epi16(first, second));
        // SAFETY: `dst` is 32 writable bytes, checked by the slicing above (unaligned store).
        unsafe { _mm256_storeu_si256(dst.as_mut_ptr().cast::<__m256i>(), bytes) };
    }
    let done = blocks * LANES;
    vertical_blend(&a[done..], &b[done..], wy, &mut out[done..]);
}

/// Bilinear resize of `src` (`src_w × src_h`) into `dst` (resized to `dst_w × dst_h`; all
/// sides ≥ 2, no upscaling), in 8-bit fixed point with weights in 1/256: horizontal pass per
/// source row (exact in u16, each source row once), then the vertical blend rounded once —
/// the same integers as blending vertically first. AVX2 code for `kernel` ≥ [`Kernel::Avx2`] on a
/// CPU with AVX2, scalar loops otherwise: the same pixels.
#[allow(clippy::too_many_arguments)]
pub(crate) fn downscale_into(
    src: &[u8],
    src_w: usize,
    src_h: usize,
    dst_w: usize,
    dst_h: usize,
    dst: &mut Vec<u8>,
    scratch: &mut ResizeScratch,
    kernel: Kernel,
) {
    let xs = axis_map(src_w, dst_w);
    let ys = axis_map(src_h, dst_h);
    dst.clear();
    dst.resize(dst_w * dst_h, 0);
    #[cfg(target_arch = "x86_64")]
    let simd = kernel >= Kernel::Avx2 && std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    let _ = kernel;
    #[cfg(target_arch = "x86_64")]
    let plan = if simd { HorizontalPlan::new(&xs, src_w) } else { HorizontalPlan::new(&[], src_w) };
    let horizontal = |i: usize, out: &mut Vec<u16>| {
        out.resize(dst_w, 0);
        let row = &src[i * src_w..(i + 1) * src_w];
        #[cfg(target_arch = "x86_64")]
        if simd {
            // SAFETY: `simd` is true only when `is_x86_feature_detected!` found AVX2, all that
            // `horizontal_simd` asks for.
            unsafe { horizontal_simd(row, &xs, &plan, out) };
            return;
        }
        horizontal_scalar(row, &xs, out);
    };
    // Source rows held in `scratch.rows[0]` and `[1]`.
    let mut held = [usize::MAX; 2];
    for (row_out, &(i, wy)) in dst.chunks_exact_mut(dst_w).zip(&ys) {
        if held != [i, i + 1] {
            if held[1] == i {
                scratch.rows.swap(0, 1);
            } else {
                horizontal(i, &mut scratch.rows[0]);
            }
            horizontal(i + 1, &mut scratch.rows[1]);
            held = [i, i + 1];
        }
        let [a, b] = &scratch.rows;
        #[cfg(target_arch = "x86_64")]
        if simd {
            // SAFETY: as above, AVX2 was detected, all that `vertical_blend_avx2` asks for.
            unsafe { vertical_blend_avx2(a, b, wy, row_out) };
            continue;
        }
        vertical_blend(a, b, wy, row_out);
    }
}

/// The previous implementation (vertical blend first), kept as the reference the fast path
/// must reproduce bit for bit.
#[cfg(test)]
fn downscale_reference(src: &[u8], src_w: usize, src_h: usize, dst_w: usize, dst_h: usize) -> Vec<u8> {
    let xs = axis_map(src_w, dst_w);
    let ys = axis_map(src_h, dst_h);
    let mut data = vec![0u8; dst_w * dst_h];
    let mut vrow = vec![0u16; src_w];
    for (row_out, &(i, wy)) in data.chunks_exact_mut(dst_w).zip(&ys) {
        let a = &src[i * src_w..(i + 1) * src_w];
        let b = &src[(i + 1) * src_w..(i + 2) * src_w];
        let (wa, wb) = ((256 - wy) as u16, wy as u16);
        for ((v, &pa), &pb) in vrow.iter_mut().zip(a).zip(b) {
            *v = u16::from(pa) * wa + u16::from(pb) * wb;
        }
        for (o, &(j, wx)) in row_out.iter_mut().zip(&xs) {
            *o = ((u32::from(vrow[j]) * (256 - wx) + u32::from(vrow[j + 1]) * wx + (1 << 15)) >> 16) as u8;
        }
    }
    data
}

/// 7-tap Gaussian, σ = 2, ×256 (sums to 256).
const GAUSS7: [u16; 7] = [18, 34, 49, 54, 49, 34, 18];

/// Half side of the blurred patch BRIEF samples: pattern points are at most 13 px from the
/// keypoint along each axis, so rotated they stay within `round(13·√2) = 18` px.
pub(crate) const PATCH_RADIUS: usize = 18;
/// Side of the blurred patch.
pub(crate) const PATCH: usize = 2 * PATCH_RADIUS + 1;
/// Row stride of the blurred patch: its 37 columns and 11 more, so that each row is exactly
/// three 16-lane vectors of `u16` (no scalar remainder); the extra columns are scratch.
pub(crate) const PATCH_STRIDE: usize = 48;
const _: () = assert!(PATCH_STRIDE >= PATCH && PATCH_STRIDE.is_multiple_of(16));
/// Source window of the patch: its rows and columns plus the kernel's half width each side.
const WINDOW_ROWS: usize = PATCH + 6;
const WINDOW_COLS: usize = PATCH_STRIDE + 6;

/// `out[i] = (Σ_k GAUSS7[k] · src[k][i] + 128) >> 8`: one 7-tap pass, rounded, 16 outputs
/// at a time so that the sums stay in one register each (`N` is a multiple of 16).
#[inline(always)]
fn gauss7_pass<const N: usize>(src: [&[u8; N]; 7], out: &mut [u8; N]) {
    const LANES: usize = 16;
    for (c, out) in out.chunks_exact_mut(LANES).enumerate() {
        let mut acc = [128u16; LANES];
        for (&g, row) in GAUSS7.iter().zip(src) {
            for (a, &v) in acc.iter_mut().zip(&row[c * LANES..(c + 1) * LANES]) {
                *a += g * u16::from(v);
            }
        }
        for (o, a) in out.iter_mut().zip(acc) {
            *o = (a >> 8) as u8;
        }
    }
}

/// The `PATCH × PATCH` block centred on `(x, y)` of the 7x7, σ = 2 Gaussian blur of `src`
/// (`w × h`, borders replicated), row-major into `out` with row stride [`PATCH_STRIDE`]: the
/// same 8-bit values, rounding and border handling as blurring the whole level (OpenCV's
/// `GaussianBlur(7x7, 2)` before sampling BRIEF pairs), computed only where a keypoint samples
/// it. Needs `PATCH_RADIUS ≤ x < w − PATCH_RADIUS`, likewise `y`.
#[inline(always)]
pub(crate) fn blur_patch(src: &[u8], w: usize, h: usize, x: usize, y: usize, out: &mut [u8; PATCH * PATCH_STRIDE]) {
    let x0 = x as isize - (PATCH_RADIUS + 3) as isize;
    let y0 = y as isize - (PATCH_RADIUS + 3) as isize;
    let clamp = |v: isize, len: usize| v.clamp(0, len as isize - 1) as usize;
    let inside_x = x0 >= 0 && x0 as usize + WINDOW_COLS <= w;
    // Horizontal pass over the source rows (rows replicated at the border), read in place
    // unless the window crosses the left or right border.
    let mut rows = [[0u8; PATCH_STRIDE]; WINDOW_ROWS];
    for (r, tmp) in rows.iter_mut().enumerate() {
        let replicated: [u8; WINDOW_COLS];
        let sy = clamp(y0 + r as isize, h);
        let line = &src[sy * w..(sy + 1) * w];
        let window: &[u8; WINDOW_COLS] = match line.get(x0.max(0) as usize..).and_then(|l| l.first_chunk()) {
            Some(s) if inside_x => s,
            _ => {
                replicated = std::array::from_fn(|i| line[clamp(x0 + i as isize, w)]);
                &replicated
            }
        };
        let tap = |k: usize| window[k..].first_chunk::<PATCH_STRIDE>().expect("window holds every tap");
        gauss7_pass(std::array::from_fn(tap), tmp);
    }
    for (r, out_row) in out.chunks_exact_mut(PATCH_STRIDE).enumerate() {
        let out_row: &mut [u8; PATCH_STRIDE] = out_row.try_into().expect("one row");
        gauss7_pass(std::array::from_fn(|k| &rows[r + k]), out_row);
    }
}

/// 7x7 Gaussian blur (σ = 2), borders replicated. Needs width and height ≥ 7.
/// The whole level blurred (the values [`blur_patch`] reproduces block by block).
#[inline(always)]
pub(crate) fn gaussian_blur(src: &[u8], w: usize, h: usize) -> Vec<u8> {
    let mut tmp = vec![0u8; w * h];
    let mut acc = vec![0u16; w];
    for (row, out) in src.chunks_exact(w).zip(tmp.chunks_exact_mut(w)) {
        // Interior columns 3..w-3: 7 vectorisable multiply-adds over the row.
        let n = w - 6;
        acc[..n].fill(128);
        for (k, &g) in GAUSS7.iter().enumerate() {
            for (a, &v) in acc[..n].iter_mut().zip(&row[k..k + n]) {
                *a += g * u16::from(v);
            }
        }
        for (o, &a) in out[3..w - 3].iter_mut().zip(&acc[..n]) {
            *o = (a >> 8) as u8;
        }
        for x in (0..3).chain(w - 3..w) {
            let mut s = 128u32;
            for (k, &g) in GAUSS7.iter().enumerate() {
                let xx = (x + k).saturating_sub(3).min(w - 1);
                s += u32::from(g) * u32::from(row[xx]);
            }
            out[x] = (s >> 8) as u8;
        }
    }
    let mut data = vec![0u8; w * h];
    for (y, out) in data.chunks_exact_mut(w).enumerate() {
        acc.fill(128);
        for (k, &g) in GAUSS7.iter().enumerate() {
            let yy = (y + k).saturating_sub(3).min(h - 1);
            for (a, &v) in acc.iter_mut().zip(&tmp[yy * w..(yy + 1) * w]) {
                *a += g * u16::from(v);
            }
        }
        for (o, &a) in out.iter_mut().zip(&acc) {
            *o = (a >> 8) as u8;
        }
    }
    data
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_kernel_sums_to_256() {
        assert_eq!(GAUSS7.iter().sum::<u16>(), 256);
    }

    #[test]
    fn blur_keeps_constant_and_downscale_keeps_ramp() {
        let flat = vec![77u8; 40 * 30];
        assert!(gaussian_blur(&flat, 40, 30).iter().all(|&v| v == 77));
        let mut patch = [0u8; PATCH * PATCH_STRIDE];
        blur_patch(&flat, 40, 30, 20, 18, &mut patch);
        assert!(patch.chunks_exact(PATCH_STRIDE).all(|row| row[..PATCH].iter().all(|&v| v == 77)));
        // A horizontal ramp I = 2x stays a ramp with slope 2·ratio at the half-pixel positions.
        let ramp: Vec<u8> = (0..30).flat_map(|_| (0..120).map(|x| (2 * x) as u8)).collect();
        let small = downscale(&ramp, 120, 30, 100, 25);
        for x in 2..98 {
            let expect = 2.0 * ((x as f64 + 0.5) * 1.2 - 0.5);
            let got = f64::from(small[10 * 100 + x]);
            assert!((got - expect).abs() <= 1.0, "x={x}: {got} vs {expect}");
        }
    }

    /// Noise image for the bit-exactness checks.
    fn noise(w: usize, h: usize, seed: u32) -> Vec<u8> {
        let mut state = seed;
        (0..w * h)
            .map(|_| {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (state >> 24) as u8
            })
            .collect()
    }

    #[test]
    fn patch_blur_equals_whole_blur_everywhere_including_borders() {
        let (w, h) = (83usize, 61usize);
        let img = noise(w, h, 7);
        let full = gaussian_blur(&img, w, h);
        let mut patch = [0u8; PATCH * PATCH_STRIDE];
        for y in PATCH_RADIUS..h - PATCH_RADIUS {
            for x in PATCH_RADIUS..w - PATCH_RADIUS {
                blur_patch(&img, w, h, x, y, &mut patch);
                for dy in 0..PATCH {
                    for dx in 0..PATCH {
                        let expect = full[(y + dy - PATCH_RADIUS) * w + x + dx - PATCH_RADIUS];
                        assert_eq!(patch[dy * PATCH_STRIDE + dx], expect, "({x},{y}) + ({dx},{dy})");
                    }
                }
            }
        }
    }

    /// With the default kernel and every kernel this CPU supports.
    #[test]
    fn downscale_is_bit_exact_with_the_reference() {
        for &(sw, sh, dw, dh) in &[
            (1920usize, 1080usize, 1600usize, 900usize),
            (1600, 900, 1333, 750),
            (301, 203, 251, 169),
            (64, 40, 33, 20),
        ] {
            let img = noise(sw, sh, (sw * 31 + dw) as u32);
            let reference = downscale_reference(&img, sw, sh, dw, dh);
            assert_eq!(downscale(&img, sw, sh, dw, dh), reference, "{sw}x{sh} -> {dw}x{dh}");
            let mut scratch = ResizeScratch::default();
            for kernel in crate::kernel::available_kernels() {
                let mut fast = Vec::new();
                downscale_into(&img, sw, sh, dw, dh, &mut fast, &mut scratch, kernel);
                assert_eq!(fast, reference, "{kernel}: {sw}x{sh} -> {dw}x{dh}");
            }
        }
    }
}
