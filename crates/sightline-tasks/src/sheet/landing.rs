//! Where a part that fell through its cut-out lies (step 6 of [`super::analyzer`]): the floor
//! below the cut-out on a grid, and the search over the places a falling part can land.
//!
//! A part falls flat onto the floor, up to `fall_slide_m` off straight below its cut-out along x
//! and y and turned by any angle. Each depth pixel whose ray meets the top of a part lying on
//! the floor in that landing area belongs to one cell of a `CELL_M` grid centred on the part's
//! centre. A frame adds each such pixel's height above the floor into its cell (the pixels at
//! floor level only: the sheet and the slats hide the rest). Every candidate place — the
//! footprint turned by one of [`TURN_STEP_DEG`]'s steps (fewer for a rectangle's half-turn
//! symmetry, one for a disc) and slid by whole cells — is a set of cell runs per grid row, so
//! with row prefix sums a place costs one subtraction per row, not one per pixel.
//!
//! Each place gives the mean height `m` of the `N` points it covers and a score
//! `(m − t/2) / se`, `t` the part's thickness: a part lying there raises them by `t`, bare
//! floor by 0. `se` is the standard error of `m` under the depth camera's noise σ at normal
//! incidence (the configured `DepthNoiseModel`, the Kinect v1 by default) over the `F` frames of the
//! temporal mean:
//! `se² = σ²/F · ((1 − c)/N + c · min(1, 81/N))`. Half the variance (`c = ½`) is shared by the
//! pixels of one 9×9 correlation window (the Kinect's disparity matching), which a mean over the
//! pixels does not average away. This is a generalised likelihood-ratio test: the best place
//! against bare floor. The places of one turn and row offset are summed for every slide along x
//! at once (contiguous windows of the prefix sums) and `g(N)` comes from a table: on the 100-part
//! bench frame (40 empty cut-outs) the per-part stage went from 2.17–2.50 ms to 3.28 ms with
//! the search, 20–28 µs a landing area (crop + parts 4.7 ms; 8.5 ms with a first version that
//! summed each place on its own and took a square root per place). Only the pixels of cells some
//! place covers are kept (not the grid square's corners).
//!
//! Written here rather than taken from a crate: this is a template search over a few thousand
//! cells with a custom score, which no image-processing crate offers in this form.

use super::layout::{Part, PartShape};
use super::raster::{Grid, cells_at_least};
use sightline_geometry::DepthNoiseModel;

/// Grid cell, metres.
pub const CELL_M: f64 = 0.005;
/// Turn step of the candidate places, degrees.
pub const TURN_STEP_DEG: f64 = 10.0;
/// Fraction of the Kinect v1 noise variance shared by a 9×9 correlation window.
const SHARED_VARIANCE: f64 = 0.5;
/// Pixels of one correlation window.
const WINDOW_PIXELS: f64 = 81.0;

/// One grid row's run of cells `[first, end)` of a turned footprint, relative to the centre cell.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Run {
    row: i32,
    first: i32,
    end: i32,
}

/// The landing area of one part on the grid, built once per camera pose.
#[derive(Debug, Clone, Default)]
pub struct LandingGrid {
    /// Cells per side (odd; the centre cell holds the part's centre).
    side: usize,
    /// The part may slide this many cells off straight below, each way along x and y.
    slide_cells: i32,
    /// Per turn: the turn in degrees and the footprint's runs.
    turns: Vec<(f64, Vec<Run>)>,
    /// For each cell, whether it lies in the landing zone proper (the footprint grown by the
    /// slide), over which the seen fraction is reported.
    in_zone: Vec<bool>,
    /// For each cell, whether some place covers it or it is in the zone: the pixels of the
    /// other cells (the grid square's corners) change nothing and are not kept.
    kept: Vec<bool>,
}

/// The best place found for a fallen part.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Place {
    /// Offset from straight below the cut-out, metres, `[x, y]`.
    pub offset_m: [f64; 2],
    /// Turn, degrees.
    pub turn_deg: f64,
    /// Points at floor level it covers.
    pub points: usize,
    /// Their mean height above the floor, metres.
    pub height_m: f64,
    /// `(height − thickness/2) / standard error`.
    pub score: f64,
}

/// What the search found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Search {
    /// The place of highest score among those covering at least `min_points` points.
    pub best: Option<Place>,
    /// True when some place covers fewer than `min_points` points: the part could lie there
    /// unseen.
    pub unseen_place: bool,
    /// Fraction of the landing zone's pixels seen at floor level.
    pub zone_seen: f64,
}

/// Per-frame sums over the grid (reused between parts).
#[derive(Debug, Default)]
pub struct Sums {
    /// Row prefix sums of the points and their heights (millimetres), `side × (side + 1)`
    /// each; `f32` holds both exactly enough (counts to 2²⁴, heights to 0.01 mm) at half the
    /// memory traffic.
    count: Vec<f32>,
    height: Vec<f32>,
    /// Per slide along x, the points and heights of the places of one turn and row offset.
    row_count: Vec<f32>,
    row_height: Vec<f32>,
    /// `k · g(N)` of [`LandingGrid::search`] for each count of points.
    gain: Vec<f32>,
}

impl LandingGrid {
    /// The grid for `part` with slide `slide_m` (metres).
    pub fn new(part: &Part, outline: &[[f64; 2]], slide_m: f64) -> Self {
        let relative: Vec<[f64; 2]> = outline.iter().map(|q| [q[0] - part.x_m, q[1] - part.y_m]).collect();
        let reach = relative.iter().map(|q| q[0].hypot(q[1])).fold(0.0, f64::max);
        if !(reach.is_finite() && reach > 0.0) {
            return Self::default();
        }
        let slide_cells = (slide_m / CELL_M).round() as i32;
        let half = (reach / CELL_M).ceil() as i32 + slide_cells + 1;
        let side = (2 * half + 1) as usize;
        let period = match part.shape {
            PartShape::Circle if part.outline_m.is_empty() => 0.0,
            PartShape::Rectangle if part.outline_m.is_empty() => 180.0,
            _ => 360.0,
        };
        let steps = if period == 0.0 { 1 } else { (period / TURN_STEP_DEG).round() as usize };
        // Cell (col, row) of the grid, both in −half..=half, is centred on (col, row)·CELL_M.
        let grid = Grid { origin: [-(half as f64 + 0.5) * CELL_M; 2], cell: CELL_M, cols: side, rows: side };
        let turns: Vec<(f64, Vec<Run>)> = (0..steps)
            .map(|k| {
                let turn = k as f64 * TURN_STEP_DEG;
                // A cell lies on the turned footprint when its centre turned back lies on the
                // footprint: the footprint turned forward, filled on the grid.
                let (s, c) = turn.to_radians().sin_cos();
                let turned: Vec<[f64; 2]> =
                    relative.iter().map(|q| [c * q[0] - s * q[1], s * q[0] + c * q[1]]).collect();
                let on_part = cells_at_least(&turned, &grid, 0.0);
                let mut runs = Vec::new();
                for (r, row) in on_part.chunks(side).enumerate() {
                    let mut open: Option<usize> = None;
                    for (col, &inside) in row.iter().chain([&false]).enumerate() {
                        match (inside, open) {
                            (true, None) => open = Some(col),
                            (false, Some(first)) => {
                                let at = |index: usize| index as i32 - half;
                                runs.push(Run { row: at(r), first: at(first), end: at(col) });
                                open = None;
                            }
                            _ => {}
                        }
                    }
                }
                (turn, runs)
            })
            .collect();
        let in_zone = cells_at_least(&relative, &grid, -slide_m);
        // The cells some place covers: the union of the turned footprints, dilated by the slide
        // along rows, then along columns.
        let mut covered = vec![false; side * side];
        for (_, runs) in &turns {
            for run in runs {
                let row = (run.row + half) as usize * side;
                covered[row + (run.first + half) as usize..row + (run.end + half) as usize].fill(true);
            }
        }
        let s = slide_cells as usize;
        let dilate = |cells: &[bool], at: &dyn Fn(usize, usize) -> usize| {
            let mut out = vec![false; side * side];
            for line in 0..side {
                for k in 0..side {
                    out[at(line, k)] = (k.saturating_sub(s)..(k + s + 1).min(side)).any(|j| cells[at(line, j)]);
                }
            }
            out
        };
        let covered = dilate(&dilate(&covered, &|row, col| row * side + col), &|col, row| row * side + col);
        let kept = covered.iter().zip(&in_zone).map(|(c, z)| *c || *z).collect();
        Self { side, slide_cells, turns, in_zone, kept }
    }

    /// Half the grid's side, metres (to the outer edge of the outer cells).
    pub fn half_side_m(&self) -> f64 {
        (self.side / 2) as f64 * CELL_M + 0.5 * CELL_M
    }

    /// The cell of a point `[x, y]` relative to the part's centre, if on the grid and covered by
    /// a place or in the zone.
    pub fn cell(&self, x: f64, y: f64) -> Option<u32> {
        let half = (self.side / 2) as i64;
        let (col, row) = ((x / CELL_M).round() as i64 + half, (y / CELL_M).round() as i64 + half);
        let side = self.side as i64;
        ((0..side).contains(&col) && (0..side).contains(&row))
            .then_some((row * side + col) as usize)
            .filter(|&cell| self.kept[cell])
            .map(|cell| cell as u32)
    }

    /// Searches the places, given the floor-level points as `(cell, height above the floor,
    /// camera depth)`, the cells of every landing pixel (seen or not) for the seen fraction, the
    /// part's `thickness`, the `frames` of the temporal mean and the fewest points a place needs.
    /// The noise's σ is taken at the points' mean depth (it varies by a few per cent over one
    /// landing area).
    pub fn search(
        &self,
        points: impl Iterator<Item = (u32, f64, f64)>,
        all_cells: &[u32],
        (thickness, frames, min_points): (f64, usize, usize),
        noise: &DepthNoiseModel,
        sums: &mut Sums,
    ) -> Search {
        let side = self.side;
        let stride = side + 1;
        for v in [&mut sums.count, &mut sums.height] {
            v.clear();
            v.resize(side * stride, 0.0);
        }
        let (mut zone_seen, mut total, mut depth_sum) = (0usize, 0usize, 0.0);
        for (cell, h, z) in points {
            let cell = cell as usize;
            let at = (cell / side) * stride + cell % side + 1;
            sums.count[at] += 1.0;
            sums.height[at] += (1000.0 * h) as f32;
            zone_seen += usize::from(self.in_zone[cell]);
            total += 1;
            depth_sum += z;
        }
        let zone_total = all_cells.iter().filter(|&&cell| self.in_zone[cell as usize]).count();
        let zone_seen = zone_seen as f64 / zone_total.max(1) as f64;
        let min_points = min_points.max(1);
        if total < min_points {
            return Search { best: None, unseen_place: true, zone_seen };
        }
        for v in [&mut sums.count, &mut sums.height] {
            for row in v.chunks_exact_mut(stride) {
                for i in 1..stride {
                    row[i] += row[i - 1];
                }
            }
        }
        // score = (h/N − t/2)/se(N) = (h − N·t/2) · k · g(N), g(N) = 1/(N·√((1 − c)/N + c·min(1, 81/N)))
        // from a table: a square root per place would cost more than the sums.
        let k = (frames.max(1) as f64).sqrt() / noise.sigma_m(depth_sum / total as f64, 0.0);
        sums.gain.clear();
        sums.gain.extend((0..=total).map(|n| {
            let n = n.max(1) as f64;
            (k / (n * ((1.0 - SHARED_VARIANCE) / n + SHARED_VARIANCE * (WINDOW_PIXELS / n).min(1.0)).sqrt())) as f32
        }));
        let half_thickness_mm = (500.0 * thickness) as f32;
        let half = (side / 2) as i32;
        let slides = (2 * self.slide_cells + 1) as usize;
        let mut best: Option<(f32, usize, i32, i32)> = None;
        let mut unseen_place = false;
        for (t, (_, runs)) in self.turns.iter().enumerate() {
            for dy in -self.slide_cells..=self.slide_cells {
                sums.row_count.clear();
                sums.row_count.resize(slides, 0.0);
                sums.row_height.clear();
                sums.row_height.resize(slides, 0.0);
                // All slides along x at once: each run adds a contiguous window of differences.
                for run in runs {
                    let row = (run.row + dy + half) as usize * stride;
                    let a = row + (run.first - self.slide_cells + half) as usize;
                    let b = row + (run.end - self.slide_cells + half) as usize;
                    for (acc, (hi, lo)) in
                        sums.row_count.iter_mut().zip(sums.count[b..b + slides].iter().zip(&sums.count[a..a + slides]))
                    {
                        *acc += hi - lo;
                    }
                    for (acc, (hi, lo)) in sums
                        .row_height
                        .iter_mut()
                        .zip(sums.height[b..b + slides].iter().zip(&sums.height[a..a + slides]))
                    {
                        *acc += hi - lo;
                    }
                }
                for (i, (&n, &h)) in sums.row_count.iter().zip(&sums.row_height).enumerate() {
                    if n < min_points as f32 {
                        unseen_place = true;
                        continue;
                    }
                    // h in millimetres, the gain per metre.
                    let score = 0.001 * (h - half_thickness_mm * n) * sums.gain[(n as usize).min(total)];
                    if best.is_none_or(|b| score > b.0) {
                        best = Some((score, t, i as i32 - self.slide_cells, dy));
                    }
                }
            }
        }
        let best = best.map(|(score, t, dx, dy)| {
            let runs = &self.turns[t].1;
            let n: f64 = runs.iter().map(|r| self.run_sum(&sums.count, r, dx, dy)).sum();
            let h: f64 = 0.001 * runs.iter().map(|r| self.run_sum(&sums.height, r, dx, dy)).sum::<f64>();
            Place {
                offset_m: [dx as f64 * CELL_M, dy as f64 * CELL_M],
                turn_deg: self.turns[t].0,
                points: n as usize,
                height_m: h / n,
                score: score as f64,
            }
        });
        Search { best, unseen_place, zone_seen }
    }

    /// A run's sum of a row-prefix-summed grid at slide `(dx, dy)` cells.
    fn run_sum(&self, prefix: &[f32], run: &Run, dx: i32, dy: i32) -> f64 {
        let half = (self.side / 2) as i32;
        let row = (run.row + dy + half) as usize * (self.side + 1);
        (prefix[row + (run.end + dx + half) as usize] - prefix[row + (run.first + dx + half) as usize]) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use sightline_geometry::polygon::signed_edge_distance;

    fn part(shape: PartShape) -> Part {
        Part { id: 1, x_m: 0.4, y_m: 0.3, shape, width_m: 0.12, height_m: 0.08, outline_m: Vec::new() }
    }

    /// Floor-level points on a 2.5 mm lattice over the grid: `height(x, y)` above the floor at
    /// 1.8 m from the camera, every one in view.
    fn lattice(grid: &LandingGrid, height: impl Fn(f64, f64) -> f64) -> (Vec<(u32, f64, f64)>, Vec<u32>) {
        let e = grid.half_side_m() - 0.001;
        let steps = (2.0 * e / 0.0025) as i32;
        let mut points = Vec::new();
        for j in 0..=steps {
            for i in 0..=steps {
                let (x, y) = (-e + i as f64 * 0.0025, -e + j as f64 * 0.0025);
                if let Some(cell) = grid.cell(x, y) {
                    points.push((cell, height(x, y), 1.8));
                }
            }
        }
        let cells = points.iter().map(|p| p.0).collect();
        (points, cells)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        /// Oracle: a part laid flat at a known slide and turn (heights exact, the part's
        /// thickness over its footprint and 0 elsewhere) is found there — within one cell and one
        /// turn step — scoring high, and a bare floor scores below the fallen bar everywhere.
        #[test]
        fn a_part_lying_on_the_floor_is_found_where_it_lies(
            dx in -0.03f64..0.03,
            dy in -0.03f64..0.03,
            turn in 0.0f64..360.0,
            l_shape in any::<bool>(),
        ) {
            let part = part(if l_shape { PartShape::L } else { PartShape::Rectangle });
            let outline = part.outline();
            let grid = LandingGrid::new(&part, &outline, 0.03);
            let relative: Vec<[f64; 2]> = outline.iter().map(|q| [q[0] - part.x_m, q[1] - part.y_m]).collect();
            let (s, c) = turn.to_radians().sin_cos();
            let on_part = |x: f64, y: f64| {
                let (u, v) = (x - dx, y - dy);
                signed_edge_distance(&relative, [c * u + s * v, -s * u + c * v]) >= 0.0
            };
            let (points, cells) = lattice(&grid, |x, y| if on_part(x, y) { 0.003 } else { 0.0 });
            let found = grid.search(points.into_iter(), &cells, (0.003, 15, 30), &DepthNoiseModel::KINECT_V1, &mut Sums::default());
            let best = found.best.expect("a place");
            prop_assert!((best.offset_m[0] - dx).abs() <= CELL_M && (best.offset_m[1] - dy).abs() <= CELL_M,
                "{best:?} vs {dx:.4}, {dy:.4}");
            let period = if l_shape { 360.0 } else { 180.0 };
            let off = (best.turn_deg - turn).rem_euclid(period);
            prop_assert!(off.min(period - off) <= TURN_STEP_DEG, "{best:?} vs turn {turn:.1}");
            prop_assert!(best.height_m > 0.0025 && best.score > 3.0, "{best:?}");
            prop_assert!((found.zone_seen - 1.0).abs() < 1e-12);
            let (bare, cells) = lattice(&grid, |_, _| 0.0);
            let empty = grid.search(bare.into_iter(), &cells, (0.003, 15, 30), &DepthNoiseModel::KINECT_V1, &mut Sums::default());
            prop_assert!(!empty.unseen_place && empty.best.is_some_and(|b| b.score < -3.0), "{empty:?}");
        }
    }

    /// Every cell of every place is kept (the dilation of the turned footprints by the slide),
    /// and the grid square's corners, which no place covers, are not.
    #[test]
    fn the_kept_cells_are_those_some_place_covers() {
        for shape in [PartShape::Rectangle, PartShape::Circle, PartShape::L] {
            let part = part(shape);
            let grid = LandingGrid::new(&part, &part.outline(), 0.03);
            let (side, half, s) = (grid.side as i32, grid.side as i32 / 2, grid.slide_cells);
            let mut covered = vec![false; grid.kept.len()];
            for (_, runs) in &grid.turns {
                for run in runs {
                    for dy in -s..=s {
                        for dx in -s..=s {
                            for col in run.first..run.end {
                                covered[((run.row + dy + half) * side + col + dx + half) as usize] = true;
                            }
                        }
                    }
                }
            }
            for (i, (&kept, (&covered, &zone))) in grid.kept.iter().zip(covered.iter().zip(&grid.in_zone)).enumerate() {
                assert_eq!(kept, covered || zone, "{shape:?} cell {i}");
            }
            assert!(!grid.kept[0] && grid.kept.iter().filter(|k| !**k).count() > 50, "{shape:?}");
        }
    }

    /// A place that holds too few points could hide the part, so the cut-out cannot be called
    /// `absent` however low the places in view score.
    #[test]
    fn an_unseen_place_keeps_absent_open() {
        let part = part(PartShape::Circle);
        let grid = LandingGrid::new(&part, &part.outline(), 0.03);
        // Points only on the half x < 0 of the grid.
        let (points, cells) = lattice(&grid, |_, _| 0.0);
        let half: Vec<_> = points.into_iter().filter(|p| (p.0 as usize % grid.side) < grid.side / 2 - 10).collect();
        let found =
            grid.search(half.into_iter(), &cells, (0.003, 15, 30), &DepthNoiseModel::KINECT_V1, &mut Sums::default());
        assert!(found.unseen_place);
        assert!(found.zone_seen < 0.5, "{found:?}");
        assert!(found.best.is_some_and(|b| b.score < 0.0), "{found:?}");
    }
}
