//! FAST-9 corner detection (Rosten & Drummond, "Machine learning for high-speed corner
//! detection", ECCV 2006) with OpenCV's score and 3x3 non-maximum suppression.
//!
//! A pixel `p` is a corner when 9 contiguous pixels of the 16-pixel Bresenham circle of radius 3
//! are all brighter than `I(p) + t` or all darker than `I(p) − t`. Its score is the largest `t`
//! for which that still holds (OpenCV `cornerScore`), computed here by min/max over the 16 arcs.
//!
//! Written here rather than calling imageproc's `corners_fast9` (18.9 ms at 1080p, measured in
//! CRATES.md, over half our ORB budget for one pyramid level): each row is first tested 32
//! pixels at a time, branch-free so that the compiler vectorises it (compiled a second time with
//! AVX2 and chosen at run time), with an exact necessary condition: any arc of 9 contains 4
//! consecutive of the 8 even-numbered circle points, so those 4 must all pass. Chunks where a
//! pixel passes get the exact test and score for all 32 pixels at once, as saturating
//! differences with arc minima by doubling (arcs of 2, 4, 8, then 9); the scalar
//! [`full_test`] handles rectangles narrower than a chunk and is the reference the unit tests
//! check against.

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
/// appended to `out`. Calling again on another rectangle suppresses against earlier corners too.
pub(crate) fn detect(img: &[u8], width: usize, rect: PixelRect, t: u8, scores: &mut [u8], out: &mut Vec<Corner>) {
    if rect.x1 <= rect.x0 || rect.y1 <= rect.y0 {
        return;
    }
    let first = out.len();
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked on the line above, which is the only
            // requirement `#[target_feature(enable = "avx2")]` puts on the caller.
            unsafe { scan_avx2(img, width, rect, t, scores, out) };
        } else {
            scan(img, width, rect, t, scores, out, lane_mask);
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    scan(img, width, rect, t, scores, out, lane_mask);
    debug_assert!(out[first..].windows(2).all(|p| (p[0].y, p[0].x) < (p[1].y, p[1].x)));
}

/// [`scan`] compiled with AVX2 so that the pretest runs 32 pixels per instruction.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn scan_avx2(img: &[u8], width: usize, rect: PixelRect, t: u8, scores: &mut [u8], out: &mut Vec<Corner>) {
    use std::arch::x86_64::{__m256i, _mm256_cmpeq_epi8, _mm256_loadu_si256, _mm256_max_epu8, _mm256_movemask_epi8};
    // One compare and one movemask instead of the generic 32-step fold.
    let mask = |s: &[u8; LANES], t: u8| -> u32 {
        let Some(t1) = t.checked_add(1) else { return 0 };
        // SAFETY: `s` is 32 readable bytes (unaligned load); AVX2 is enabled on this function,
        // which the closure inherits.
        unsafe {
            let v = _mm256_loadu_si256(s.as_ptr().cast::<__m256i>());
            let ge = _mm256_cmpeq_epi8(_mm256_max_epu8(v, std::arch::x86_64::_mm256_set1_epi8(t1 as i8)), v);
            _mm256_movemask_epi8(ge) as u32
        }
    };
    scan(img, width, rect, t, scores, out, mask);
}

/// Bit `i` set when `s[i] > t`.
#[inline(always)]
fn lane_mask(s: &[u8; LANES], t: u8) -> u32 {
    s.iter().enumerate().fold(0u32, |m, (lane, &v)| m | (u32::from(v > t) << lane))
}

/// Finds all corners in `rect`, writing their scores, and appends those that survive 3x3
/// non-maximum suppression to `out`. Each row is suppressed as soon as the row below it has
/// been scanned, while its neighbourhood in the score map is still in cache.
#[inline(always)]
fn scan(
    img: &[u8],
    width: usize,
    rect: PixelRect,
    t: u8,
    scores: &mut [u8],
    out: &mut Vec<Corner>,
    mask_of: impl Fn(&[u8; LANES], u8) -> u32,
) {
    // out[..keep]: suppressed; out[prev..]: the previous row's corners, not suppressed yet.
    let mut keep = out.len();
    let mut prev = keep;
    for y in rect.y0..rect.y1 {
        let cur = out.len();
        scan_row(img, width, rect, y, t, scores, out, &mask_of);
        keep = suppress(width, scores, out, prev..cur, keep);
        out.copy_within(cur.., keep);
        out.truncate(keep + (out.len() - cur));
        prev = keep;
    }
    let end = out.len();
    keep = suppress(width, scores, out, prev..end, keep);
    out.truncate(keep);
}

/// Appends all corners of row `y` of `rect` (before suppression), writing their scores.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn scan_row(
    img: &[u8],
    width: usize,
    rect: PixelRect,
    y: usize,
    t: u8,
    scores: &mut [u8],
    out: &mut Vec<Corner>,
    mask_of: &impl Fn(&[u8; LANES], u8) -> u32,
) {
    let w = width as isize;
    let offsets: [isize; 16] = CIRCLE.map(|(dx, dy)| dy * w + dx);
    let span = rect.x1 - rect.x0;
    if span < LANES {
        for x in rect.x0..rect.x1 {
            let p = y * width + x;
            if let Some(score) = full_test(img, p, &offsets, t) {
                scores[p] = score;
                out.push(Corner { x: x as u32, y: y as u32, score });
            }
        }
        return;
    }
    // Chunk starts 0, 32, 64, … and, for the tail, one last chunk ending at the row end whose
    // lanes already covered are masked off.
    let full = span - span % LANES;
    let last = span - LANES;
    let row = y * width;
    let base = row + rect.x0;
    let mut rows: [&[u8]; 16] = [&[]; 16];
    for (r, off) in rows.iter_mut().zip(&offsets) {
        *r = &img[base.wrapping_add_signed(*off)..][..span];
    }
    let center = &img[base..base + span];
    let starts = (0..full).step_by(LANES).chain((full < span).then_some(last));
    for lo in starts {
        let Ok(c) = <&[u8; LANES]>::try_from(&center[lo..lo + LANES]) else { continue };
        let mut ring: [&[u8; LANES]; 16] = [c; 16];
        for (r, src) in ring.iter_mut().zip(&rows) {
            if let Ok(a) = src[lo..lo + LANES].try_into() {
                *r = a;
            }
        }
        let (maybe_bright, maybe_dark) = pretest(c, &ring, t);
        let s = match (maybe_bright, maybe_dark) {
            (false, false) => continue,
            (true, false) => arc_scores(c, &ring, true),
            (false, true) => arc_scores(c, &ring, false),
            (true, true) => {
                let b = arc_scores(c, &ring, true);
                let d = arc_scores(c, &ring, false);
                let mut s = [0u8; LANES];
                for i in 0..LANES {
                    s[i] = b[i].max(d[i]);
                }
                s
            }
        };
        // Lanes that are corners, as a bit mask (one movemask), then visit only those.
        let mut mask = mask_of(&s, t);
        if lo == last && full < span {
            mask &= u32::MAX << (full - last);
        }
        while mask != 0 {
            let lane = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            let p = base + lo + lane;
            let score = s[lane] - 1;
            scores[p] = score;
            out.push(Corner { x: (p - row) as u32, y: y as u32, score });
        }
    }
}

/// 3x3 non-maximum suppression of `out[range]` against the score map, survivors moved to
/// `out[keep..]` (`keep ≤ range.start`); returns the new `keep`. Ties go to the corner earlier
/// in raster order.
#[inline(always)]
fn suppress(width: usize, scores: &[u8], out: &mut [Corner], range: std::ops::Range<usize>, mut keep: usize) -> usize {
    for i in range {
        let c = out[i];
        let p = c.y as usize * width + c.x as usize;
        let s = c.score;
        let before = [p - width - 1, p - width, p - width + 1, p - 1];
        let after = [p + 1, p + width - 1, p + width, p + width + 1];
        // Branch-free: whether a corner survives is unpredictable.
        let wins = before.iter().fold(true, |a, &q| a & (s >= scores[q]))
            & after.iter().fold(true, |a, &q| a & (s > scores[q]));
        out[keep] = c;
        keep += usize::from(wins);
    }
    keep
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_force_is_corner(img: &[u8], w: usize, x: usize, y: usize, t: u8) -> bool {
        let c = i16::from(img[y * w + x]);
        let vals: Vec<i16> = CIRCLE
            .iter()
            .map(|(dx, dy)| i16::from(img[(y as isize + dy) as usize * w + (x as isize + dx) as usize]))
            .collect();
        let t = i16::from(t);
        (0..16).any(|s| (0..9).all(|k| vals[(s + k) % 16] > c + t) || (0..9).all(|k| vals[(s + k) % 16] < c - t))
    }

    #[test]
    fn detection_matches_brute_force_before_suppression() {
        // Pseudo-random blocky image so that corners of both polarities exist.
        let (w, h) = (97usize, 61usize);
        let mut state = 12345u32;
        let img: Vec<u8> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (((x / 5 + y / 7) * 37 % 256) as u32 ^ (state >> 28)) as u8
            })
            .collect();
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
            detect(&img, w, rect, t, &mut scores, &mut out);
            let raw = scores.iter().filter(|&&s| s > 0).count();
            assert_eq!(raw, n, "t={t}");
            assert!(!out.is_empty() && out.len() <= n);
            // Narrower than a chunk, and a tail chunk that overlaps: same corners as brute force.
            for (x0, x1) in [(10usize, 30usize), (5, 80)] {
                let rect = PixelRect { x0, y0: 5, x1, y1: 40 };
                let mut scores = vec![0u8; w * h];
                detect(&img, w, rect, t, &mut scores, &mut Vec::new());
                let expect = (5..40)
                    .flat_map(|y| (x0..x1).map(move |x| (x, y)))
                    .filter(|&(x, y)| brute_force_is_corner(&img, w, x, y, t))
                    .count();
                assert_eq!(scores.iter().filter(|&&s| s > 0).count(), expect, "t={t} x {x0}..{x1}");
            }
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
