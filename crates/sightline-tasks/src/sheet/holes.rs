//! The layout checked against the cut-outs the depth camera sees open (issue #23: a layout
//! shifted 50 mm changed verdicts without a warning). Only an empty cut-out shows its edges (a
//! part flush in place leaves a flat sheet), so the check runs on the floor seen through them:
//! 1. **Hole points.** The valid points more than `fallen_depth_m` below the sheet plane (the
//!    floor, the slats or a part below the sheet) within the layout's box, carried along their
//!    rays (Eq. 2–3) back onto the sheet plane: the sheet hides everything below it except
//!    through an opening, so there they lie inside a cut-out.
//! 2. **Share outside.** A raster of every part's outline grown by the tolerance
//!    ([`SheetConfig::layout_tolerance_m`], default one depth pixel's footprint at the camera's
//!    range to the layout's centre, `range / f`: ≈ 3 mm at 1.7 m for the Kinect v1), and the share
//!    of the hole points outside it.
//! 3. **Offset.** When that share exceeds [`MIN_GAIN_SHARE`], a coarse-to-fine search of shifts
//!    (10, 2, 0.5 mm steps up to [`SEARCH_REACH_M`]) for the one putting the most hole points
//!    inside the outlines: the middle of the shifts that do.
//! 4. **Verdict.** A shift longer than the tolerance that puts at least [`MIN_GAIN_SHARE`] more of
//!    the hole points inside is an error stating the offset: no verdict from a mis-registered
//!    layout. Too few hole points (no open cut-out) cannot judge it: a note says so.

use super::analyzer::SheetAnalyzer;
use super::raster::{Grid, cells_at_least};
use crate::TaskError;
use nalgebra::Point3;
use sightline_geometry::cloud::OrganizedCloud;

/// Farthest shift searched, metres: twice the 50 mm offset of issue #23; a layout farther off
/// than that has its cut-outs beyond the default ROI margin anyway.
pub const SEARCH_REACH_M: f64 = 0.1;

/// Share of the hole points a shift must bring inside the outlines to count as an offset: the
/// right layout leaves 0.0 % of them outside on the simulator's seed-7 sheet, the layout 50 mm
/// off 34.1 % (`tests/sheet_holes.rs`).
pub const MIN_GAIN_SHARE: f64 = 0.05;

/// Hole points searched at most (evenly subsampled): enough for a share to 1 %.
const MAX_POINTS: usize = 20_000;

/// The union of the parts' outlines grown by a margin, on one grid.
struct OutlineRaster {
    grid: Grid,
    inside: Vec<bool>,
}

impl OutlineRaster {
    fn new(outlines: &[Vec<[f64; 2]>], (lo, hi): ([f64; 2], [f64; 2]), grow_m: f64) -> Self {
        let reach = grow_m + SEARCH_REACH_M;
        let (lo, hi) = ([lo[0] - reach, lo[1] - reach], [hi[0] + reach, hi[1] + reach]);
        let area = (hi[0] - lo[0]) * (hi[1] - lo[1]);
        let cell = (0.5 * grow_m).max(0.0005).max((area / 16.0e6).sqrt());
        let grid = Grid::covering(lo, hi, cell);
        let mut inside = vec![false; grid.cols * grid.rows];
        for outline in outlines {
            let (mut a, mut b) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for q in outline {
                a = [a[0].min(q[0]), a[1].min(q[1])];
                b = [b[0].max(q[0]), b[1].max(q[1])];
            }
            let index = |x: f64, o: f64, count: usize| (((x - o) / cell).floor().max(0.0) as usize).min(count);
            let (i0, j0) = (index(a[0] - grow_m, lo[0], grid.cols), index(a[1] - grow_m, lo[1], grid.rows));
            let (i1, j1) =
                (index(b[0] + grow_m, lo[0], grid.cols - 1) + 1, index(b[1] + grow_m, lo[1], grid.rows - 1) + 1);
            let sub = Grid {
                origin: [lo[0] + i0 as f64 * cell, lo[1] + j0 as f64 * cell],
                cell,
                cols: i1.saturating_sub(i0),
                rows: j1.saturating_sub(j0),
            };
            for (k, in_outline) in cells_at_least(outline, &sub, -grow_m).into_iter().enumerate() {
                if in_outline {
                    inside[(j0 + k / sub.cols) * grid.cols + i0 + k % sub.cols] = true;
                }
            }
        }
        Self { grid, inside }
    }

    /// Hole points inside the outlines moved by `shift`.
    fn count(&self, points: &[[f64; 2]], shift: [f64; 2]) -> usize {
        points
            .iter()
            .filter(|q| {
                self.grid
                    .cell_of(q[0] - shift[0], q[1] - shift[1])
                    .is_some_and(|(i, j)| self.inside[j * self.grid.cols + i])
            })
            .count()
    }
}

/// The hole points of step 1 (sheet frame, `[x, y]`), evenly subsampled to [`MAX_POINTS`].
fn hole_points(analyzer: &SheetAnalyzer, cloud: &OrganizedCloud) -> Vec<[f64; 2]> {
    let cfg = analyzer.config();
    let base_from_camera = analyzer.base_from_camera();
    let origin = base_from_camera.translation();
    let (lo, hi) = analyzer.layout().bounds();
    let below = cfg.sheet_z_m - cfg.fallen_depth_m;
    let points: Vec<[f64; 2]> = cloud
        .points
        .iter()
        .zip(&cloud.valid)
        .filter(|(_, valid)| **valid)
        .filter_map(|(p, _)| {
            let p = base_from_camera.transform_point(&Point3::new(p.x as f64, p.y as f64, p.z as f64));
            if p.z >= below || p.z >= origin.z {
                return None;
            }
            let s = (cfg.sheet_z_m - origin.z) / (p.z - origin.z);
            let q = [origin.x + s * (p.x - origin.x), origin.y + s * (p.y - origin.y)];
            (lo[0] <= q[0] && q[0] <= hi[0] && lo[1] <= q[1] && q[1] <= hi[1]).then_some(q)
        })
        .collect();
    let stride = points.len().div_ceil(MAX_POINTS).max(1);
    points.into_iter().step_by(stride).collect()
}

/// The shift of step 3 and its count: 10 mm then 2 mm steps, ties to the shorter shift, then
/// 0.5 mm steps within 6 mm of it (the grown outlines' plateau of equal counts is about twice
/// the tolerance wide): the mean of the shifts with the most points inside.
fn best_shift(raster: &OutlineRaster, points: &[[f64; 2]]) -> ([f64; 2], usize) {
    let grid = |centre: [f64; 2], step: f64, reach: f64| {
        let n = (reach / step).round() as i64;
        (-n..=n).flat_map(move |i| (-n..=n).map(move |j| [centre[0] + i as f64 * step, centre[1] + j as f64 * step]))
    };
    let mut best = ([0.0, 0.0], raster.count(points, [0.0, 0.0]));
    for (step, reach) in [(0.01, SEARCH_REACH_M), (0.002, 0.01)] {
        for shift in grid(best.0, step, reach) {
            let count = raster.count(points, shift);
            let shorter = shift[0].hypot(shift[1]) < best.0[0].hypot(best.0[1]);
            if count > best.1 || (count == best.1 && shorter) {
                best = (shift, count);
            }
        }
    }
    let fine: Vec<_> = grid(best.0, 0.0005, 0.006).map(|shift| (shift, raster.count(points, shift))).collect();
    let most = fine.iter().map(|(_, count)| *count).max().unwrap_or(best.1);
    let top: Vec<_> = fine.iter().filter(|(_, count)| *count == most).map(|(shift, _)| shift).collect();
    let mean = |k: usize| top.iter().map(|s| s[k]).sum::<f64>() / top.len() as f64;
    ([mean(0), mean(1)], most)
}

/// Steps 1–4 on a cropped cloud ([`SheetAnalyzer::crop`]): a note for the report, or an error
/// stating the offset between the layout and the measured cut-outs.
pub fn check_layout(analyzer: &SheetAnalyzer, cloud: &OrganizedCloud) -> Result<String, TaskError> {
    let cfg = analyzer.config();
    let layout = analyzer.layout();
    let (lo, hi) = layout.bounds();
    let tolerance = cfg.layout_tolerance_m.unwrap_or_else(|| {
        let centre = Point3::new(0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), cfg.sheet_z_m);
        let camera = analyzer.camera();
        (centre.coords - analyzer.base_from_camera().translation()).norm() / camera.fx.min(camera.fy)
    });
    let points = hole_points(analyzer, cloud);
    let n = points.len();
    if n < cfg.min_points {
        return Ok(format!(
            "layout not checked against the cut-outs: {n} points seen through open cut-outs (need {}); parts in \
             place leave a flat sheet",
            cfg.min_points
        ));
    }
    let outlines: Vec<_> = layout.parts.iter().map(|p| p.outline()).collect();
    let raster = OutlineRaster::new(&outlines, (lo, hi), tolerance);
    let at_zero = raster.count(&points, [0.0, 0.0]);
    let share = |count: usize| 100.0 * (n - count) as f64 / n as f64;
    let outside = format!(
        "{:.1} % of the {n} points seen through the open cut-outs lie more than {:.1} mm outside every part's outline",
        share(at_zero),
        1000.0 * tolerance
    );
    if ((n - at_zero) as f64) <= MIN_GAIN_SHARE * n as f64 {
        return Ok(format!("layout checked against the cut-outs: {outside}"));
    }
    let (shift, count) = best_shift(&raster, &points);
    let offset = shift[0].hypot(shift[1]);
    if offset > tolerance && (count - at_zero) as f64 >= MIN_GAIN_SHARE * n as f64 {
        return Err(TaskError::BadInput {
            source_name: "layout".into(),
            message: format!(
                "the layout is {:.1} mm off the measured cut-outs (dx {:+.1} mm, dy {:+.1} mm): {outside}, {:.1} % \
                 with the layout moved by that offset (limit {:.1} mm); check the layout's origin and the \
                 calibration",
                1000.0 * offset,
                1000.0 * shift[0],
                1000.0 * shift[1],
                share(count),
                1000.0 * tolerance
            ),
        });
    }
    Ok(format!(
        "layout checked against the cut-outs: {outside}; no shift up to {:.0} mm does better by {:.0} % (best {:+.1}, \
         {:+.1} mm)",
        1000.0 * SEARCH_REACH_M,
        100.0 * MIN_GAIN_SHARE,
        1000.0 * shift[0],
        1000.0 * shift[1]
    ))
}
