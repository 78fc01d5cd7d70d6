//! Appearance verification of a detection: the taught reference, carried into the detection
//! image by the hit's homography, must look like what is there.
//!
//! Local features can agree on a part of a mark only — the "10" of a look-alike labelled
//! "110", the "3" of mark 23 — and a homography through that part passes every geometric gate.
//! Normalized cross-correlation over the whole mark, cell by cell, sees the rest. A cell is
//! evidence *for* the mark when it correlates, *against* it when it is textured and does not,
//! *covered* when the reference is textured there and the scene is flat (a plain card lying on
//! the mark, glare washing it out), and no evidence when the reference is flat. A contradicting
//! cell is excused when it borders a covered cell (it straddles the cover's edge) or when
//! something stands in front of the mark there (its depth is nearer than the mark's plane:
//! Fig. 17's half-hidden mark); see `LabwareLocator::localize`.

use super::catalog::TaughtMark;
use super::detect::Rejection;
use image::GrayImage;
use nalgebra::Point2;
use sightline_vision::homography::Homography;

/// What one cell of the mark says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum CellVerdict {
    /// Reference and scene correlate.
    Agree,
    /// Both are textured and do not correlate.
    Contradict,
    /// The reference is textured, the scene flat: covered or washed out.
    Covered,
    /// Flat in the reference, or outside the detection image.
    NoEvidence,
}

/// One cell of the comparison grid.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Cell {
    /// Centre in mark coordinates, reference pixels.
    pub centre: Point2<f64>,
    /// Normalized cross-correlation (0 when there is no evidence).
    pub ncc: f64,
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

/// The counts behind an appearance verdict.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Appearance {
    pub agreeing: usize,
    /// Contradicting cells not excused.
    pub contradicting: usize,
    pub covered: usize,
    /// Contradicting cells excused because something nearer stands there.
    pub hidden: usize,
    /// Mean correlation of the cells with evidence.
    pub mean_ncc: Option<f64>,
}

/// Judges the cells: a contradicting cell beside a covered one, or one for which `hidden` says
/// something stands in front of the mark, is excused; more than `max_contradicting` of the
/// cells with evidence contradicting rejects the hit.
pub(crate) fn judge(
    cells: &[Cell],
    hidden: impl Fn(&Cell) -> bool,
    max_contradicting: f64,
) -> Result<Appearance, Rejection> {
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
    let appearance = Appearance {
        agreeing: count(CellVerdict::Agree),
        contradicting,
        covered: covered.len(),
        hidden: hidden_cells,
        mean_ncc: (!evidence.is_empty()).then(|| evidence.iter().sum::<f64>() / evidence.len() as f64),
    };
    let with_evidence = appearance.agreeing + contradicting;
    if with_evidence == 0 || contradicting as f64 > max_contradicting * with_evidence as f64 {
        return Err(Rejection::Appearance {
            agreeing: appearance.agreeing,
            contradicting,
            hidden: hidden_cells,
            max_fraction: max_contradicting,
        });
    }
    Ok(appearance)
}

/// Standard deviation below which a cell is flat, grey levels.
const MIN_TEXTURE_STD: f64 = 6.0;

/// A mark's taught appearance, smoothed once per locator: both sides of the comparison are
/// smoothed over ~3×3 px, so a sub-pixel misregistration of thin strokes (the binary red-mark
/// images) does not read as disagreement.
#[derive(Debug, Clone)]
pub(crate) struct SmoothedReference {
    size_px: [u32; 2],
    values: Vec<f64>,
}

impl SmoothedReference {
    pub fn new(mark: &TaughtMark) -> Self {
        let [w, h] = mark.size_px;
        Self { size_px: mark.size_px, values: box3(&mark.appearance, w as usize, h as usize) }
    }
}

/// Compares the reference with `scene` (the preprocessed detection image) on a `grid` of cells.
pub(crate) fn compare_cells(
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
            'rows: for y in y0..y1 {
                for x in x0..x1 {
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
fn smoothed(image: &GrayImage, x: f64, y: f64) -> Option<f64> {
    const D: f64 = 0.75;
    let mut sum = 0.0;
    for (dx, dy) in [(-D, -D), (D, -D), (-D, D), (D, D)] {
        sum += bilinear(image, x + dx, y + dy)?;
    }
    Some(sum / 4.0)
}

/// Bilinear sample at pixel-centre coordinates; `None` outside the image.
fn bilinear(image: &GrayImage, x: f64, y: f64) -> Option<f64> {
    let (w, h) = image.dimensions();
    if w < 2 || h < 2 || !(x >= 0.0 && y >= 0.0 && x < f64::from(w - 1) && y < f64::from(h - 1)) {
        return None;
    }
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (xi, yi) = (x0 as u32, y0 as u32);
    let p = |dx: u32, dy: u32| f64::from(image.get_pixel(xi + dx, yi + dy)[0]);
    let top = p(0, 0) * (1.0 - fx) + p(1, 0) * fx;
    let bottom = p(0, 1) * (1.0 - fx) + p(1, 1) * fx;
    Some(top * (1.0 - fy) + bottom * fy)
}
