//! Contours of a binary mask and the shape features the door labeller needs (seed 001 §V-A:
//! the contours of the segments on the door, their area `A_S`, bounding rectangle area `A_R`,
//! circumscribed circle area `A_C` and diameter; the shape term is `max(A_S/A_R, A_S/A_C)`).
//!
//! [`find_contours`] is Suzuki and Abe's border following (CVGIP 30, 1985, Algorithm 1), the
//! algorithm of OpenCV's `findContours` (`RETR_TREE`, `CHAIN_APPROX_NONE`): 8-connected
//! foreground, every outer border and hole border as the list of its pixels, with the border
//! that encloses it. The mask is read as if surrounded by background.
//!
//! [`ShapeFeatures`] follow OpenCV's definitions on the contour's pixel centres, so a
//! one-pixel-wide line has zero area:
//! * `A_S`: the polygon area of the contour (shoelace, `contourArea`);
//! * `A_R`: the **minimum-area** rectangle around it (rotating the convex hull's edges,
//!   `minAreaRect`), not the axis-aligned one, so a part's shape does not depend on how it is
//!   turned in the image (a tilted lock cover is still a perfect rectangle);
//! * `A_C` and the diameter: the minimum enclosing circle (Welzl's algorithm on the hull,
//!   `minEnclosingCircle`); the paper's text names a circumscribed ellipse for `A_C` but sizes
//!   parts by the circumscribed circle's diameter, and the rectangle already covers elongated
//!   shapes, so one circle serves both terms;
//! * the centroid: the polygon's area centroid (first moments, `moments`), or the mean of the
//!   contour's pixels when its area is zero.

use crate::VisionError;
use image::GrayImage;
use nalgebra::{Point2, Vector2};

/// Whether a border separates a component from the background around it or from a hole in it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BorderKind {
    /// Outer border of a foreground component.
    Outer,
    /// Border of a hole in a component.
    Hole,
}

/// One border of [`find_contours`].
#[derive(Debug, Clone, PartialEq)]
pub struct Contour {
    /// The border's pixels in following order (x, y), each step to an 8-neighbour; a lone
    /// pixel is a contour of one point.
    pub points: Vec<Point2<u32>>,
    /// Outer or hole border.
    pub kind: BorderKind,
    /// Index (in the returned list) of the border that encloses this one: a hole's component,
    /// an inner component's hole; `None` for outer borders in the background.
    pub parent: Option<usize>,
}

/// Neighbour offsets (dx, dy) counter-clockwise on screen (y down), starting east.
const DIRECTIONS: [(i64, i64); 8] = [(1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1)];

/// Every border of the mask's non-zero pixels (module doc), in the order the raster scan meets
/// them. Errors: an empty mask.
pub fn find_contours(mask: &GrayImage) -> Result<Vec<Contour>, VisionError> {
    let (width, height) = mask.dimensions();
    if width == 0 || height == 0 {
        return Err(VisionError::EmptyImage { width, height });
    }
    // Labels on the mask framed by one background pixel: 0 background, 1 unvisited foreground,
    // ±(n + 2) visited by border n (negative where the pixel's east neighbour is background).
    let (w, h) = (i64::from(width) + 2, i64::from(height) + 2);
    let mut label = vec![0i64; (w * h) as usize];
    for (y, row) in mask.as_raw().chunks_exact(width as usize).enumerate() {
        for (x, &p) in row.iter().enumerate() {
            label[(y as i64 + 1) as usize * w as usize + x + 1] = i64::from(p != 0);
        }
    }
    let index = |x: i64, y: i64| (y * w + x) as usize;
    let direction_to = |from: (i64, i64), to: (i64, i64)| {
        DIRECTIONS.iter().position(|&d| d == (to.0 - from.0, to.1 - from.1)).unwrap_or(0)
    };
    let mut contours: Vec<Contour> = Vec::new();
    for y in 1..h - 1 {
        // The last border met on this row; 1 stands for the frame (a hole border of the
        // background).
        let mut last_border: i64 = 1;
        for x in 1..w - 1 {
            let here = label[index(x, y)];
            let (kind, from) = if here == 1 && label[index(x - 1, y)] == 0 {
                (BorderKind::Outer, (x - 1, y))
            } else if here >= 1 && label[index(x + 1, y)] == 0 {
                if here > 1 {
                    last_border = here;
                }
                (BorderKind::Hole, (x + 1, y))
            } else {
                if here != 1 && here != 0 {
                    last_border = here.abs();
                }
                continue;
            };
            let border = contours.len() as i64 + 2;
            let enclosing = (last_border > 1).then(|| (last_border - 2) as usize);
            let enclosing_kind = enclosing.map_or(BorderKind::Hole, |e| contours[e].kind);
            let parent = if kind == enclosing_kind { enclosing.and_then(|e| contours[e].parent) } else { enclosing };
            let points = follow_border(&mut label, (x, y), from, border, &index, &direction_to);
            contours.push(Contour { points, kind, parent });
            let here = label[index(x, y)];
            if here != 1 {
                last_border = here.abs();
            }
        }
    }
    Ok(contours)
}

/// Steps 3.1–3.5 of Suzuki–Abe: follows the border through `start` (entered from the
/// background pixel `from`), labelling its pixels with `border`; returns its pixels in mask
/// coordinates.
fn follow_border(
    label: &mut [i64],
    start: (i64, i64),
    from: (i64, i64),
    border: i64,
    index: &impl Fn(i64, i64) -> usize,
    direction_to: &impl Fn((i64, i64), (i64, i64)) -> usize,
) -> Vec<Point2<u32>> {
    let at = |p: (i64, i64), d: usize| (p.0 + DIRECTIONS[d].0, p.1 + DIRECTIONS[d].1);
    let to_mask = |p: (i64, i64)| Point2::new((p.0 - 1) as u32, (p.1 - 1) as u32);
    // 3.1: clockwise from `from`, the first foreground neighbour.
    let first_direction = direction_to(start, from);
    let Some(first) = (0..8).map(|k| at(start, (first_direction + 8 - k) % 8)).find(|&p| label[index(p.0, p.1)] != 0)
    else {
        label[index(start.0, start.1)] = -border;
        return vec![to_mask(start)];
    };
    let mut points = Vec::new();
    let (mut previous, mut current) = (first, start);
    loop {
        // 3.3: counter-clockwise from the one after `previous`, the first foreground neighbour.
        let back = direction_to(current, previous);
        let mut east_was_background = false;
        let mut next = previous;
        for k in 1..=8 {
            let d = (back + k) % 8;
            let p = at(current, d);
            if label[index(p.0, p.1)] != 0 {
                next = p;
                break;
            }
            if d == 0 {
                east_was_background = true;
            }
        }
        // 3.4: label the pixel.
        let i = index(current.0, current.1);
        if east_was_background {
            label[i] = -border;
        } else if label[i] == 1 {
            label[i] = border;
        }
        points.push(to_mask(current));
        // 3.5: back at the start, about to repeat the first step.
        if next == start && current == first {
            return points;
        }
        (previous, current) = (current, next);
    }
}

/// Shape features of one contour (module doc); areas in px², lengths in px.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeFeatures {
    /// `A_S`: polygon area of the contour.
    pub area: f64,
    /// `A_R`: area of the minimum-area enclosing rectangle.
    pub rectangle_area: f64,
    /// `A_C`: area of the minimum enclosing circle.
    pub circle_area: f64,
    /// Diameter of the minimum enclosing circle.
    pub circle_diameter: f64,
    /// Area centroid (mean of the pixels for a zero-area contour), px.
    pub centroid: Point2<f64>,
}

impl ShapeFeatures {
    /// `A_S / A_R`, 0 when the rectangle has no area (1 for a rectangle).
    pub fn rectangularity(&self) -> f64 {
        if self.rectangle_area > 0.0 { self.area / self.rectangle_area } else { 0.0 }
    }

    /// `A_S / A_C`, 0 when the circle has no area (about 1 for a disc).
    pub fn circularity(&self) -> f64 {
        if self.circle_area > 0.0 { self.area / self.circle_area } else { 0.0 }
    }
}

/// The shape features of a contour's points; `None` for no points.
pub fn shape_features(points: &[Point2<u32>]) -> Option<ShapeFeatures> {
    let points: Vec<Point2<f64>> = points.iter().map(|p| p.cast::<f64>()).collect();
    let origin = *points.first()?;
    // Shoelace sums relative to the first point (keeps the products small).
    let (mut twice_area, mut moment) = (0.0, Vector2::zeros());
    for (a, b) in points.iter().zip(points.iter().cycle().skip(1)) {
        let (a, b) = (a - origin, b - origin);
        let cross = a.x * b.y - b.x * a.y;
        twice_area += cross;
        moment += (a + b) * cross;
    }
    let area = 0.5 * twice_area.abs();
    let centroid = if area > 0.0 {
        origin + moment / (3.0 * twice_area)
    } else {
        Point2::from(points.iter().map(|p| p.coords).sum::<Vector2<f64>>() / points.len() as f64)
    };
    let hull = convex_hull(points);
    let (_, radius) = min_enclosing_circle(&hull);
    Some(ShapeFeatures {
        area,
        rectangle_area: min_area_rectangle(&hull),
        circle_area: std::f64::consts::PI * radius * radius,
        circle_diameter: 2.0 * radius,
        centroid,
    })
}

/// Convex hull, counter-clockwise in x-right/y-up terms, without repeated or collinear points
/// (Andrew's monotone chain).
fn convex_hull(mut points: Vec<Point2<f64>>) -> Vec<Point2<f64>> {
    points.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    points.dedup();
    if points.len() < 3 {
        return points;
    }
    let cross = |o: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>| (a - o).perp(&(b - o));
    let mut hull: Vec<Point2<f64>> = Vec::with_capacity(points.len() + 1);
    // The lower chain left to right, then the upper chain right to left.
    let mut add_chain = |chain: &mut dyn Iterator<Item = &Point2<f64>>| {
        let floor = hull.len();
        for p in chain {
            while hull.len() >= floor + 2 && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(*p);
        }
        hull.pop();
    };
    add_chain(&mut points.iter());
    add_chain(&mut points.iter().rev());
    hull
}

/// Area of the smallest rectangle around a convex polygon: one of its sides lies on a hull edge
/// (Freeman & Shapira 1975), so every edge direction is tried.
fn min_area_rectangle(hull: &[Point2<f64>]) -> f64 {
    if hull.len() < 3 {
        return 0.0;
    }
    let mut best = f64::INFINITY;
    for (a, b) in hull.iter().zip(hull.iter().cycle().skip(1)) {
        let u = (b - a).normalize();
        let v = Vector2::new(-u.y, u.x);
        let (mut u_range, mut v_range) = ((f64::INFINITY, f64::NEG_INFINITY), (f64::INFINITY, f64::NEG_INFINITY));
        for p in hull {
            let (s, t) = ((p - a).dot(&u), (p - a).dot(&v));
            u_range = (u_range.0.min(s), u_range.1.max(s));
            v_range = (v_range.0.min(t), v_range.1.max(t));
        }
        best = best.min((u_range.1 - u_range.0) * (v_range.1 - v_range.0));
    }
    best
}

/// Smallest circle containing the points (Welzl's algorithm, iterative form; the points are
/// visited in a fixed pseudo-random order so the expected time is linear and the result
/// reproducible). Centre and radius; radius 0 for no points.
fn min_enclosing_circle(points: &[Point2<f64>]) -> (Point2<f64>, f64) {
    let mut order: Vec<Point2<f64>> = points.to_vec();
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    for i in (1..order.len()).rev() {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        order.swap(i, (state % (i as u64 + 1)) as usize);
    }
    let Some(&first) = order.first() else { return (Point2::origin(), 0.0) };
    // A small slack so points on the circle count as inside despite rounding.
    let inside = |c: &(Point2<f64>, f64), p: &Point2<f64>| (p - c.0).norm() <= c.1 * (1.0 + 1e-12) + 1e-9;
    let mut circle = (first, 0.0);
    for i in 1..order.len() {
        if inside(&circle, &order[i]) {
            continue;
        }
        circle = (order[i], 0.0);
        for j in 0..i {
            if inside(&circle, &order[j]) {
                continue;
            }
            circle = (nalgebra::center(&order[i], &order[j]), (order[i] - order[j]).norm() / 2.0);
            for k in 0..j {
                if !inside(&circle, &order[k]) {
                    circle = circumcircle(&order[i], &order[j], &order[k]);
                }
            }
        }
    }
    circle
}

/// Circle through three points; for collinear points, the circle on the farthest pair.
fn circumcircle(a: &Point2<f64>, b: &Point2<f64>, c: &Point2<f64>) -> (Point2<f64>, f64) {
    let (ab, ac) = (b - a, c - a);
    let d = 2.0 * ab.perp(&ac);
    if d.abs() < 1e-12 {
        let pairs = [(a, b), (a, c), (b, c)];
        let (p, q) =
            pairs.iter().max_by(|x, y| (x.0 - x.1).norm().total_cmp(&(y.0 - y.1).norm())).copied().unwrap_or((a, b));
        return (nalgebra::center(p, q), (p - q).norm() / 2.0);
    }
    let (ab2, ac2) = (ab.norm_squared(), ac.norm_squared());
    let centre = a + Vector2::new(ac.y * ab2 - ab.y * ac2, ab.x * ac2 - ac.x * ab2) / d;
    (centre, (a - centre).norm())
}
