//! A polygon on a regular grid in time linear in its vertices plus the grid's cells: which cell
//! centres lie at least a margin inside it (a negative margin: at most that far outside), i.e.
//! sightline-geometry's `signed_edge_distance(polygon, centre) >= margin` for every cell at once.
//!
//! The inside comes from a scanline fill: an edge table gives each row's crossings of its centre
//! line (the even–odd rule of `inside_even_odd`, with its half-open vertex rule and its crossing
//! formula, so the two agree bit for bit), and a walk along the sorted crossings fills the row.
//! The margin then changes only the cells within `|margin|` of some edge, found run by run of
//! consecutive edges within one cell (each edge alone when longer) from the rows their slab of
//! width `2·|margin|` crosses. Cost: `O(n + cells + crossings·log)` plus,
//! per edge, the cells of its margin band, where the walk of every edge for every cell
//! (`signed_edge_distance` per cell) cost `O(n · cells)`: a 200 000-vertex contour took over
//! 240 s to map into the depth image (issue #23).

use sightline_geometry::polygon::signed_edge_distance;

/// A regular grid of square cells; cell `(i, j)` (column, row) has its centre at
/// `origin + (i + ½, j + ½) · cell`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Grid {
    pub(super) origin: [f64; 2],
    pub(super) cell: f64,
    pub(super) cols: usize,
    pub(super) rows: usize,
}

impl Grid {
    /// The grid of `cell`-sized cells from `lo` that reaches `hi` (one cell beyond the box's
    /// extent, so every point of the box has a cell).
    pub(super) fn covering(lo: [f64; 2], hi: [f64; 2], cell: f64) -> Self {
        let count = |k: usize| ((hi[k] - lo[k]) / cell).ceil().max(0.0) as usize + 1;
        Self { origin: lo, cell, cols: count(0), rows: count(1) }
    }

    /// The centre of cell `(i, j)`.
    pub(super) fn centre(&self, i: usize, j: usize) -> [f64; 2] {
        [self.origin[0] + (i as f64 + 0.5) * self.cell, self.origin[1] + (j as f64 + 0.5) * self.cell]
    }

    /// The cell holding `(x, y)`, if on the grid.
    pub(super) fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let (i, j) = ((x - self.origin[0]) / self.cell, (y - self.origin[1]) / self.cell);
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.cols && (j as usize) < self.rows)
            .then_some((i as usize, j as usize))
    }

    /// Row index range `[first, end)` of the cell centres with `lo ≤ y ≤ hi`, widened by one row
    /// each way against rounding (the caller tests exactly).
    fn rows_between(&self, lo: f64, hi: f64) -> std::ops::Range<usize> {
        self.span(lo - self.origin[1], hi - self.origin[1], self.rows)
    }

    fn cols_between(&self, lo: f64, hi: f64) -> std::ops::Range<usize> {
        self.span(lo - self.origin[0], hi - self.origin[0], self.cols)
    }

    fn span(&self, lo: f64, hi: f64, count: usize) -> std::ops::Range<usize> {
        let first = (lo / self.cell - 0.5).floor() - 1.0;
        let last = (hi / self.cell - 0.5).ceil() + 1.0;
        if !(first.is_finite() && last.is_finite()) || last < 0.0 || first >= count as f64 {
            return 0..0;
        }
        (first.max(0.0) as usize)..((last + 1.0).min(count as f64) as usize)
    }
}

/// Row-major flags, one per cell of `grid`: true where `signed_edge_distance(polygon, centre) >=
/// margin` (see the module doc). An empty polygon has no cell inside.
pub(super) fn cells_at_least(polygon: &[[f64; 2]], grid: &Grid, margin: f64) -> Vec<bool> {
    let mut cells = inside_cells(polygon, grid);
    if polygon.is_empty() {
        return cells;
    }
    // margin > 0: inside cells nearer an edge than the margin drop out; margin ≤ 0: outside
    // cells no farther than −margin from an edge come in (on an edge counts as distance 0).
    let band = Band { reach: margin.abs(), candidate: margin > 0.0 };
    // Runs of consecutive edges whose box stays within one cell: a fine contour's edges share
    // their band's cells, which are then visited once per run instead of once per edge.
    let n = polygon.len();
    let edge_box = |k: usize| bounding_box(&[polygon[k], polygon[(k + 1) % n]]);
    let mut start = 0;
    while start < n {
        let (mut lo, mut hi) = edge_box(start);
        let mut end = start + 1;
        while end < n {
            let (elo, ehi) = edge_box(end);
            let (ulo, uhi) = ([lo[0].min(elo[0]), lo[1].min(elo[1])], [hi[0].max(ehi[0]), hi[1].max(ehi[1])]);
            if (uhi[0] - ulo[0]).max(uhi[1] - ulo[1]) > grid.cell {
                break;
            }
            (lo, hi) = (ulo, uhi);
            end += 1;
        }
        band.mark(polygon, start..end, (lo, hi), grid, &mut cells);
        start = end;
    }
    cells
}

/// The cells within `reach` of some edge that may change: inside ones (`candidate` true, a
/// positive margin) or outside ones.
struct Band {
    reach: f64,
    candidate: bool,
}

impl Band {
    /// True when a candidate cell at `distance` from an edge changes.
    fn flips(&self, distance: f64) -> bool {
        if self.candidate { distance < self.reach } else { distance <= self.reach }
    }

    /// Changes the candidate cells near the edges `edges` (edge `k` runs from vertex `k` to the
    /// next), whose box is `(lo, hi)`.
    fn mark(
        &self,
        polygon: &[[f64; 2]],
        edges: std::ops::Range<usize>,
        (lo, hi): ([f64; 2], [f64; 2]),
        grid: &Grid,
        cells: &mut [bool],
    ) {
        let reach = self.reach;
        let edge = |k: usize| (polygon[k], polygon[(k + 1) % polygon.len()]);
        for j in grid.rows_between(lo[1] - reach, hi[1] + reach) {
            let y = grid.centre(0, j)[1];
            // The x extent of the edges' parts within the row's slab |y' − y| ≤ reach.
            let (mut x_lo, mut x_hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for (a, b) in edges.clone().map(edge) {
                let (mut t0, mut t1) = (0.0f64, 1.0f64);
                let dy = b[1] - a[1];
                if dy != 0.0 {
                    let (s0, s1) = ((y - reach - a[1]) / dy, (y + reach - a[1]) / dy);
                    t0 = t0.max(s0.min(s1));
                    t1 = t1.min(s0.max(s1));
                } else if (a[1] - y).abs() > reach {
                    continue;
                }
                if t0 <= t1 {
                    let (x0, x1) = (a[0] + t0 * (b[0] - a[0]), a[0] + t1 * (b[0] - a[0]));
                    x_lo = x_lo.min(x0.min(x1));
                    x_hi = x_hi.max(x0.max(x1));
                }
            }
            if x_lo > x_hi {
                continue;
            }
            for i in grid.cols_between(x_lo - reach, x_hi + reach) {
                let index = j * grid.cols + i;
                if cells[index] != self.candidate {
                    continue;
                }
                let p = grid.centre(i, j);
                // No edge is nearer than the run's box (less a rounding allowance).
                let to_box = (lo[0] - p[0]).max(p[0] - hi[0]).max(0.0).hypot((lo[1] - p[1]).max(p[1] - hi[1]).max(0.0));
                if !self.flips(to_box * (1.0 - 1e-9)) {
                    continue;
                }
                if edges.clone().map(edge).any(|(a, b)| self.flips(segment_distance(p, a, b))) {
                    cells[index] = !self.candidate;
                }
            }
        }
    }
}

/// The even–odd inside of every cell centre by a scanline fill.
fn inside_cells(polygon: &[[f64; 2]], grid: &Grid) -> Vec<bool> {
    let mut cells = vec![false; grid.cols * grid.rows];
    // Edge table: (row, x) of each crossing of a row's centre line, by the rule of
    // `inside_even_odd`: the edge spans the line half-open, crossing at its formula's x.
    let mut crossings: Vec<(usize, f64)> = Vec::new();
    for (k, &a) in polygon.iter().enumerate() {
        let b = polygon[(k + 1) % polygon.len()];
        for j in grid.rows_between(a[1].min(b[1]), a[1].max(b[1])) {
            let y = grid.centre(0, j)[1];
            if (a[1] > y) != (b[1] > y) {
                crossings.push((j, a[0] + (y - a[1]) / (b[1] - a[1]) * (b[0] - a[0])));
            }
        }
    }
    crossings.sort_unstable_by(|p, q| p.0.cmp(&q.0).then(p.1.total_cmp(&q.1)));
    for row in crossings.chunk_by(|p, q| p.0 == q.0) {
        let j = row[0].0;
        // A centre is inside when an odd number of crossings lie strictly right of it.
        let mut passed = 0;
        for i in 0..grid.cols {
            let x = grid.centre(i, j)[0];
            while passed < row.len() && row[passed].1 <= x {
                passed += 1;
            }
            cells[j * grid.cols + i] = (row.len() - passed) % 2 == 1;
        }
    }
    cells
}

/// Distance from `p` to the segment `a`–`b` (the formula of `signed_edge_distance`).
fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len_sq = dx * dx + dy * dy;
    let t = if len_sq > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len_sq).clamp(0.0, 1.0) } else { 0.0 };
    let (ex, ey) = (a[0] + t * dx - p[0], a[1] + t * dy - p[1]);
    (ex * ex + ey * ey).sqrt()
}

/// Centre and radius of the largest circle inside a polygon (its pole of inaccessibility):
/// the inside cell farthest from every outside cell on a grid of `POLE_CELLS` cells along the
/// longer side of the bounding box, then the best of a 5 × 5 lattice over that cell by the exact
/// distance to the edges. The radius is that exact distance; the centre is within about one
/// cell (1/64 of the part's size) of the true pole. `None` for fewer than 3 vertices or no
/// inside cell.
pub(super) fn pole_of_inaccessibility(polygon: &[[f64; 2]]) -> Option<([f64; 2], f64)> {
    const POLE_CELLS: f64 = 64.0;
    if polygon.len() < 3 {
        return None;
    }
    let (lo, hi) = bounding_box(polygon);
    let cell = (hi[0] - lo[0]).max(hi[1] - lo[1]) / POLE_CELLS;
    if !(cell.is_finite() && cell > 0.0) {
        return None;
    }
    // One outside cell of border all round.
    let grid = Grid::covering([lo[0] - cell, lo[1] - cell], [hi[0] + cell, hi[1] + cell], cell);
    let inside = cells_at_least(polygon, &grid, 0.0);
    let index = |i: usize, j: usize| j * grid.cols + i;
    // The outside cells next to an inside one bound the distance of every inside cell.
    // Every cell of the grid counts, its first row and column too: the outline's cells may reach
    // the one-cell border on any side.
    let is_inside = |i: usize, j: usize| i < grid.cols && j < grid.rows && inside[index(i, j)];
    let mut border = Vec::new();
    for j in 0..grid.rows {
        for i in 0..grid.cols {
            let near_inside = (i > 0 && is_inside(i - 1, j))
                || is_inside(i + 1, j)
                || (j > 0 && is_inside(i, j - 1))
                || is_inside(i, j + 1);
            if !inside[index(i, j)] && near_inside {
                border.push((i as f64, j as f64));
            }
        }
    }
    let mut best: Option<((usize, usize), f64)> = None;
    for j in 0..grid.rows {
        for i in 0..grid.cols {
            if !inside[index(i, j)] {
                continue;
            }
            let d = border
                .iter()
                .map(|&(bi, bj)| (bi - i as f64).powi(2) + (bj - j as f64).powi(2))
                .fold(f64::INFINITY, f64::min);
            if best.is_none_or(|(_, b)| d > b) {
                best = Some(((i, j), d));
            }
        }
    }
    let ((i, j), _) = best?;
    let centre = grid.centre(i, j);
    (-2..=2)
        .flat_map(|dj| {
            (-2..=2).map(move |di| [centre[0] + di as f64 * 0.25 * cell, centre[1] + dj as f64 * 0.25 * cell])
        })
        .map(|p| (p, signed_edge_distance(polygon, p)))
        .filter(|(_, d)| *d > 0.0)
        .max_by(|a, b| a.1.total_cmp(&b.1))
}

/// `([x_min, y_min], [x_max, y_max])` of a point list (infinite for an empty one).
pub(super) fn bounding_box(points: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in points {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A star-shaped polygon with `radii` at equal angles around `(0.3, −0.2)`.
    fn star(radii: &[f64], turn: f64) -> Vec<[f64; 2]> {
        let n = radii.len() as f64;
        radii
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let a = turn + k as f64 / n * std::f64::consts::TAU;
                [0.3 + r * a.cos(), -0.2 + r * a.sin()]
            })
            .collect()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Oracle: sightline-geometry's `signed_edge_distance` at every cell centre.
        #[test]
        fn cells_agree_with_the_signed_distance_at_every_centre(
            radii in prop::collection::vec(0.01f64..0.1, 3..24),
            turn in 0.0f64..6.3,
            margin in -0.03f64..0.03,
            cell in 0.002f64..0.01,
            shift in 0.0f64..1.0,
        ) {
            let polygon = star(&radii, turn);
            let grid = Grid::covering([0.15 - shift * cell, -0.35], [0.45, -0.05], cell);
            let cells = cells_at_least(&polygon, &grid, margin);
            for j in 0..grid.rows {
                for i in 0..grid.cols {
                    let d = signed_edge_distance(&polygon, grid.centre(i, j));
                    prop_assert_eq!(cells[j * grid.cols + i], d >= margin, "cell ({}, {}): d = {}", i, j, d);
                }
            }
        }

        /// Oracle: the regular n-gon's pole is its centre, its radius the apothem.
        #[test]
        fn the_pole_of_a_regular_polygon_is_its_centre(n in 3usize..40, r in 0.01f64..1.0, turn in 0.0f64..6.3) {
            let polygon = star(&vec![r; n], turn);
            let (centre, radius) = pole_of_inaccessibility(&polygon).unwrap();
            let apothem = r * (std::f64::consts::PI / n as f64).cos();
            let cell = 2.0 * r / 64.0;
            prop_assert!(radius <= apothem + 1e-12 && radius >= apothem - 2.0 * cell, "{radius} vs {apothem}");
            prop_assert!((centre[0] - 0.3).hypot(centre[1] + 0.2) <= 2.0 * cell, "{centre:?}");
        }
    }

    /// Cells exactly on an edge count as distance 0 (inside for a margin ≤ 0), as
    /// `signed_edge_distance` has them.
    #[test]
    fn centres_on_an_edge_are_at_distance_zero() {
        // Cell centres on whole numbers, exactly.
        let square = [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]];
        let grid = Grid { origin: [-0.5, -0.5], cell: 1.0, cols: 6, rows: 6 };
        let cells = cells_at_least(&square, &grid, 0.0);
        for j in 0..6 {
            for i in 0..6 {
                assert_eq!(cells[j * 6 + i], i <= 4 && j <= 4, "({i}, {j})");
            }
        }
    }
}
