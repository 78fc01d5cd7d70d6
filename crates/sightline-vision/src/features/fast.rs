//! FAST-9 corner detection (Rosten & Drummond, "Machine learning for high-speed corner
//! detection", ECCV 2006) with OpenCV's score and 3x3 non-maximum suppression.
//!
//! A pixel `p` is a corner when 9 contiguous pixels of the 16-pixel Bresenham circle of radius 3
//! are all brighter than `I(p) + t` or all darker than `I(p) − t`. Its score is the largest `t`
//! for which that still holds (OpenCV `cornerScore`), computed here by min/max over the 16 arcs.
//!
//! Written here rather than calling imageproc's `corners_fast9` (18.9 ms at 1080p, measured in
//! CRATES.md, over half our ORB budget for one pyramid level): each row is processed 32 pixels
//! at a time. A branch-free pretest is an exact necessary condition: any arc of 9 contains 4
//! consecutive of the 8 even-numbered circle points, so those 4 must all pass. Chunks where a
//! pixel passes get the exact test and score for all 32 pixels at once, as arc minima by
//! doubling (arcs of 2, 4, 8, then 9), written into the score map. With AVX2 (for
//! [`Kernel::Avx2`] and above, when the CPU has it, checked at run time) the chunk kernel is
//! explicit intrinsics on the circle values in registers ([`chunk_avx2`]); [`chunk_generic`]
//! is the portable version. Non-maximum suppression then
//! runs on the score map, also 32 pixels at a time, one row behind the scoring, so that only
//! the survivors are ever listed. The scalar
//! [`full_test`] handles rectangles narrower than a chunk and is the reference the unit tests
//! check against.

use crate::kernel::Kernel;

/// The circle, in OpenCV's order, as `(dx, dy)`.
const CIRCLE: [(isize, isize); 16] = [
    (0, 3),
    (1, 3),
    (2, 2),
    (3, 1),
    (3, 0),
    (3, -1),
    (2, -2),
    (1, -3),
    (0, -3),
    (-1, -3),
    (-2, -2),
    (-3, -1),
    (-3, 0),
    (-3, 1),
    (-2, 2),
    (-1, 3),
];

/// Pixels tested together by the branch-free pretest.
const LANES: usize = 32;

/// A corner in level pixel coordinates with its FAST score.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Corner {
    pub x: u32,
    pub y: u32,
    pub score: u8,
}

/// A half-open pixel rectangle `x0..x1 × y0..y1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct PixelRect {
    pub x0: usize,
    pub y0: usize,
    pub x1: usize,
    pub y1: usize,
}

/// Whether a circular 16-bit mask has 9 contiguous set bits.
#[inline]
fn has_run9(mask: u32) -> bool {
    let m = mask | (mask << 16);
    let r2 = m & (m >> 1);
    let r4 = r2 & (r2 >> 2);
    let r8 = r4 & (r4 >> 4);
    (r8 & (m >> 8) & 0xFFFF) != 0
}

/// Full FAST-9 test at linear index `p`; the score if it is a corner at threshold `t`.
#[inline]
fn full_test(img: &[u8], p: usize, offsets: &[isize; 16], t: u8) -> Option<u8> {
    let c = i16::from(img[p]);
    let t = i16::from(t);
    let mut d = [0i16; 32];
    let mut bright = 0u32;
    let mut dark = 0u32;
    for (k, off) in offsets.iter().enumerate() {
        let v = i16::from(img[p.wrapping_add_signed(*off)]) - c;
        d[k] = v;
        d[k + 16] = v;
        bright |= u32::from(v > t) << k;
        dark |= u32::from(v < -t) << k;
    }
    if !has_run9(bright) && !has_run9(dark) {
        return None;
    }
    // min and max of every arc of 9 by doubling: arcs of 2, 4, 8, then 8 + 1.
    let mut min2 = [0i16; 31];
    let mut max2 = [0i16; 31];
    for i in 0..31 {
        min2[i] = d[i].min(d[i + 1]);
        max2[i] = d[i].max(d[i + 1]);
    }
    let mut min4 = [0i16; 29];
    let mut max4 = [0i16; 29];
    for i in 0..29 {
        min4[i] = min2[i].min(min2[i + 2]);
        max4[i] = max2[i].max(max2[i + 2]);
    }
    let mut best_bright = i16::MIN;
    let mut best_dark = i16::MIN;
    for i in 0..16 {
        let arc_min = min4[i].min(min4[i + 4]).min(d[i + 8]);
        let arc_max = max4[i].max(max4[i + 4]).max(d[i + 8]);
        best_bright = best_bright.max(arc_min);
        best_dark = best_dark.max(-arc_max);
    }
    // Corner at t means every difference exceeds t strictly: the largest such t is best − 1.
    Some((best_bright.max(best_dark) - 1).clamp(1, 255) as u8)
}

/// Branch-free necessary condition on `LANES` pixels: 4 consecutive of the 8 even circle
/// points (0, 2, …, 14) are all brighter or all darker, which any arc of 9 contains.
/// Returns whether any lane passes as a bright and as a dark corner.
#[inline(always)]
fn pretest(c: &[u8; LANES], ring: &[&[u8; LANES]; 16], t: u8) -> (bool, bool) {
    let mut hi = [0u8; LANES];
    let mut lo = [0u8; LANES];
    for i in 0..LANES {
        hi[i] = c[i].saturating_add(t);
        lo[i] = c[i].saturating_sub(t);
    }
    let mut bright = [[false; LANES]; 8];
    let mut dark = [[false; LANES]; 8];
    for k in 0..8 {
        for i in 0..LANES {
            bright[k][i] = ring[2 * k][i] > hi[i];
            dark[k][i] = ring[2 * k][i] < lo[i];
        }
    }
    let mut any_bright = [false; LANES];
    let mut any_dark = [false; LANES];
    for k in 0..8 {
        let (k1, k2, k3) = ((k + 1) % 8, (k + 2) % 8, (k + 3) % 8);
        for i in 0..LANES {
            any_bright[i] |= bright[k][i] & bright[k1][i] & bright[k2][i] & bright[k3][i];
            any_dark[i] |= dark[k][i] & dark[k1][i] & dark[k2][i] & dark[k3][i];
        }
    }
    (any_bright.iter().fold(false, |a, &v| a | v), any_dark.iter().fold(false, |a, &v| a | v))
}

/// For `LANES` pixels at once, the largest over the 16 arcs of 9 of the smallest brightness
/// difference along the arc (saturating at 0), brighter-than-centre arcs when `bright`, else
/// darker. A pixel is a FAST-9 corner at threshold `t` exactly when the larger of the two
/// polarities' values is `> t`, and its OpenCV score is that value minus 1.
#[inline(always)]
fn arc_scores(c: &[u8; LANES], ring: &[&[u8; LANES]; 16], bright: bool) -> [u8; LANES] {
    let mut diff = [[0u8; LANES]; 16];
    for k in 0..16 {
        for i in 0..LANES {
            diff[k][i] = if bright { ring[k][i].saturating_sub(c[i]) } else { c[i].saturating_sub(ring[k][i]) };
        }
    }
    best_arc_min(&diff)
}

/// Per lane, the maximum over the 16 circular arcs of 9 of the arc's minimum, by doubling:
/// minima over arcs of 2, 4, 8, then 8 + 1 (indices mod 16).
#[inline(always)]
fn best_arc_min(d: &[[u8; LANES]; 16]) -> [u8; LANES] {
    let mut m2 = [[0u8; LANES]; 16];
    for k in 0..16 {
        for i in 0..LANES {
            m2[k][i] = d[k][i].min(d[(k + 1) % 16][i]);
        }
    }
    let mut m4 = [[0u8; LANES]; 16];
    for k in 0..16 {
        for i in 0..LANES {
            m4[k][i] = m2[k][i].min(m2[(k + 2) % 16][i]);
        }
    }
    let mut best = [0u8; LANES];
    for k in 0..16 {
        for i in 0..LANES {
            best[i] = best[i].max(m4[k][i].min(m4[(k + 4) % 16][i]).min(d[(k + 8) % 16][i]));
        }
    }
    best
}

/// Detects FAST-9 corners at threshold `t` (≥ 1) inside `rect`, which must keep 3 px from the
/// image border. Scores are written into `scores` (a `width × height` map, zero where no corner
/// has been found yet) and corners surviving 3x3 non-maximum suppression against that map are
/// appended to `out`. Calling again on another rectangle suppresses against earlier corners
/// too; corners an earlier call found inside `rect` must be corners at `t` as well (earlier
/// calls at thresholds ≥ `t`), as they are reported again if they survive. AVX2 code for
/// `kernel` ≥ [`Kernel::Avx2`] on a CPU with AVX2, the portable code otherwise: the same corners.
pub(crate) fn detect(
    img: &[u8],
    width: usize,
    rect: PixelRect,
    t: u8,
    scores: &mut [u8],
    out: &mut Vec<Corner>,
    kernel: Kernel,
) {
    if rect.x1 <= rect.x0 || rect.y1 <= rect.y0 {
        return;
    }
    let first = out.len();
    #[cfg(target_arch = "x86_64")]
    let avx2 = kernel >= Kernel::Avx2 && std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    let avx2 = {
        let _ = kernel;
        false
    };
    match avx2 {
        // SAFETY: `avx2` is true only when `is_x86_feature_detected!` found AVX2, all that
        // `scan_avx2` asks for.
        #[cfg(target_arch = "x86_64")]
        true => unsafe { scan_avx2(img, width, rect, t, scores, out) },
        _ => scan(img, width, rect, t, scores, out, chunk_generic, maxima_generic),
    }
    debug_assert!(out[first..].windows(2).all(|p| (p[0].y, p[0].x) < (p[1].y, p[1].x)));
}

/// [`scan`] with the AVX2 kernels [`chunk_avx2`] and [`maxima_avx2`].
///
/// # Safety
///
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn scan_avx2(img: &[u8], width: usize, rect: PixelRect, t: u8, scores: &mut [u8], out: &mut Vec<Corner>) {
    // The closures inherit AVX2 from this function, so they may call AVX2 code safely.
    scan(img, width, rect, t, scores, out, |c, ring, t| chunk_avx2(c, ring, t), |u, m, d| maxima_avx2(u, m, d));
}

/// Score-map rows around `LANES` pixels: the pixels' own scores are `[1..=LANES]`.
type ScoreWindow = [u8; LANES + 2];

/// The survivors of 3x3 non-maximum suppression among `LANES` pixels, as a bit mask, from the
/// score-map rows above, at and below them: [`survives`] lane by lane.
#[inline(always)]
fn maxima_generic(up: &ScoreWindow, mid: &ScoreWindow, down: &ScoreWindow) -> u32 {
    (0..LANES).fold(0u32, |m, i| m | (u32::from(survives(up, mid, down, i)) << i))
}

/// [`maxima_generic`] with AVX2: the 8 neighbours as shifted unaligned loads, one compare each.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn maxima_avx2(up: &ScoreWindow, mid: &ScoreWindow, down: &ScoreWindow) -> u32 {
    use std::arch::x86_64::{
        __m256i, _mm256_and_si256, _mm256_andnot_si256, _mm256_cmpeq_epi8, _mm256_loadu_si256, _mm256_max_epu8,
        _mm256_movemask_epi8, _mm256_or_si256, _mm256_setzero_si256,
    };
    // SAFETY: `r[dx..][..LANES]` is 32 bytes of the 34-byte window (the slicing panics for a
    // `dx` past 2), an unaligned 256-bit load.
    let at = |r: &ScoreWindow, dx: usize| unsafe { _mm256_loadu_si256(r[dx..][..LANES].as_ptr().cast::<__m256i>()) };
    let s = at(mid, 1);
    // Lanes where `a ≤ b`.
    let le = |a: __m256i, b: __m256i| _mm256_cmpeq_epi8(_mm256_max_epu8(a, b), b);
    // Before in raster order: s ≥ neighbour; after: s > neighbour, i.e. not (s ≤ neighbour).
    let [b0, b1, b2, b3] = [at(up, 0), at(up, 1), at(up, 2), at(mid, 0)].map(|n| le(n, s));
    let [a0, a1, a2, a3] = [at(mid, 2), at(down, 0), at(down, 1), at(down, 2)].map(|n| le(s, n));
    let ge_all = _mm256_and_si256(_mm256_and_si256(b0, b1), _mm256_and_si256(b2, b3));
    let le_any = _mm256_or_si256(_mm256_or_si256(a0, a1), _mm256_or_si256(a2, a3));
    let zero = _mm256_cmpeq_epi8(s, _mm256_setzero_si256());
    let keep = _mm256_andnot_si256(_mm256_or_si256(le_any, zero), ge_all);
    _mm256_movemask_epi8(keep) as u32
}

/// For `LANES` pixels, the largest over both polarities and the 16 arcs of 9 of the smallest
/// brightness difference along the arc: a pixel is a corner at `t` exactly when its value
/// is `> t`, and its score is the value minus 1. Lanes may read 0 when no lane is a corner.
type ChunkResult = [u8; LANES];

/// The chunk kernel without SIMD intrinsics: [`pretest`], then [`arc_scores`] of the
/// polarities that may have corners.
#[inline(always)]
fn chunk_generic(c: &[u8; LANES], ring: &[&[u8; LANES]; 16], t: u8) -> ChunkResult {
    let (maybe_bright, maybe_dark) = pretest(c, ring, t);
    match (maybe_bright, maybe_dark) {
        (false, false) => [0; LANES],
        (true, false) => arc_scores(c, ring, true),
        (false, true) => arc_scores(c, ring, false),
        (true, true) => {
            let b = arc_scores(c, ring, true);
            let d = arc_scores(c, ring, false);
            std::array::from_fn(|i| b[i].max(d[i]))
        }
    }
}

/// [`chunk_generic`] in AVX2 registers, on the circle values themselves rather than on their
/// differences to the centre: since `v ↦ v ⊖ c` is monotone, the best bright arc score
/// `max_k min_{arc k} (r ⊖ c)` equals `(max_k min_{arc k} r) ⊖ c`, and the dark one
/// `c ⊖ min_k max_{arc k} r` — the same values, with the arc minima and maxima (by doubling,
/// arcs of 2, 4, 8 then 9) computed once on 16 registers instead of on 2 × 16 difference
/// arrays. The pretest is the same on the 8 even circle points: 4 consecutive all above
/// `c + t` (or all below `c − t`, saturating).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn chunk_avx2(c: &[u8; LANES], ring: &[&[u8; LANES]; 16], t: u8) -> ChunkResult {
    use std::arch::x86_64::{
        __m256i, _mm256_adds_epu8, _mm256_cmpeq_epi8, _mm256_loadu_si256, _mm256_max_epu8, _mm256_movemask_epi8,
        _mm256_set1_epi8, _mm256_setzero_si256, _mm256_storeu_si256, _mm256_subs_epu8,
    };
    // SAFETY: each load reads a 32-byte array (unaligned loads have no alignment requirement).
    let load = |a: &[u8; LANES]| unsafe { _mm256_loadu_si256(a.as_ptr().cast::<__m256i>()) };
    // Lanes where `a ≤ b`, as a bit mask.
    let le = |a: __m256i, b: __m256i| _mm256_movemask_epi8(_mm256_cmpeq_epi8(_mm256_max_epu8(a, b), b)) as u32;
    let cv = load(c);
    let tv = _mm256_set1_epi8(t as i8);
    let r: [__m256i; 16] = std::array::from_fn(|k| load(ring[k]));
    let maybe_bright = le(best_even_run4::<true>(&r), _mm256_adds_epu8(cv, tv)) != u32::MAX;
    let maybe_dark = le(_mm256_subs_epu8(cv, tv), best_even_run4::<false>(&r)) != u32::MAX;
    if !maybe_bright && !maybe_dark {
        return [0; LANES];
    }
    let zero = _mm256_setzero_si256();
    let bright = if maybe_bright { _mm256_subs_epu8(best_arc::<true>(&r), cv) } else { zero };
    let dark = if maybe_dark { _mm256_subs_epu8(cv, best_arc::<false>(&r)) } else { zero };
    let s = _mm256_max_epu8(bright, dark);
    let mut out = [0u8; LANES];
    // SAFETY: writes one 32-byte array (unaligned).
    unsafe { _mm256_storeu_si256(out.as_mut_ptr().cast::<__m256i>(), s) };
    out
}

/// Over the 8 even circle points `r[0], r[2], …, r[14]`, the best run of 4 consecutive ones:
/// `max_k min(r[2k], …, r[2k + 6])` for the bright polarity, `min_k max(…)` for the dark.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn best_even_run4<const BRIGHT: bool>(r: &[std::arch::x86_64::__m256i; 16]) -> std::arch::x86_64::__m256i {
    use std::arch::x86_64::{__m256i, _mm256_max_epu8, _mm256_min_epu8};
    let inner = |a, b| if BRIGHT { _mm256_min_epu8(a, b) } else { _mm256_max_epu8(a, b) };
    let outer = |a, b| if BRIGHT { _mm256_max_epu8(a, b) } else { _mm256_min_epu8(a, b) };
    let run2: [__m256i; 8] = std::array::from_fn(|k| inner(r[2 * k], r[(2 * k + 2) % 16]));
    (1..8).fold(inner(run2[0], run2[2]), |acc, k| outer(acc, inner(run2[k], run2[(k + 2) % 8])))
}

/// Over the 16 arcs of 9 of the circle, the best arc: `max_k min(r[k], …, r[k + 8])` for the
/// bright polarity, `min_k max(…)` for the dark (indices mod 16). By pairs, so that 8 registers
/// carry each step (16 spilled to the stack before): `oct[j]` covers the 8 points from `2j`,
/// so the arc from `2j` is `oct[j]` and `r[2j + 8]`, and the arc from `2j + 1` is `r[2j + 1]`
/// and `oct[j + 1]` (55 operations instead of 79).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn best_arc<const BRIGHT: bool>(r: &[std::arch::x86_64::__m256i; 16]) -> std::arch::x86_64::__m256i {
    use std::arch::x86_64::{__m256i, _mm256_max_epu8, _mm256_min_epu8};
    let inner = |a, b| if BRIGHT { _mm256_min_epu8(a, b) } else { _mm256_max_epu8(a, b) };
    let outer = |a, b| if BRIGHT { _mm256_max_epu8(a, b) } else { _mm256_min_epu8(a, b) };
    let pair: [__m256i; 8] = std::array::from_fn(|j| inner(r[2 * j], r[2 * j + 1]));
    let quad: [__m256i; 8] = std::array::from_fn(|j| inner(pair[j], pair[(j + 1) % 8]));
    let oct: [__m256i; 8] = std::array::from_fn(|j| inner(quad[j], quad[(j + 2) % 8]));
    let arcs = |j: usize| outer(inner(oct[j], r[(2 * j + 8) % 16]), inner(r[2 * j + 1], oct[(j + 1) % 8]));
    (1..8).fold(arcs(0), |acc, j| outer(acc, arcs(j)))
}

/// Finds all corners in `rect`, writing their scores, and appends those that survive 3x3
/// non-maximum suppression to `out`. Each row is suppressed as soon as the row below it has
/// been scored, while its neighbourhood in the score map is still in cache; both steps are
/// 32 pixels at a time on the score map, so raw corners are never listed.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn scan(
    img: &[u8],
    width: usize,
    rect: PixelRect,
    t: u8,
    scores: &mut [u8],
    out: &mut Vec<Corner>,
    chunk: impl Fn(&[u8; LANES], &[&[u8; LANES]; 16], u8) -> ChunkResult,
    maxima: impl Fn(&ScoreWindow, &ScoreWindow, &ScoreWindow) -> u32,
) {
    for y in rect.y0..rect.y1 {
        score_row(img, width, rect, y, t, scores, &chunk);
        if y > rect.y0 {
            suppress_row(width, rect, y - 1, scores, out, &maxima);
        }
    }
    suppress_row(width, rect, rect.y1 - 1, scores, out, &maxima);
}

/// Chunk starts along a span of `span ≥ LANES` pixels: 0, 32, 64, … and, for the tail, one
/// last chunk ending at the span's end, with the mask of its lanes not covered before.
fn chunk_starts(span: usize) -> impl Iterator<Item = (usize, u32)> {
    let full = span - span % LANES;
    let last = span - LANES;
    let tail = (full < span).then(|| (last, u32::MAX << (full - last)));
    (0..full).step_by(LANES).map(|lo| (lo, u32::MAX)).chain(tail)
}

/// Writes the scores of the corners of row `y` of `rect` into the score map.
#[inline(always)]
fn score_row(
    img: &[u8],
    width: usize,
    rect: PixelRect,
    y: usize,
    t: u8,
    scores: &mut [u8],
    chunk: &impl Fn(&[u8; LANES], &[&[u8; LANES]; 16], u8) -> ChunkResult,
) {
    let w = width as isize;
    let offsets: [isize; 16] = CIRCLE.map(|(dx, dy)| dy * w + dx);
    let span = rect.x1 - rect.x0;
    let base = y * width + rect.x0;
    if span < LANES {
        for (p, dst) in scores.iter_mut().enumerate().skip(base).take(span) {
            if let Some(score) = full_test(img, p, &offsets, t) {
                *dst = score;
            }
        }
        return;
    }
    let mut rows: [&[u8]; 16] = [&[]; 16];
    for (r, off) in rows.iter_mut().zip(&offsets) {
        *r = &img[base.wrapping_add_signed(*off)..][..span];
    }
    let center = &img[base..base + span];
    let map = &mut scores[base..base + span];
    for (lo, _) in chunk_starts(span) {
        let (Ok(c), Ok(dst)) =
            (<&[u8; LANES]>::try_from(&center[lo..lo + LANES]), <&mut [u8; LANES]>::try_from(&mut map[lo..lo + LANES]))
        else {
            continue;
        };
        let mut ring: [&[u8; LANES]; 16] = [c; 16];
        for (r, src) in ring.iter_mut().zip(&rows) {
            if let Ok(a) = src[lo..lo + LANES].try_into() {
                *r = a;
            }
        }
        // Corner lanes get their score; the others keep what an earlier call wrote (the tail
        // chunk rewrites lanes of the chunk before it with the same values).
        for (d, &v) in dst.iter_mut().zip(&chunk(c, &ring, t)) {
            *d = if v > t { v - 1 } else { *d };
        }
    }
}

/// Whether the score at `mid[i + 1]` is a corner that survives 3x3 non-maximum suppression
/// against its neighbours `up[i..i + 3]`, `mid[i]`, `mid[i + 2]`, `down[i..i + 3]`: ties go to
/// the corner earlier in raster order.
#[inline(always)]
fn survives(up: &[u8], mid: &[u8], down: &[u8], i: usize) -> bool {
    let s = mid[i + 1];
    // Branch-free: whether a corner survives is unpredictable.
    (s != 0)
        & (s >= up[i])
        & (s >= up[i + 1])
        & (s >= up[i + 2])
        & (s >= mid[i])
        & (s > mid[i + 2])
        & (s > down[i])
        & (s > down[i + 1])
        & (s > down[i + 2])
}

/// Appends the corners of row `y` of `rect` that survive 3x3 non-maximum suppression against
/// the score map (rows `y − 1` and `y + 1` scored already).
#[inline(always)]
fn suppress_row(
    width: usize,
    rect: PixelRect,
    y: usize,
    scores: &[u8],
    out: &mut Vec<Corner>,
    maxima: &impl Fn(&ScoreWindow, &ScoreWindow, &ScoreWindow) -> u32,
) {
    let span = rect.x1 - rect.x0;
    // Rows y − 1, y, y + 1 from column x0 − 1 to x1.
    let row = |r: usize| &scores[r * width + rect.x0 - 1..][..span + 2];
    let (up, mid, down) = (row(y - 1), row(y), row(y + 1));
    let mut push = |i: usize| out.push(Corner { x: (rect.x0 + i) as u32, y: y as u32, score: mid[i + 1] });
    if span < LANES {
        (0..span).filter(|&i| survives(up, mid, down, i)).for_each(&mut push);
        return;
    }
    for (lo, lanes) in chunk_starts(span) {
        // References, not copies: a copy of 34 bytes read back unaligned stalls store forwarding.
        fn window(r: &[u8], lo: usize) -> &ScoreWindow {
            r[lo..lo + LANES + 2].try_into().expect("34 scores")
        }
        let mut mask = maxima(window(up, lo), window(mid, lo), window(down, lo)) & lanes;
        while mask != 0 {
            let lane = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            push(lo + lane);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::{available_kernels, default_kernel};

    fn brute_force_is_corner(img: &[u8], w: usize, x: usize, y: usize, t: u8) -> bool {
        let c = i16::from(img[y * w + x]);
        let vals: Vec<i16> = CIRCLE
            .iter()
            .map(|(dx, dy)| i16::from(img[(y as isize + dy) as usize * w + (x as isize + dx) as usize]))
            .collect();
        let t = i16::from(t);
        (0..16).any(|s| (0..9).all(|k| vals[(s + k) % 16] > c + t) || (0..9).all(|k| vals[(s + k) % 16] < c - t))
    }

    /// A `w × h` image of blocks (`x / bx + y / by`, times `gain`, mod 256) with seeded noise of
    /// `32 − shift` bits XORed in, so corners of both polarities exist.
    fn blocky_image(w: usize, h: usize, seed: u32, [bx, by, gain]: [usize; 3], shift: u32) -> Vec<u8> {
        let mut state = seed;
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (((x / bx + y / by) * gain % 256) as u32 ^ (state >> shift)) as u8
            })
            .collect()
    }

    #[test]
    fn detection_matches_brute_force_before_suppression() {
        let (w, h) = (97usize, 61usize);
        let img = blocky_image(w, h, 12345, [5, 7, 37], 28);
        let rect = PixelRect { x0: 3, y0: 3, x1: w - 3, y1: h - 3 };
        for t in [5u8, 20, 60] {
            let offsets: [isize; 16] = CIRCLE.map(|(dx, dy)| dy * w as isize + dx);
            let mut n = 0;
            for y in 3..h - 3 {
                for x in 3..w - 3 {
                    let expect = brute_force_is_corner(&img, w, x, y, t);
                    let got = full_test(&img, y * w + x, &offsets, t);
                    assert_eq!(expect, got.is_some(), "t={t} at ({x},{y})");
                    if let Some(s) = got {
                        n += 1;
                        assert!(s >= t, "score {s} below threshold {t}");
                        assert!(brute_force_is_corner(&img, w, x, y, s), "not a corner at its own score");
                        assert!(s == 255 || !brute_force_is_corner(&img, w, x, y, s + 1), "score not maximal");
                    }
                }
            }
            assert!(n > 0, "test image has no corners at t={t}");
            // The chunked detector finds exactly these corners (then suppresses).
            let mut scores = vec![0u8; w * h];
            let mut out = Vec::new();
            detect(&img, w, rect, t, &mut scores, &mut out, default_kernel());
            let raw = scores.iter().filter(|&&s| s > 0).count();
            assert_eq!(raw, n, "t={t}");
            assert!(!out.is_empty() && out.len() <= n);
            // Narrower than a chunk, and a tail chunk that overlaps: same corners as brute force.
            for (x0, x1) in [(10usize, 30usize), (5, 80)] {
                let rect = PixelRect { x0, y0: 5, x1, y1: 40 };
                let mut scores = vec![0u8; w * h];
                detect(&img, w, rect, t, &mut scores, &mut Vec::new(), default_kernel());
                let expect = (5..40)
                    .flat_map(|y| (x0..x1).map(move |x| (x, y)))
                    .filter(|&(x, y)| brute_force_is_corner(&img, w, x, y, t))
                    .count();
                assert_eq!(scores.iter().filter(|&&s| s > 0).count(), expect, "t={t} x {x0}..{x1}");
            }
        }
    }

    /// Every kernel this CPU supports, against the portable scan.
    #[test]
    fn simd_and_generic_kernels_agree_and_suppression_matches_brute_force() {
        for kernel in available_kernels() {
            kernel_agrees_with_the_generic_scan(kernel);
        }
    }

    fn kernel_agrees_with_the_generic_scan(kernel: Kernel) {
        let (w, h) = (131usize, 77usize);
        let img = blocky_image(w, h, 777, [4, 3, 53], 26);
        // A first pass over a wide rectangle (full chunks and a tail), then a lower threshold
        // on a narrow one and on one just wider than a chunk, as `process_level` retries cells.
        let passes = [
            (PixelRect { x0: 3, y0: 3, x1: w - 3, y1: h - 3 }, 25u8),
            (PixelRect { x0: 40, y0: 10, x1: 60, y1: 30 }, 8),
            (PixelRect { x0: 70, y0: 20, x1: 103, y1: 60 }, 8),
        ];
        let mut fast_scores = vec![0u8; w * h];
        let mut generic_scores = vec![0u8; w * h];
        for (rect, t) in passes {
            let mut fast_out = Vec::new();
            detect(&img, w, rect, t, &mut fast_scores, &mut fast_out, kernel);
            let mut generic_out = Vec::new();
            scan(&img, w, rect, t, &mut generic_scores, &mut generic_out, chunk_generic, maxima_generic);
            assert_eq!(fast_out, generic_out, "{kernel}, t={t}");
            assert_eq!(fast_scores, generic_scores, "{kernel}, t={t}");
            assert!(!fast_out.is_empty());
            let at = |x: usize, y: usize| fast_scores[y * w + x];
            let expect: Vec<Corner> = (rect.y0..rect.y1)
                .flat_map(|y| (rect.x0..rect.x1).map(move |x| (x, y)))
                .filter(|&(x, y)| {
                    let s = at(x, y);
                    let before = [(x - 1, y - 1), (x, y - 1), (x + 1, y - 1), (x - 1, y)];
                    let after = [(x + 1, y), (x - 1, y + 1), (x, y + 1), (x + 1, y + 1)];
                    s > 0 && before.iter().all(|&(u, v)| s >= at(u, v)) && after.iter().all(|&(u, v)| s > at(u, v))
                })
                .map(|(x, y)| Corner { x: x as u32, y: y as u32, score: at(x, y) })
                .collect();
            assert_eq!(fast_out, expect, "{kernel}, t={t}");
        }
    }

    #[test]
    fn run_of_nine_wraps_around() {
        assert!(has_run9(0b1111_0000_0001_1111));
        assert!(!has_run9(0b1111_0000_0000_1111));
        assert!(has_run9(0x01FF));
        assert!(!has_run9(0x00FF));
    }
}
