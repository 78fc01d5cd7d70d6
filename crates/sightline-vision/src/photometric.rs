//! Photometric alignment of a reference image with a scene under a homography: the reference
//! compared with the scene cell by cell by normalized cross-correlation ([`compare_cells`],
//! [`Appearance::of`]), and the homography refined on the pixels themselves with a gain and
//! offset ([`realign`]: Gauss–Newton on `Σ (S(H·x) − a·R(x) − b)²`, Lucas & Kanade 1981 in
//! Baker & Matthews' forward-additive form, coarse to fine). Generic vision: it knows images,
//! homographies and grids of cells, not what is printed on them. Seed 000 identifies marks by
//! local features alone; this is the appearance check its application adds on top.

use crate::homography::{Homography, rectangle_corners};
use image::GrayImage;
use nalgebra::{Matrix3, Point2, SMatrix, SVector};

/// What one cell of the reference says about the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CellVerdict {
    /// Reference and scene correlate.
    Agree,
    /// Both are textured and do not correlate.
    Contradict,
    /// The reference is textured, the scene flat: covered or washed out.
    Covered,
    /// Flat in the reference, or outside the scene.
    NoEvidence,
}

/// One cell of the comparison grid.
#[derive(Debug, Clone, Copy)]
pub struct Cell {
    /// Centre in reference pixels.
    pub centre: Point2<f64>,
    /// Normalized cross-correlation (0 when there is no evidence).
    pub ncc: f64,
    /// What the cell says.
    pub verdict: CellVerdict,
    /// Column and row in the grid.
    pub grid: [u32; 2],
}

impl Cell {
    /// Whether `other` is one of the four cells beside this one.
    pub fn borders(&self, other: &Cell) -> bool {
        self.grid[0].abs_diff(other.grid[0]) + self.grid[1].abs_diff(other.grid[1]) == 1
    }
}

/// The counts of a comparison's cells.
#[derive(Debug, Clone, Copy)]
pub struct Appearance {
    /// Cells that agree.
    pub agreeing: usize,
    /// Contradicting cells not excused.
    pub contradicting: usize,
    /// Covered cells.
    pub covered: usize,
    /// Contradicting cells excused because something stands in front of the reference there.
    pub hidden: usize,
    /// Mean correlation of the cells with evidence.
    pub mean_ncc: Option<f64>,
}

impl Appearance {
    /// Counts the cells. A contradicting cell beside a covered one is excused (it straddles the
    /// cover's edge), and so is one for which `hidden` says something stands in front of the
    /// reference (counted as hidden).
    pub fn of(cells: &[Cell], hidden: impl Fn(&Cell) -> bool) -> Self {
        let count = |v: CellVerdict| cells.iter().filter(|c| c.verdict == v).count();
        let covered: Vec<&Cell> = cells.iter().filter(|c| c.verdict == CellVerdict::Covered).collect();
        let (mut contradicting, mut hidden_cells) = (0, 0);
        for c in cells.iter().filter(|c| c.verdict == CellVerdict::Contradict) {
            if covered.iter().any(|k| k.borders(c)) {
                continue;
            }
            if hidden(c) {
                hidden_cells += 1;
            } else {
                contradicting += 1;
            }
        }
        let evidence: Vec<f64> = cells
            .iter()
            .filter(|c| matches!(c.verdict, CellVerdict::Agree | CellVerdict::Contradict))
            .map(|c| c.ncc)
            .collect();
        Self {
            agreeing: count(CellVerdict::Agree),
            contradicting,
            covered: covered.len(),
            hidden: hidden_cells,
            mean_ncc: (!evidence.is_empty()).then(|| evidence.iter().sum::<f64>() / evidence.len() as f64),
        }
    }
}

/// Standard deviation below which a cell is flat, grey levels.
const MIN_TEXTURE_STD: f64 = 6.0;

/// A reference image, smoothed once: both sides of the comparison are smoothed over ~3×3 px, so
/// a sub-pixel misregistration of thin strokes (binary images) does not read as disagreement.
#[derive(Debug, Clone)]
pub struct SmoothedReference {
    size_px: [u32; 2],
    values: Vec<f64>,
    /// The same at 1/[`COARSE_FACTOR`] scale, the coarse level of [`realign`]; `None` when that
    /// would leave fewer than 8 pixels a side.
    coarse: Option<Box<SmoothedReference>>,
}

impl SmoothedReference {
    /// The reference of a `size_px` grey image, row by row.
    pub fn new(size_px: [u32; 2], pixels: &[u8]) -> Self {
        let [w, h] = size_px;
        Self::from_values(size_px, box3(pixels, w as usize, h as usize))
    }

    /// The reference of smoothed `values`, row by row, with its coarse level.
    fn from_values(size_px: [u32; 2], values: Vec<f64>) -> Self {
        let mut reference = Self { size_px, values, coarse: None };
        reference.coarse = reference.downsampled(COARSE_FACTOR).map(Box::new);
        reference
    }

    /// The reference at 1/`k` scale: means of `k`×`k` blocks, smoothed again over 3×3.
    fn downsampled(&self, k: u32) -> Option<Self> {
        let [w, h] = self.size_px.map(|v| v / k);
        if w < 8 || h < 8 {
            return None;
        }
        let blocks = block_means([w, h], k, |x, y| self.values[(y * self.size_px[0] + x) as usize]);
        Some(Self { size_px: [w, h], values: box3(&blocks, w as usize, h as usize), coarse: None })
    }
}

/// Reference pixels compared per cell: every `COMPARE_STRIDE`-th each way. Both sides are
/// smoothed over about 3×3 px, so every second pixel carries nearly all the information.
const COMPARE_STRIDE: usize = 2;

/// Compares the reference, carried into `scene` by `homography` (reference → scene pixels), with
/// the scene on a `grid` of cells: a cell agrees at a correlation of at least `min_ncc`.
pub fn compare_cells(
    reference: &SmoothedReference,
    homography: &Homography,
    scene: &GrayImage,
    grid: [u32; 2],
    min_ncc: f64,
) -> Vec<Cell> {
    let [w, h] = reference.size_px;
    let [gx, gy] = grid.map(|g| g.max(1));
    let reference = &reference.values;
    let mut cells = Vec::with_capacity((gx * gy) as usize);
    for cy in 0..gy {
        for cx in 0..gx {
            let (x0, x1) = (w * cx / gx, w * (cx + 1) / gx);
            let (y0, y1) = (h * cy / gy, h * (cy + 1) / gy);
            let (mut n, mut sr, mut ss, mut srr, mut sss, mut srs) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
            let mut outside = false;
            'rows: for y in (y0..y1).step_by(COMPARE_STRIDE) {
                for x in (x0..x1).step_by(COMPARE_STRIDE) {
                    let r = reference[(y * w + x) as usize];
                    let Some(s) = homography
                        .project(Point2::new(f64::from(x) + 0.5, f64::from(y) + 0.5))
                        .and_then(|p| smoothed(scene, p.x, p.y))
                    else {
                        outside = true;
                        break 'rows;
                    };
                    n += 1.0;
                    sr += r;
                    ss += s;
                    srr += r * r;
                    sss += s * s;
                    srs += r * s;
                }
            }
            let centre = Point2::new(0.5 * f64::from(x0 + x1), 0.5 * f64::from(y0 + y1));
            let var_r = (srr - sr * sr / n) / n;
            let var_s = (sss - ss * ss / n) / n;
            let grid = [cx, cy];
            let min_var = MIN_TEXTURE_STD.powi(2);
            if outside || n < 4.0 || var_r < min_var {
                cells.push(Cell { centre, ncc: 0.0, verdict: CellVerdict::NoEvidence, grid });
                continue;
            }
            if var_s < min_var {
                cells.push(Cell { centre, ncc: 0.0, verdict: CellVerdict::Covered, grid });
                continue;
            }
            let ncc = (srs - sr * ss / n) / n / (var_r * var_s).sqrt();
            let verdict = if ncc >= min_ncc { CellVerdict::Agree } else { CellVerdict::Contradict };
            cells.push(Cell { centre, ncc, verdict, grid });
        }
    }
    cells
}

/// Most Gauss–Newton steps of [`align_photometric`].
const ALIGN_ITERATIONS: usize = 15;
/// Reference pixels sampled by [`align_photometric`]: every `ALIGN_STRIDE`-th, each way.
const ALIGN_STRIDE: u32 = 2;

/// Refines `homography` (reference → scene pixels) so that the smoothed reference, under a
/// gain and offset, matches the scene: minimises `Σ (S(H·x) − a·R(x) − b)²` over the reference
/// pixels `x` by Gauss–Newton with a Levenberg–Marquardt damping (steps that do not lower the
/// cost are refused). The warp is `H · N⁻¹ · (I + P) · N` with `N` normalizing the reference
/// to `[−1, 1]²` and `P` the 8 parameters, so that they are of comparable size.
///
/// `None` when the alignment leaves the scene or does not converge to something lower than
/// the start.
fn align_photometric(
    reference: &SmoothedReference,
    homography: &Homography,
    scene: &GrayImage,
    stride: u32,
    motion: Motion,
) -> Option<Homography> {
    let [w, h] = reference.size_px.map(f64::from);
    let normalize = Matrix3::new(2.0 / w, 0.0, -1.0, 0.0, 2.0 / h, -1.0, 0.0, 0.0, 1.0);
    let start = homography.matrix * normalize.try_inverse()?;
    let samples: Vec<(Point2<f64>, f64)> = (0..reference.size_px[1])
        .step_by(stride as usize)
        .flat_map(|y| (0..reference.size_px[0]).step_by(stride as usize).map(move |x| (x, y)))
        .map(|(x, y)| {
            let p = normalize * nalgebra::Vector3::new(f64::from(x) + 0.5, f64::from(y) + 0.5, 1.0);
            (Point2::new(p.x, p.y), reference.values[(y * reference.size_px[0] + x) as usize])
        })
        .collect();
    let warp =
        |p: &SVector<f64, 8>| start * Matrix3::new(1.0 + p[0], p[1], p[2], p[3], 1.0 + p[4], p[5], p[6], p[7], 1.0);
    // Cost, and the normal equations over the 8 warp parameters, gain and offset.
    let cost = |p: &SVector<f64, 8>,
                ab: [f64; 2],
                mut normal: Option<(&mut SMatrix<f64, 10, 10>, &mut SVector<f64, 10>)>| {
        let m = warp(p);
        let mut sum = 0.0;
        for (x, r) in &samples {
            let q = m * nalgebra::Vector3::new(x.x, x.y, 1.0);
            if q.z.abs() < 1e-12 {
                return None;
            }
            let (u, v) = (q.x / q.z, q.y / q.z);
            let s = bilinear(scene, u, v)?;
            let residual = s - ab[0] * r - ab[1];
            sum += residual * residual;
            if let Some((jtj, jtr)) = normal.as_mut() {
                let gx = (bilinear(scene, u + 1.0, v)? - bilinear(scene, u - 1.0, v)?) / 2.0;
                let gy = (bilinear(scene, u, v + 1.0)? - bilinear(scene, u, v - 1.0)?) / 2.0;
                // d(u, v)/dq, then dq/dP: q = start · (I + P) · x, so dq/dP_ij = start[:, i] · x_j.
                let (du, dv) = ([1.0 / q.z, 0.0, -u / q.z], [0.0, 1.0 / q.z, -v / q.z]);
                let xh = [x.x, x.y, 1.0];
                let mut j = SVector::<f64, 10>::zeros();
                for k in 0..8 {
                    let (row, col) = (k / 3, k % 3);
                    let dq = start.column(row) * xh[col];
                    let (dqu, dqv) =
                        (du[0] * dq[0] + du[1] * dq[1] + du[2] * dq[2], dv[0] * dq[0] + dv[1] * dq[1] + dv[2] * dq[2]);
                    j[k] = gx * dqu + gy * dqv;
                }
                j[8] = -r;
                j[9] = -1.0;
                jtj.ger(1.0, &j, &j, 1.0);
                **jtr += j * residual;
            }
        }
        Some(sum)
    };
    // Gain and offset to start from: least squares of the scene on the reference in place.
    let (mut p, mut ab) = (
        SVector::<f64, 8>::zeros(),
        gain_offset(&samples, |x| {
            let q = start * nalgebra::Vector3::new(x.x, x.y, 1.0);
            bilinear(scene, q.x / q.z, q.y / q.z)
        })?,
    );
    let initial = cost(&p, ab, None)?;
    let (basis, free) = warp_basis(motion, w / h);
    let mut current = initial;
    let mut damping = 1e-3;
    for _ in 0..ALIGN_ITERATIONS {
        let (mut jtj, mut jtr) = (SMatrix::<f64, 10, 10>::zeros(), SVector::<f64, 10>::zeros());
        cost(&p, ab, Some((&mut jtj, &mut jtr)))?;
        let mut improved = false;
        while damping < 1e6 {
            let mut a = basis.transpose() * jtj * basis;
            for i in 0..10 {
                a[(i, i)] = if free[i] { a[(i, i)] * (1.0 + damping) } else { 1.0 };
            }
            let Some(step) = a.cholesky().map(|c| basis * c.solve(&(-(basis.transpose() * jtr)))) else {
                damping *= 10.0;
                continue;
            };
            let trial_p = p + step.fixed_rows::<8>(0);
            let trial_ab = [ab[0] + step[8], ab[1] + step[9]];
            match cost(&trial_p, trial_ab, None) {
                Some(c) if c < current => {
                    let relative_drop = (current - c) / current;
                    (p, ab, current) = (trial_p, trial_ab, c);
                    damping = (damping / 10.0).max(1e-9);
                    improved = relative_drop > 1e-4;
                    break;
                }
                _ => damping *= 10.0,
            }
        }
        if !improved {
            break;
        }
    }
    if current >= initial {
        return None;
    }
    Homography::from_matrix(warp(&p) * normalize)
}

/// The corrections the alignment may make to its start (the coarse level of [`realign`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// Any homography.
    Homography,
    /// Scale, rotation and shift about the reference's centre: a planar target seen straight on
    /// (a top view) is a similarity of its reference, and on a blurred coarse level the full 8
    /// parameters can fold it onto flat scene.
    Similarity,
}

/// The map from the solved parameters to the 10 of the normal equations (8 warp, gain,
/// offset), and which of the solved ones are used. The warp's update `I + P` acts on
/// reference coordinates normalized by the reference's size, so a similarity of pixels is
/// `P = [[s, −θ/aspect, tx], [θ·aspect, s, ty], [0, 0]]`, `aspect = w / h`.
fn warp_basis(motion: Motion, aspect: f64) -> (SMatrix<f64, 10, 10>, [bool; 10]) {
    match motion {
        Motion::Homography => (SMatrix::identity(), [true; 10]),
        Motion::Similarity => {
            let mut b = SMatrix::<f64, 10, 10>::zeros();
            (b[(0, 0)], b[(4, 0)]) = (1.0, 1.0);
            (b[(1, 1)], b[(3, 1)]) = (-1.0 / aspect, aspect);
            (b[(2, 2)], b[(5, 3)], b[(8, 4)], b[(9, 5)]) = (1.0, 1.0, 1.0, 1.0);
            (b, [true, true, true, true, true, true, false, false, false, false])
        }
    }
}

/// Scale of the coarse level of [`realign`].
const COARSE_FACTOR: u32 = 4;

/// Aligns the reference under `homography` (reference → scene pixels) on the pixels, coarse to
/// fine: first the reference and the scene around it at 1/`COARSE_FACTOR` (quarter) scale (both
/// smoothed, so an error of 8–12 px is 2–3 coarse pixels, inside the basin), then at full scale
/// from there. A homography extrapolated from keypoints bunched in the top half of a reference
/// is off most at the far edge; the full-scale basin (about 3 px of smoothing) does not reach it.
///
/// `None` when the alignment fails or moves a corner of the reference more than
/// `max_corner_shift_px` from where `homography` puts it (a correction, not a new detection).
pub fn realign(
    reference: &SmoothedReference,
    homography: &Homography,
    scene: &GrayImage,
    max_corner_shift_px: f64,
    coarse_motion: Motion,
) -> Option<Homography> {
    let start =
        coarse_alignment(reference, homography, scene, max_corner_shift_px, coarse_motion).unwrap_or(*homography);
    let refined = align_photometric(reference, &start, scene, ALIGN_STRIDE, Motion::Homography)?;
    let [w, h] = reference.size_px.map(f64::from);
    (corner_shift(homography, &refined, (w, h))? <= max_corner_shift_px).then_some(refined)
}

/// How far apart `a` and `b` put the corners of a `size` (w, h) reference at most, pixels.
pub fn corner_shift(a: &Homography, b: &Homography, size: (f64, f64)) -> Option<f64> {
    rectangle_corners(size.0, size.1)
        .iter()
        .map(|c| Some((a.project(*c)? - b.project(*c)?).norm()))
        .try_fold(0.0, |m: f64, d| Some(m.max(d?)))
}

/// The coarse level of [`realign`], mapped back to full scale. A coarse pixel `c` of the
/// reference covers reference pixels `k·c … k·c + k` (the reference's corner convention); a
/// coarse scene pixel `i` is the block of scene pixels whose centre is `k·i + (k − 1)/2`
/// (the scene's centre convention), plus the patch's origin.
fn coarse_alignment(
    reference: &SmoothedReference,
    homography: &Homography,
    scene: &GrayImage,
    margin_px: f64,
    motion: Motion,
) -> Option<Homography> {
    let k = COARSE_FACTOR;
    let coarse_reference = reference.coarse.as_deref()?;
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    let [w, h] = reference.size_px.map(f64::from);
    for c in rectangle_corners(w, h) {
        let p = homography.project(c)?;
        (lo, hi) = ([lo[0].min(p.x), lo[1].min(p.y)], [hi[0].max(p.x), hi[1].max(p.y)]);
    }
    let (sw, sh) = scene.dimensions();
    let pad = margin_px + f64::from(4 * k);
    let x0 = (lo[0] - pad).max(0.0) as u32 / k * k;
    let y0 = (lo[1] - pad).max(0.0) as u32 / k * k;
    let x1 = ((hi[0] + pad).max(0.0) as u32).min(sw);
    let y1 = ((hi[1] + pad).max(0.0) as u32).min(sh);
    let (pw, ph) = ((x1.saturating_sub(x0)) / k, (y1.saturating_sub(y0)) / k);
    if pw < 8 || ph < 8 {
        return None;
    }
    let raw = scene.as_raw();
    let blocks = block_means([pw, ph], k, |x, y| f64::from(raw[((y0 + y) * sw + x0 + x) as usize]));
    let smoothed_blocks: Vec<u8> =
        box3(&blocks, pw as usize, ph as usize).into_iter().map(|v| v.round().clamp(0.0, 255.0) as u8).collect();
    let patch = GrayImage::from_raw(pw, ph, smoothed_blocks)?;
    let kf = f64::from(k);
    let half = (kf - 1.0) / 2.0;
    let reference_up = Matrix3::new(kf, 0.0, 0.0, 0.0, kf, 0.0, 0.0, 0.0, 1.0);
    let scene_up = Matrix3::new(kf, 0.0, half + f64::from(x0), 0.0, kf, half + f64::from(y0), 0.0, 0.0, 1.0);
    let scene_down = scene_up.try_inverse()?;
    let coarse = Homography::from_matrix(scene_down * homography.matrix * reference_up)?;
    let aligned = align_photometric(coarse_reference, &coarse, &patch, 1, motion)?;
    Homography::from_matrix(scene_up * aligned.matrix * reference_up.try_inverse()?)
}

/// Means of `k`×`k` blocks of the values `at(x, y)`: a `size` image at 1/`k` scale, rounded to
/// grey levels.
fn block_means(size: [u32; 2], k: u32, at: impl Fn(u32, u32) -> f64) -> Vec<u8> {
    let [w, h] = size;
    (0..w * h)
        .map(|i| {
            let (cx, cy) = (i % w, i / w);
            let sum: f64 = (0..k * k).map(|j| at(cx * k + j % k, cy * k + j / k)).sum();
            (sum / f64::from(k * k)).round().clamp(0.0, 255.0) as u8
        })
        .collect()
}

/// Least-squares gain and offset `[a, b]` of `scene(x) ≈ a · r + b` over the samples.
fn gain_offset(samples: &[(Point2<f64>, f64)], scene: impl Fn(&Point2<f64>) -> Option<f64>) -> Option<[f64; 2]> {
    let (mut n, mut sr, mut ss, mut srr, mut srs) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (x, r) in samples {
        let s = scene(x)?;
        n += 1.0;
        sr += r;
        ss += s;
        srr += r * r;
        srs += r * s;
    }
    let var = srr - sr * sr / n;
    if !(n >= 4.0 && var > 0.0) {
        return None;
    }
    let a = (srs - sr * ss / n) / var;
    Some([a, (ss - a * sr) / n])
}

/// 3×3 box mean of a `w × h` image (edges replicated).
fn box3(pixels: &[u8], w: usize, h: usize) -> Vec<f64> {
    let at = |x: usize, y: usize| f64::from(pixels[y * w + x]);
    let mut out = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let mut sum = 0.0;
            for yy in [y.saturating_sub(1), y, (y + 1).min(h - 1)] {
                for xx in [x.saturating_sub(1), x, (x + 1).min(w - 1)] {
                    sum += at(xx, yy);
                }
            }
            out.push(sum / 9.0);
        }
    }
    out
}

/// Mean of four bilinear samples around `(x, y)`, about a 3×3 px box.
#[inline]
fn smoothed(image: &GrayImage, x: f64, y: f64) -> Option<f64> {
    const D: f64 = 0.75;
    let mut sum = 0.0;
    for (dx, dy) in [(-D, -D), (D, -D), (-D, D), (D, D)] {
        sum += bilinear(image, x + dx, y + dy)?;
    }
    Some(sum / 4.0)
}

/// Bilinear sample at pixel-centre coordinates; `None` outside the image.
#[inline]
pub(crate) fn bilinear(image: &GrayImage, x: f64, y: f64) -> Option<f64> {
    let (w, h) = image.dimensions();
    if w < 2 || h < 2 || !(x >= 0.0 && y >= 0.0 && x < f64::from(w - 1) && y < f64::from(h - 1)) {
        return None;
    }
    // Non-negative here, so truncation is the floor (without the libm call).
    let (xi, yi) = (x as usize, y as usize);
    let (fx, fy) = (x - xi as f64, y - yi as f64);
    let (row, i) = (w as usize, yi * w as usize + xi);
    let p = image.as_raw();
    let at = |k: usize| f64::from(p[k]);
    let top = at(i) * (1.0 - fx) + at(i + 1) * fx;
    let bottom = at(i + row) * (1.0 - fx) + at(i + row + 1) * fx;
    Some(top * (1.0 - fy) + bottom * fy)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth texture with strokes of several sizes, defined everywhere.
    fn texture(x: f64, y: f64) -> f64 {
        let waves = (x * 0.31).sin() * (y * 0.23).cos() + 0.6 * ((x + 2.0 * y) * 0.17).sin();
        let blobs = ((x * 0.09).sin() * (y * 0.11).sin()).powi(3);
        128.0 + 60.0 * waves + 50.0 * blobs
    }

    /// A 120 × 80 reference of [`texture`].
    fn textured_reference() -> SmoothedReference {
        let (w, h) = (120u32, 80u32);
        SmoothedReference::from_values(
            [w, h],
            (0..w * h).map(|i| texture(f64::from(i % w) + 0.5, f64::from(i / w) + 0.5)).collect(),
        )
    }

    /// A `width` × `height` scene of the mark under `truth`: each pixel is `value` at its
    /// place in mark coordinates.
    fn scene_under(truth: &Homography, width: u32, height: u32, value: impl Fn(f64, f64) -> u8) -> GrayImage {
        let inverse = Homography::from_matrix(truth.matrix.try_inverse().expect("invertible")).expect("inverse");
        GrayImage::from_fn(width, height, |u, v| {
            let p = inverse.project(Point2::new(f64::from(u), f64::from(v))).expect("finite");
            image::Luma([value(p.x, p.y)])
        })
    }

    /// The 120 × 80 mark's largest corner error of `h` against `truth`, pixels.
    fn corner_error(h: &Homography, truth: &Homography) -> f64 {
        corner_shift(h, truth, (120.0, 80.0)).expect("finite")
    }

    #[test]
    fn photometric_alignment_recovers_a_homography_several_pixels_off() {
        let reference = textured_reference();
        // The scene: the mark under a perspective homography, 0.8 gain and +20 offset.
        let truth = Homography::from_matrix(Matrix3::new(1.3, 0.12, 60.0, -0.05, 1.2, 40.0, 0.0006, -0.0004, 1.0))
            .expect("homography");
        let scene = scene_under(&truth, 300, 200, |x, y| (0.8 * texture(x, y) + 20.0).round().clamp(0.0, 255.0) as u8);
        let error = |hm: &Homography| corner_error(hm, &truth);
        // Off by a shift, a scale and a perspective term: 3–5 px at the corners.
        let start = Homography::from_matrix(
            Matrix3::new(1.0, 0.0, 2.5, 0.0, 1.0, -1.5, 0.00001, 0.0, 1.0)
                * truth.matrix
                * Matrix3::new(1.02, 0.0, 0.0, 0.0, 0.99, 0.0, 0.0, 0.0, 1.0),
        )
        .expect("start");
        assert!((3.0..6.0).contains(&error(&start)), "start error {}", error(&start));
        let aligned = realign(&reference, &start, &scene, 8.0, Motion::Homography).expect("aligned");
        assert!(error(&aligned) < 0.3, "aligned error {} px", error(&aligned));
        // A correction beyond the bound is refused.
        assert!(realign(&reference, &start, &scene, 1.0, Motion::Homography).is_none());
    }

    /// A binary mark like the red path's (a thin border, blocks in its top half) whose start
    /// homography is stretched 12 % downwards from its top edge, as one extrapolated from
    /// keypoints in the top half: the bottom corners are 11–13 px off. Full scale alone does
    /// not reach (its basin is the 3 px of smoothing); coarse to fine does.
    #[test]
    fn coarse_to_fine_realignment_recovers_a_binary_mark_a_dozen_pixels_off() {
        let (w, h) = (120u32, 80u32);
        let white = |x: u32, y: u32| {
            let border = x < 3 || y < 3 || x >= w - 3 || y >= h - 3;
            let blocks =
                (10..34).contains(&y) && ((12..40).contains(&x) || (70..84).contains(&x) || (96..104).contains(&x));
            border || blocks
        };
        let binary: Vec<u8> = (0..w * h).map(|i| if white(i % w, i / w) { 255 } else { 0 }).collect();
        let reference = SmoothedReference::from_values([w, h], box3(&binary, w as usize, h as usize));
        let truth = Homography::from_matrix(Matrix3::new(1.2, 0.05, 50.0, -0.03, 1.15, 30.0, 0.0004, -0.0003, 1.0))
            .expect("homography");
        let scene = scene_under(&truth, 260, 180, |x, y| {
            let inside = x >= 0.0 && y >= 0.0 && x < f64::from(w) && y < f64::from(h);
            if inside && white(x as u32, y as u32) { 255 } else { 0 }
        });
        let error = |hm: &Homography| corner_error(hm, &truth);
        let start = Homography::from_matrix(truth.matrix * Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.12, 0.0, 0.0, 0.0, 1.0))
            .expect("start");
        assert!((10.0..14.0).contains(&error(&start)), "start error {}", error(&start));
        let fine_only = align_photometric(&reference, &start, &scene, ALIGN_STRIDE, Motion::Homography)
            .map_or(f64::INFINITY, |a| error(&a));
        assert!(fine_only > 2.0, "full scale alone reached {fine_only} px");
        // The scene's edges are whole pixels (binary, unsmoothed): about a pixel at the corners.
        let aligned = realign(&reference, &start, &scene, 24.0, Motion::Homography).expect("aligned");
        assert!(error(&aligned) < 1.5, "aligned error {} px", error(&aligned));
        assert!(realign(&reference, &start, &scene, 8.0, Motion::Homography).is_none());
    }

    /// Under `Motion::Similarity` the correction stays a similarity of pixels: a textured mark
    /// placed by a similarity is recovered from a start 3–5 px off, and the result has no
    /// perspective or shear (fails with the rotation column's aspect factors swapped).
    #[test]
    fn similarity_motion_recovers_a_similarity_and_stays_one() {
        let reference = textured_reference();
        let similarity = |scale: f64, degrees: f64, tx: f64, ty: f64| {
            let (s, c) = degrees.to_radians().sin_cos();
            Homography::from_matrix(Matrix3::new(scale * c, -scale * s, tx, scale * s, scale * c, ty, 0.0, 0.0, 1.0))
                .expect("similarity")
        };
        let truth = similarity(1.15, 6.0, 70.0, 40.0);
        let scene = scene_under(&truth, 300, 220, |x, y| (0.9 * texture(x, y) + 10.0).round().clamp(0.0, 255.0) as u8);
        let start = similarity(1.17, 7.2, 72.0, 38.5);
        let before = corner_error(&start, &truth);
        assert!((3.0..6.0).contains(&before), "start error {before}");
        let aligned = align_photometric(&reference, &start, &scene, ALIGN_STRIDE, Motion::Similarity).expect("aligned");
        let after = corner_error(&aligned, &truth);
        assert!(after < 0.3, "aligned error {after} px");
        let m = aligned.matrix / aligned.matrix[(2, 2)];
        assert!(m[(2, 0)].abs() < 1e-12 && m[(2, 1)].abs() < 1e-12, "perspective {m}");
        assert!((m[(0, 0)] - m[(1, 1)]).abs() < 1e-9 && (m[(0, 1)] + m[(1, 0)]).abs() < 1e-9, "not a similarity {m}");
    }

    /// Under the true homography every cell of the textured reference agrees with the scene (at
    /// another gain and offset); on a flat scene every cell is covered; on another texture most
    /// contradict; where the reference leaves the scene there is no evidence.
    #[test]
    fn cells_agree_only_where_the_scene_shows_the_reference() {
        let reference = textured_reference();
        let truth = Homography::from_matrix(Matrix3::new(1.1, 0.05, 40.0, -0.04, 1.05, 30.0, 0.0, 0.0, 1.0))
            .expect("homography");
        let verdicts = |scene: &GrayImage| -> Vec<CellVerdict> {
            compare_cells(&reference, &truth, scene, [6, 4], 0.8).iter().map(|c| c.verdict).collect()
        };
        let count = |v: &[CellVerdict], which: CellVerdict| v.iter().filter(|&&c| c == which).count();
        let same = scene_under(&truth, 240, 180, |x, y| (0.7 * texture(x, y) + 30.0).round().clamp(0.0, 255.0) as u8);
        assert_eq!(count(&verdicts(&same), CellVerdict::Agree), 24, "{:?}", verdicts(&same));
        let flat = GrayImage::from_pixel(240, 180, image::Luma([128]));
        assert_eq!(count(&verdicts(&flat), CellVerdict::Covered), 24);
        let other = scene_under(&truth, 240, 180, |x, y| texture(0.8 * y + 17.0, 1.3 * x + 5.0).round() as u8);
        let against = verdicts(&other);
        assert!(count(&against, CellVerdict::Contradict) >= 20, "{against:?}");
        // A scene 100 px wide shows the reference's first 54 px or so (x = 40 + 1.1·x_ref): the two
        // columns of cells inside it agree, the cells past its edge say nothing.
        let cut = scene_under(&truth, 100, 180, |x, y| (0.7 * texture(x, y) + 30.0).round().clamp(0.0, 255.0) as u8);
        let cut = verdicts(&cut);
        assert_eq!((count(&cut, CellVerdict::Agree), count(&cut, CellVerdict::NoEvidence)), (8, 16), "{cut:?}");
    }

    /// A contradicting cell beside a covered one is excused, one that `hidden` names counts as
    /// hidden, the rest contradict; the mean correlation is over the agreeing and contradicting
    /// cells.
    #[test]
    fn the_appearance_excuses_cells_at_a_cover_s_edge_and_hidden_ones() {
        use CellVerdict::*;
        let verdicts = [Agree, Agree, Covered, Contradict, Contradict, Contradict, NoEvidence, Agree];
        let cells: Vec<Cell> = verdicts
            .iter()
            .enumerate()
            .map(|(i, &verdict)| {
                let i = i as u32;
                let ncc = match verdict {
                    Agree => 0.9,
                    Contradict => 0.1,
                    _ => 0.0,
                };
                Cell { centre: Point2::new(f64::from(i), 0.0), ncc, verdict, grid: [i, 0] }
            })
            .collect();
        // Cell 3 borders the covered cell 2; cell 5 is hidden; cell 4 contradicts.
        let a = Appearance::of(&cells, |c| c.grid[0] == 5);
        assert_eq!((a.agreeing, a.contradicting, a.covered, a.hidden), (3, 1, 1, 1));
        let mean = a.mean_ncc.expect("evidence");
        assert!((mean - (3.0 * 0.9 + 3.0 * 0.1) / 6.0).abs() < 1e-12, "{mean}");
        let none = Appearance::of(&cells[6..7], |_| false);
        assert_eq!((none.agreeing, none.contradicting, none.mean_ncc), (0, 0, None));
    }
}
