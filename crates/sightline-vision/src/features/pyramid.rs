//! Image pyramid (bilinear downscaling, OpenCV `resize(INTER_LINEAR)` geometry) and the 7x7,
//! σ = 2 Gaussian that ORB applies before sampling BRIEF pairs (OpenCV `ORB::detectAndCompute`).
//! Both in 8-bit fixed point, written as slice loops the compiler vectorises.

/// A grayscale image as a plain row-major buffer.
#[derive(Debug, Clone)]
pub(crate) struct Plane {
    pub data: Vec<u8>,
    pub width: usize,
    pub height: usize,
}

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

/// Runs `$generic(args)` compiled with AVX2 when the CPU has it.
macro_rules! with_avx2 {
    ($avx2:ident, $generic:ident, fn($($arg:ident: $ty:ty),*) -> $ret:ty) => {{
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        fn $avx2($($arg: $ty),*) -> $ret {
            $generic($($arg),*)
        }
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2, checked on the line above, which is the only
                // requirement `#[target_feature(enable = "avx2")]` puts on the caller.
                return unsafe { $avx2($($arg),*) };
            }
        }
        $generic($($arg),*)
    }};
}

/// Bilinear resize of `src` (`src_w × src_h`) to `dst_w × dst_h` (all ≥ 2, no upscaling).
pub(crate) fn downscale(src: &[u8], src_w: usize, src_h: usize, dst_w: usize, dst_h: usize) -> Plane {
    with_avx2!(
        downscale_avx2,
        downscale_generic,
        fn(src: &[u8], src_w: usize, src_h: usize, dst_w: usize, dst_h: usize) -> Plane
    )
}

#[inline(always)]
fn downscale_generic(src: &[u8], src_w: usize, src_h: usize, dst_w: usize, dst_h: usize) -> Plane {
    let xs = axis_map(src_w, dst_w);
    let ys = axis_map(src_h, dst_h);
    let mut data = vec![0u8; dst_w * dst_h];
    // Vertical blend of the two source rows (vectorised, ×256 in u16), then the horizontal
    // blend gathers from that one row.
    let mut vrow = vec![0u16; src_w];
    for (row_out, &(i, wy)) in data.chunks_exact_mut(dst_w).zip(&ys) {
        let a = &src[i * src_w..(i + 1) * src_w];
        let b = &src[(i + 1) * src_w..(i + 2) * src_w];
        let (wa, wb) = ((256 - wy) as u16, wy as u16);
        for ((v, &pa), &pb) in vrow.iter_mut().zip(a).zip(b) {
            *v = u16::from(pa) * wa + u16::from(pb) * wb;
        }
        for (o, &(j, wx)) in row_out.iter_mut().zip(&xs) {
            let Some(&[va, vb]) = vrow.get(j..j + 2).and_then(|p| <&[u16; 2]>::try_from(p).ok()) else { continue };
            *o = ((u32::from(va) * (256 - wx) + u32::from(vb) * wx + (1 << 15)) >> 16) as u8;
        }
    }
    Plane { data, width: dst_w, height: dst_h }
}

/// 7-tap Gaussian, σ = 2, ×256 (sums to 256).
const GAUSS7: [u16; 7] = [18, 34, 49, 54, 49, 34, 18];

/// 7x7 Gaussian blur (σ = 2), borders replicated. Needs width and height ≥ 7.
pub(crate) fn gaussian_blur(src: &[u8], w: usize, h: usize) -> Vec<u8> {
    with_avx2!(gaussian_blur_avx2, gaussian_blur_generic, fn(src: &[u8], w: usize, h: usize) -> Vec<u8>)
}

#[inline(always)]
fn gaussian_blur_generic(src: &[u8], w: usize, h: usize) -> Vec<u8> {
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
        // A horizontal ramp I = 2x stays a ramp with slope 2·ratio at the half-pixel positions.
        let ramp: Vec<u8> = (0..30).flat_map(|_| (0..120).map(|x| (2 * x) as u8)).collect();
        let small = downscale(&ramp, 120, 30, 100, 25);
        for x in 2..98 {
            let expect = 2.0 * ((x as f64 + 0.5) * 1.2 - 0.5);
            let got = f64::from(small.data[10 * 100 + x]);
            assert!((got - expect).abs() <= 1.0, "x={x}: {got} vs {expect}");
        }
    }
}
