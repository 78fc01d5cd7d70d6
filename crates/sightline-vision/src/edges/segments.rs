//! Straight line segments from a Canny edge map, each with its length, score and angle, and
//! the door frame as the two strongest near-vertical segments on either side of a column
//! (seed 001 §V-A, Fig. 4: segments within 30° of vertical, the two strongest on opposite sides
//! are the door frame).
//!
//! Method: edge chaining and splitting, as EDLines (Akinlar & Topal, Pattern Recognit. Lett.
//! 2011) on a Canny map: 8-connected edge pixels are followed into chains, each chain is split
//! recursively where it departs from its chord by more than [`SegmentConfig::max_deviation`]
//! (Douglas–Peucker), each piece gets a total-least-squares line, and collinear pieces separated
//! by short gaps (a door post cut by a hinge, a poster's edge, noise) are merged. The paper uses
//! a Hough line transform; we depart from it because chaining is deterministic without a seed
//! (the probabilistic Hough transform samples), linear in the number of edge pixels, keeps the
//! sub-pixel line of the fit instead of a quantized (ρ, θ) cell, and does not join unrelated
//! collinear pixels across the image. It works on the paper's Canny map (LSD would work on
//! gradients instead).
//!
//! The score of a segment is its edge support ratio: the fraction of points sampled every pixel
//! along it that have an edge pixel within one pixel (8-neighbourhood). A piece fitted to one
//! chain scores about 1; merging across gaps lowers it. A segment's strength, which ranks the
//! door frame candidates, is `length · score`: the supported length, px.

use crate::VisionError;
use image::GrayImage;
use nalgebra::{Point2, Vector2};

/// Parameters of [`detect_segments`]; the defaults are generic pixel tolerances, not tuned to a
/// camera or a cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentConfig {
    /// Shortest segment returned, px (default 20).
    pub min_length: f64,
    /// Largest distance of a chain pixel from its piece's chord before the chain is split, px
    /// (default 1.5: a digital line's staircase stays within 0.5 px, Canny's wobble within 1).
    pub max_deviation: f64,
    /// Largest gap along the line between two segments that are merged, px (default 10).
    pub merge_gap: f64,
    /// Largest distance of a segment's endpoints from the other's line for a merge, px
    /// (default 2).
    pub merge_distance: f64,
    /// Largest angle between two merged segments, degrees, at most 90 (default 3).
    pub merge_angle_deg: f64,
}

impl Default for SegmentConfig {
    fn default() -> Self {
        Self { min_length: 20.0, max_deviation: 1.5, merge_gap: 10.0, merge_distance: 2.0, merge_angle_deg: 3.0 }
    }
}

/// A straight segment between two points in pixel coordinates (centres at integers, y down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineSegment {
    /// One end, px.
    pub start: Point2<f64>,
    /// The other end, px.
    pub end: Point2<f64>,
    /// `|end − start|`, px.
    pub length: f64,
    /// Edge support ratio in `[0, 1]` (module doc).
    pub score: f64,
    /// Direction from the image's +x axis towards +y (down), radians in `[0, π)`.
    pub angle: f64,
}

impl LineSegment {
    /// The segment through `start` and `end` scored on `edges`.
    fn scored(start: Point2<f64>, end: Point2<f64>, edges: &GrayImage) -> Self {
        let d = end - start;
        let angle = d.y.atan2(d.x).rem_euclid(std::f64::consts::PI);
        let angle = if angle >= std::f64::consts::PI { 0.0 } else { angle };
        Self { start, end, length: d.norm(), score: support_ratio(start, end, edges), angle }
    }

    /// Angle between the segment and the image's vertical axis, degrees in `[0, 90]`.
    pub fn angle_from_vertical_deg(&self) -> f64 {
        (self.angle.to_degrees() - 90.0).abs()
    }

    /// Middle of the segment, px.
    pub fn midpoint(&self) -> Point2<f64> {
        nalgebra::center(&self.start, &self.end)
    }

    /// `length · score`: the edge-supported length, px, which ranks segments.
    pub fn strength(&self) -> f64 {
        self.length * self.score
    }

    /// Unit direction from `start` to `end` (+x for a zero-length segment).
    fn direction(&self) -> Vector2<f64> {
        let d = self.end - self.start;
        if self.length > 0.0 { d / self.length } else { Vector2::x() }
    }
}

/// The door frame: the strongest near-vertical segment left and right of the split column.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DoorFrame {
    /// The left post's segment (midpoint left of the column).
    pub left: LineSegment,
    /// The right post's segment (midpoint at or right of the column).
    pub right: LineSegment,
}

/// Line segments of a binary edge map (non-zero pixels are edges), strongest first (module doc).
/// Errors: an empty map or a parameter that is not positive and finite.
pub fn detect_segments(edges: &GrayImage, config: &SegmentConfig) -> Result<Vec<LineSegment>, VisionError> {
    let (width, height) = edges.dimensions();
    if width == 0 || height == 0 {
        return Err(VisionError::EmptyImage { width, height });
    }
    for (name, value) in [
        ("min_length", config.min_length),
        ("max_deviation", config.max_deviation),
        ("merge_gap", config.merge_gap),
        ("merge_distance", config.merge_distance),
        ("merge_angle_deg", config.merge_angle_deg),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(VisionError::InvalidParameter { name, value, reason: "must be finite and >= 0" });
        }
    }
    if config.merge_angle_deg > 90.0 {
        let value = config.merge_angle_deg;
        return Err(VisionError::InvalidParameter { name: "merge_angle_deg", value, reason: "must be at most 90" });
    }
    let mut pieces = Vec::new();
    for chain in edge_chains(edges) {
        split_chain(&chain, config.max_deviation, &mut |piece| {
            if let Some((start, end)) = fit_line(piece) {
                pieces.push(LineSegment::scored(start, end, edges));
            }
        });
    }
    let mut segments = merge_collinear(pieces, config, edges);
    segments.retain(|s| s.length >= config.min_length);
    segments.sort_by(|a, b| b.strength().total_cmp(&a.strength()));
    Ok(segments)
}

/// The segments within `max_angle_deg` of the image's vertical axis (the paper: 30°).
pub fn near_vertical(segments: &[LineSegment], max_angle_deg: f64) -> impl Iterator<Item = &LineSegment> {
    segments.iter().filter(move |s| s.angle_from_vertical_deg() <= max_angle_deg)
}

/// The door frame (Fig. 4): among the segments within `max_angle_deg` of vertical, the
/// strongest ([`LineSegment::strength`]) whose midpoint lies left of `split_column` and the
/// strongest at or right of it; `split_column` is the image centre column unless the caller
/// knows better (e.g. the door's expected column). `None` when one side has no candidate.
pub fn door_frame_lines(segments: &[LineSegment], split_column: f64, max_angle_deg: f64) -> Option<DoorFrame> {
    let strongest = |left: bool| {
        near_vertical(segments, max_angle_deg)
            .filter(|s| (s.midpoint().x < split_column) == left)
            .max_by(|a, b| a.strength().total_cmp(&b.strength()))
            .copied()
    };
    Some(DoorFrame { left: strongest(true)?, right: strongest(false)? })
}

/// The 8 neighbour offsets, 4-connected ones first so chains follow straight runs.
const NEIGHBOURS: [(i64, i64); 8] = [(1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1)];

/// Chains of 8-connected edge pixels: from each unvisited edge pixel (raster order) the chain
/// is followed both ways, each step to the first unvisited neighbour.
fn edge_chains(edges: &GrayImage) -> Vec<Vec<(u32, u32)>> {
    let (w, h) = edges.dimensions();
    let raw = edges.as_raw();
    let mut visited: Vec<bool> = raw.iter().map(|&p| p == 0).collect();
    let mut chains = Vec::new();
    let follow = |visited: &mut Vec<bool>, from: (u32, u32)| {
        let mut run = Vec::new();
        let mut at = from;
        'walk: loop {
            for (dx, dy) in NEIGHBOURS {
                let (nx, ny) = (i64::from(at.0) + dx, i64::from(at.1) + dy);
                if nx < 0 || ny < 0 || nx >= i64::from(w) || ny >= i64::from(h) {
                    continue;
                }
                let i = ny as usize * w as usize + nx as usize;
                if !visited[i] {
                    visited[i] = true;
                    at = (nx as u32, ny as u32);
                    run.push(at);
                    continue 'walk;
                }
            }
            return run;
        }
    };
    for i in 0..raw.len() {
        if visited[i] {
            continue;
        }
        visited[i] = true;
        let start = ((i % w as usize) as u32, (i / w as usize) as u32);
        let forward = follow(&mut visited, start);
        let mut chain = follow(&mut visited, start);
        chain.reverse();
        chain.push(start);
        chain.extend(forward);
        chains.push(chain);
    }
    chains
}

/// Douglas–Peucker: calls `emit` with each maximal piece of `chain` whose pixels stay within
/// `tolerance` of the chord between its ends.
fn split_chain(chain: &[(u32, u32)], tolerance: f64, emit: &mut impl FnMut(&[(u32, u32)])) {
    let mut ranges = vec![(0, chain.len().saturating_sub(1))];
    while let Some((first, last)) = ranges.pop() {
        let p = |i: usize| Point2::new(f64::from(chain[i].0), f64::from(chain[i].1));
        let (a, b) = (p(first), p(last));
        let worst = (first + 1..last).map(|i| (i, distance_to_line(&p(i), &a, &b))).max_by(|x, y| x.1.total_cmp(&y.1));
        match worst {
            Some((i, d)) if d > tolerance => {
                ranges.push((i, last));
                ranges.push((first, i));
            }
            _ => emit(&chain[first..=last]),
        }
    }
}

/// Distance from `p` to the line through `a` and `b` (to `a` when they coincide).
fn distance_to_line(p: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>) -> f64 {
    let d = b - a;
    let length = d.norm();
    if length == 0.0 { (p - a).norm() } else { (d.x * (p.y - a.y) - d.y * (p.x - a.x)).abs() / length }
}

/// Total-least-squares line through the pixels, returned as the projections of the first and
/// last pixel onto it; `None` for fewer than 2 pixels.
fn fit_line(pixels: &[(u32, u32)]) -> Option<(Point2<f64>, Point2<f64>)> {
    if pixels.len() < 2 {
        return None;
    }
    let n = pixels.len() as f64;
    let points = pixels.iter().map(|&(x, y)| Point2::new(f64::from(x), f64::from(y)));
    let centroid = Point2::from(points.clone().map(|p| p.coords).sum::<Vector2<f64>>() / n);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let d = p - centroid;
        (sxx, sxy, syy) = (sxx + d.x * d.x, sxy + d.x * d.y, syy + d.y * d.y);
    }
    // Principal axis of the 2×2 scatter matrix.
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let direction = Vector2::new(theta.cos(), theta.sin());
    let project = |&(x, y): &(u32, u32)| {
        centroid + direction * (Point2::new(f64::from(x), f64::from(y)) - centroid).dot(&direction)
    };
    Some((project(pixels.first()?), project(pixels.last()?)))
}

/// Fraction of the points sampled every pixel along the segment with an edge pixel in their
/// 8-neighbourhood.
fn support_ratio(start: Point2<f64>, end: Point2<f64>, edges: &GrayImage) -> f64 {
    let (w, h) = (i64::from(edges.width()), i64::from(edges.height()));
    let samples = (end - start).norm().ceil().max(1.0) as usize;
    let supported = (0..=samples)
        .filter(|&k| {
            let p = start + (end - start) * (k as f64 / samples as f64);
            let (cx, cy) = (p.x.round() as i64, p.y.round() as i64);
            (cy - 1..=cy + 1).any(|y| {
                (cx - 1..=cx + 1)
                    .any(|x| x >= 0 && y >= 0 && x < w && y < h && edges.as_raw()[(y * w + x) as usize] != 0)
            })
        })
        .count();
    supported as f64 / (samples + 1) as f64
}

/// Merges collinear segments across short gaps, longest first: a shorter segment within
/// [`SegmentConfig::merge_angle_deg`] of a longer one, with both ends within
/// [`SegmentConfig::merge_distance`] of its line and at most [`SegmentConfig::merge_gap`] beyond
/// its ends, extends the longer one along its own line. Repeats until nothing merges. The
/// candidates of a segment are looked up in a grid of [`MERGE_CELL`] cells over the segments'
/// bounding boxes, so a pass costs about the number of segments times their neighbours, not `n²`.
fn merge_collinear(mut segments: Vec<LineSegment>, config: &SegmentConfig, edges: &GrayImage) -> Vec<LineSegment> {
    let max_angle = config.merge_angle_deg.to_radians();
    let reach = config.merge_gap + config.merge_distance;
    let columns = (f64::from(edges.width()) / MERGE_CELL).ceil() as usize + 1;
    let rows = (f64::from(edges.height()) / MERGE_CELL).ceil() as usize + 1;
    // Cells covered by a box grown by `margin`, clamped to the grid.
    let cells = move |s: &LineSegment, margin: f64| {
        let cell = |v: f64, n: usize| ((v / MERGE_CELL).floor().max(0.0) as usize).min(n - 1);
        let (x0, x1) = (cell(s.start.x.min(s.end.x) - margin, columns), cell(s.start.x.max(s.end.x) + margin, columns));
        let (y0, y1) = (cell(s.start.y.min(s.end.y) - margin, rows), cell(s.start.y.max(s.end.y) + margin, rows));
        (y0..=y1).flat_map(move |y| (x0..=x1).map(move |x| y * columns + x))
    };
    let mut grid: Vec<Vec<usize>> = vec![Vec::new(); columns * rows];
    let mut candidates = Vec::new();
    loop {
        segments.sort_by(|a, b| b.length.total_cmp(&a.length));
        grid.iter_mut().for_each(Vec::clear);
        for (k, s) in segments.iter().enumerate() {
            for c in cells(s, 0.0) {
                grid[c].push(k);
            }
        }
        let mut absorbed = vec![false; segments.len()];
        let mut merged_any = false;
        for i in 0..segments.len() {
            if absorbed[i] {
                continue;
            }
            let mut base = segments[i];
            candidates.clear();
            candidates
                .extend(cells(&base, reach).flat_map(|c| grid[c].iter().copied()).filter(|&j| j > i && !absorbed[j]));
            candidates.sort_unstable();
            candidates.dedup();
            let mut grown = false;
            for &j in &candidates {
                let other = segments[j];
                let angle = (base.angle - other.angle).abs();
                if angle.min(std::f64::consts::PI - angle) > max_angle {
                    continue;
                }
                let u = base.direction();
                let normal = Vector2::new(-u.y, u.x);
                let along = |p: &Point2<f64>| (p - base.start).dot(&u);
                let across = |p: &Point2<f64>| (p - base.start).dot(&normal).abs();
                if across(&other.start) > config.merge_distance || across(&other.end) > config.merge_distance {
                    continue;
                }
                let (lo, hi) = {
                    let (s, e) = (along(&other.start), along(&other.end));
                    (s.min(e), s.max(e))
                };
                if lo > base.length + config.merge_gap || hi < -config.merge_gap {
                    continue;
                }
                let (t0, t1) = (lo.min(0.0), hi.max(base.length));
                let start = base.start + u * t0;
                base = LineSegment { start, end: start + u * (t1 - t0), length: t1 - t0, ..base };
                absorbed[j] = true;
                grown = true;
            }
            if grown {
                segments[i] = LineSegment::scored(base.start, base.end, edges);
                merged_any = true;
            }
        }
        let mut index = 0;
        segments.retain(|_| {
            index += 1;
            !absorbed[index - 1]
        });
        if !merged_any {
            return segments;
        }
    }
}

/// Side of a cell of the merge grid, px: a few merge gaps, so most candidates of a segment lie
/// in the cells its own box covers.
const MERGE_CELL: f64 = 32.0;
