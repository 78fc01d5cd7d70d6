//! The DXF reader of [`Layout`] (the rules are in the parent module's doc): closed polylines,
//! circles and chained lines and arcs become part contours.

use super::{Layout, Part, PartShape, bad};
use crate::TaskError;
use sightline_geometry::polygon::inside_even_odd;
use std::path::Path;

impl Layout {
    /// Reads a DXF nesting drawing (see the module doc for the rules).
    pub fn from_dxf_file(path: &Path) -> Result<Self, TaskError> {
        let name = path.display().to_string();
        let drawing = dxf::Drawing::load_file(path).map_err(|e| bad(&name, format!("cannot read DXF: {e}")))?;
        Self::from_dxf_drawing(&drawing, &name)
    }

    /// Extracts parts from a loaded DXF drawing.
    pub fn from_dxf_drawing(drawing: &dxf::Drawing, source: &str) -> Result<Self, TaskError> {
        use dxf::entities::EntityType;
        use dxf::enums::Units;
        let unit_m = match drawing.header.default_drawing_units {
            Units::Meters => 1.0,
            Units::Centimeters => 0.01,
            Units::Inches => 0.0254,
            Units::Feet => 0.3048,
            _ => 0.001,
        };
        let mut contours: Vec<Contour> = Vec::new();
        let mut segments: Vec<Segment> = Vec::new();
        let mut notes = Vec::new();
        let (mut bulges, mut ignored) = (0usize, 0usize);
        for (index, entity) in drawing.entities().enumerate() {
            let what = |kind: &str| format!("entity #{} ({kind}, handle {:X})", index + 1, entity.common.handle.0);
            match &entity.specific {
                EntityType::LwPolyline(poly) => {
                    if !poly.is_closed() {
                        return Err(bad(
                            source,
                            format!("{} is an open polyline; parts must be closed contours", what("LWPOLYLINE")),
                        ));
                    }
                    bulges += poly.vertices.iter().filter(|v| v.bulge != 0.0).count();
                    let points: Vec<[f64; 2]> = poly.vertices.iter().map(|v| [v.x * unit_m, v.y * unit_m]).collect();
                    contours.push(Contour::polygon(points, what("LWPOLYLINE"), source)?);
                }
                EntityType::Polyline(poly) => {
                    if !poly.is_closed() {
                        return Err(bad(
                            source,
                            format!("{} is an open polyline; parts must be closed contours", what("POLYLINE")),
                        ));
                    }
                    let points: Vec<[f64; 2]> =
                        poly.vertices().map(|v| [v.location.x * unit_m, v.location.y * unit_m]).collect();
                    contours.push(Contour::polygon(points, what("POLYLINE"), source)?);
                }
                EntityType::Circle(circle) => {
                    let r = circle.radius * unit_m;
                    if r.is_nan() || r <= 0.0 {
                        return Err(bad(source, format!("{} has radius {}", what("CIRCLE"), circle.radius)));
                    }
                    let (cx, cy) = (circle.center.x * unit_m, circle.center.y * unit_m);
                    contours.push(Contour {
                        centre: [cx, cy],
                        min: [cx - r, cy - r],
                        max: [cx + r, cy + r],
                        area: std::f64::consts::PI * r * r,
                        circle: true,
                        points: Vec::new(),
                        radius: r,
                    });
                }
                EntityType::Line(line) => {
                    let points =
                        vec![[line.p1.x * unit_m, line.p1.y * unit_m], [line.p2.x * unit_m, line.p2.y * unit_m]];
                    if distance(points[0], points[1]) <= CHAIN_TOLERANCE_M {
                        ignored += 1;
                    } else {
                        segments.push(Segment { points, what: what("LINE") });
                    }
                }
                EntityType::Arc(arc) => {
                    let r = arc.radius * unit_m;
                    if r.is_nan() || r <= 0.0 {
                        return Err(bad(source, format!("{} has radius {}", what("ARC"), arc.radius)));
                    }
                    let mut span = (arc.end_angle - arc.start_angle).rem_euclid(360.0);
                    if span == 0.0 {
                        span = 360.0;
                    }
                    let chords = (span / ARC_CHORD_DEG).ceil().max(1.0) as usize;
                    let (cx, cy) = (arc.center.x * unit_m, arc.center.y * unit_m);
                    let points = (0..=chords)
                        .map(|k| {
                            let a = (arc.start_angle + span * k as f64 / chords as f64).to_radians();
                            [cx + r * a.cos(), cy + r * a.sin()]
                        })
                        .collect();
                    segments.push(Segment { points, what: what("ARC") });
                }
                _ => ignored += 1,
            }
        }
        let chained = segments.len();
        let chains = chain_segments(segments, source)?;
        if !chains.is_empty() {
            notes.push(format!("{chained} LINE/ARC entities assembled into {} closed contours", chains.len()));
        }
        contours.extend(chains);
        if bulges > 0 {
            notes.push(format!("{bulges} polyline bulges (arcs) approximated by their chords"));
        }
        if ignored > 0 {
            notes.push(format!(
                "{ignored} entities that are not closed polylines, circles, lines or arcs (or are zero-length lines) ignored"
            ));
        }
        // Contours inside another are holes; one that encloses all others is the sheet outline.
        let mut keep: Vec<bool> = vec![true; contours.len()];
        if contours.len() > 2
            && let Some(outer) =
                (0..contours.len()).find(|&i| (0..contours.len()).all(|j| j == i || contours[i].encloses(&contours[j])))
        {
            keep[outer] = false;
            notes.push(format!("contour {} encloses all others: taken as the sheet outline", outer + 1));
        }
        let mut holes = 0;
        for i in 0..contours.len() {
            if keep[i] && (0..contours.len()).any(|j| j != i && keep[j] && contours[j].encloses(&contours[i])) {
                keep[i] = false;
                holes += 1;
            }
        }
        if holes > 0 {
            notes.push(format!("{holes} contours inside parts skipped as holes"));
        }
        let parts = contours
            .into_iter()
            .zip(keep)
            .filter(|(_, k)| *k)
            .enumerate()
            .map(|(index, (c, _))| Part {
                id: index as u32 + 1,
                x_m: c.centre[0],
                y_m: c.centre[1],
                shape: if c.circle { PartShape::Circle } else { PartShape::Polygon },
                width_m: c.max[0] - c.min[0],
                height_m: c.max[1] - c.min[1],
                outline_m: c.points,
            })
            .collect();
        let layout = Self { parts, source: source.to_string(), notes };
        layout.validate()?;
        Ok(layout)
    }
}

/// Endpoints of DXF `LINE`/`ARC` entities closer than this join into one contour, metres.
pub const CHAIN_TOLERANCE_M: f64 = 1e-5;

/// Largest angle of one chord approximating a DXF `ARC`, degrees.
pub const ARC_CHORD_DEG: f64 = 5.0;

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// One DXF `LINE` or `ARC` as a polyline (sheet frame, metres), to be chained.
struct Segment {
    points: Vec<[f64; 2]>,
    what: String,
}

/// Joins segments end to end (either direction) into closed loops; a chain that cannot be
/// continued before it closes is an error naming its first entity and its loose end.
fn chain_segments(segments: Vec<Segment>, source: &str) -> Result<Vec<Contour>, TaskError> {
    let mut used = vec![false; segments.len()];
    let mut contours = Vec::new();
    for first in 0..segments.len() {
        if used[first] {
            continue;
        }
        used[first] = true;
        let mut points = segments[first].points.clone();
        let mut count = 1;
        while let (Some(&start), Some(&end)) = (points.first(), points.last()) {
            if points.len() > 2 && distance(start, end) <= CHAIN_TOLERANCE_M {
                points.pop();
                break;
            }
            let next = (0..segments.len()).find_map(|i| {
                let s = &segments[i].points;
                match (used[i], s.first(), s.last()) {
                    (false, Some(&a), _) if distance(a, end) <= CHAIN_TOLERANCE_M => Some((i, false)),
                    (false, _, Some(&b)) if distance(b, end) <= CHAIN_TOLERANCE_M => Some((i, true)),
                    _ => None,
                }
            });
            let Some((i, reversed)) = next else {
                return Err(bad(
                    source,
                    format!(
                        "open chain of {count} LINE/ARC entities starting at {}: its end ({:.3}, {:.3}) mm meets no other \
                         LINE or ARC within {} mm; parts must be closed contours",
                        segments[first].what,
                        1000.0 * end[0],
                        1000.0 * end[1],
                        1000.0 * CHAIN_TOLERANCE_M
                    ),
                ));
            };
            used[i] = true;
            count += 1;
            let s = &segments[i].points;
            if reversed {
                points.extend(s.iter().rev().skip(1));
            } else {
                points.extend(s.iter().skip(1));
            }
        }
        let what = format!("the chain of {count} LINE/ARC entities starting at {}", segments[first].what);
        contours.push(Contour::polygon(points, what, source)?);
    }
    Ok(contours)
}

/// A closed DXF contour in metres.
struct Contour {
    centre: [f64; 2],
    min: [f64; 2],
    max: [f64; 2],
    area: f64,
    circle: bool,
    points: Vec<[f64; 2]>,
    radius: f64,
}

impl Contour {
    fn polygon(mut points: Vec<[f64; 2]>, what: String, source: &str) -> Result<Self, TaskError> {
        if points.len() > 1 && points.first() == points.last() {
            points.pop();
        }
        if points.len() < 3 {
            return Err(bad(source, format!("{what} has {} vertices; a contour needs 3", points.len())));
        }
        let (mut area2, mut cx, mut cy) = (0.0, 0.0, 0.0);
        let mut min = [f64::INFINITY; 2];
        let mut max = [f64::NEG_INFINITY; 2];
        for (i, a) in points.iter().enumerate() {
            let b = points[(i + 1) % points.len()];
            let cross = a[0] * b[1] - b[0] * a[1];
            area2 += cross;
            cx += (a[0] + b[0]) * cross;
            cy += (a[1] + b[1]) * cross;
            for k in 0..2 {
                min[k] = min[k].min(a[k]);
                max[k] = max[k].max(a[k]);
            }
        }
        if area2.abs() < 1e-12 {
            return Err(bad(source, format!("{what} encloses no area")));
        }
        let centre = [cx / (3.0 * area2), cy / (3.0 * area2)];
        Ok(Self { centre, min, max, area: 0.5 * area2.abs(), circle: false, points, radius: 0.0 })
    }

    fn contains_point(&self, p: [f64; 2]) -> bool {
        if self.circle {
            let (dx, dy) = (p[0] - self.centre[0], p[1] - self.centre[1]);
            return dx * dx + dy * dy <= self.radius * self.radius;
        }
        inside_even_odd(&[&self.points], p)
    }

    /// True when `other` is smaller and its centre and bounding box lie inside this contour.
    fn encloses(&self, other: &Contour) -> bool {
        other.area < self.area
            && other.min[0] >= self.min[0]
            && other.min[1] >= self.min[1]
            && other.max[0] <= self.max[0]
            && other.max[1] <= self.max[1]
            && self.contains_point(other.centre)
    }
}
