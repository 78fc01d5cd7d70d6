//! The DXF reader of [`Layout`] (the rules are in the parent module's doc): closed polylines,
//! circles and chained lines and arcs become part contours; the sheet outline is recognised, the
//! holes are skipped and the drawing's size is checked against its units.

use super::{Layout, MAX_SHEET_SIDE_M, Part, PartShape, bad};
use crate::TaskError;
use dxf::enums::Units;
use sightline_geometry::polygon::inside_even_odd;
use std::collections::HashMap;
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
        let units = drawing.header.default_drawing_units;
        let unit_m = metres_per_unit(units);
        let mut contours: Vec<Contour> = Vec::new();
        let mut segments: Vec<Segment> = Vec::new();
        let mut notes = Vec::new();
        let (mut bulges, mut ignored) = (0usize, 0usize);
        for (index, entity) in drawing.entities().enumerate() {
            let what = |kind: &str| format!("entity #{} ({kind}, handle {:X})", index + 1, entity.common.handle.0);
            let layer = &entity.common.layer;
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
                    contours.push(Contour::polygon(points, what("LWPOLYLINE"), layer, source)?);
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
                    contours.push(Contour::polygon(points, what("POLYLINE"), layer, source)?);
                }
                EntityType::Circle(circle) => {
                    let r = circle.radius * unit_m;
                    let (cx, cy) = (circle.center.x * unit_m, circle.center.y * unit_m);
                    if !(r.is_finite() && r > 0.0 && cx.is_finite() && cy.is_finite()) {
                        return Err(bad(
                            source,
                            format!(
                                "{} has centre ({}, {}) and radius {}",
                                what("CIRCLE"),
                                circle.center.x,
                                circle.center.y,
                                circle.radius
                            ),
                        ));
                    }
                    contours.push(Contour {
                        what: what("CIRCLE"),
                        layer: layer.clone(),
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
                    if !points.iter().flatten().all(|v| v.is_finite()) {
                        return Err(bad(
                            source,
                            format!("{} has a coordinate that is not a finite number", what("LINE")),
                        ));
                    }
                    if distance(points[0], points[1]) <= CHAIN_TOLERANCE_M {
                        ignored += 1;
                    } else {
                        segments.push(Segment { points, what: what("LINE"), layer: layer.clone() });
                    }
                }
                EntityType::Arc(arc) => {
                    let r = arc.radius * unit_m;
                    let finite =
                        [arc.center.x, arc.center.y, arc.start_angle, arc.end_angle].iter().all(|v| v.is_finite());
                    if !(finite && r.is_finite() && r > 0.0) {
                        return Err(bad(
                            source,
                            format!(
                                "{} has centre ({}, {}), radius {} and angles {}°–{}°",
                                what("ARC"),
                                arc.center.x,
                                arc.center.y,
                                arc.radius,
                                arc.start_angle,
                                arc.end_angle
                            ),
                        ));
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
                    segments.push(Segment { points, what: what("ARC"), layer: layer.clone() });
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
        let sheet = sheet_outline(&contours, source, &mut notes)?;
        check_size(&contours, sheet, units, source)?;
        let mut keep: Vec<bool> = (0..contours.len()).map(|i| Some(i) != sheet).collect();
        // Contours inside a part are its holes.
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
    layer: String,
}

/// Joins segments end to end (either direction) into closed loops; a chain that cannot be
/// continued before it closes is an error naming its first entity and its loose end. The
/// endpoints are hashed on a grid of `CHAIN_TOLERANCE_M` cells, so the next segment is looked up
/// among the endpoints of nine cells, not searched among all: `O(n)` expected for `n` segments
/// (the search of all of them took 32 s for 20 000 lines, issue #23). Among several matches the
/// first in file order continues the chain, its start before its end.
fn chain_segments(segments: Vec<Segment>, source: &str) -> Result<Vec<Contour>, TaskError> {
    let cell = |p: [f64; 2]| ((p[0] / CHAIN_TOLERANCE_M).floor() as i64, (p[1] / CHAIN_TOLERANCE_M).floor() as i64);
    // Per cell, the (segment, at its end) of the endpoints in it.
    let mut endpoints: HashMap<(i64, i64), Vec<(usize, bool)>> = HashMap::new();
    for (i, s) in segments.iter().enumerate() {
        if let (Some(&first), Some(&last)) = (s.points.first(), s.points.last()) {
            endpoints.entry(cell(first)).or_default().push((i, false));
            endpoints.entry(cell(last)).or_default().push((i, true));
        }
    }
    let endpoint = |(i, at_end): (usize, bool)| {
        let s = &segments[i].points;
        if at_end { s[s.len() - 1] } else { s[0] }
    };
    let next_after = |end: [f64; 2], used: &[bool]| {
        let (cx, cy) = cell(end);
        (-1..=1)
            .flat_map(|dx| (-1..=1).map(move |dy| (cx.saturating_add(dx), cy.saturating_add(dy))))
            .filter_map(|key| endpoints.get(&key))
            .flatten()
            .copied()
            .filter(|&(i, at_end)| !used[i] && distance(endpoint((i, at_end)), end) <= CHAIN_TOLERANCE_M)
            .min()
    };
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
            let Some((i, reversed)) = next_after(end, &used) else {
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
        contours.push(Contour::polygon(points, what, &segments[first].layer, source)?);
    }
    Ok(contours)
}

/// A closed DXF contour in metres.
struct Contour {
    /// The entity (or chain) it came from, for messages, and its layer.
    what: String,
    layer: String,
    centre: [f64; 2],
    min: [f64; 2],
    max: [f64; 2],
    area: f64,
    circle: bool,
    points: Vec<[f64; 2]>,
    radius: f64,
}

impl Contour {
    fn polygon(mut points: Vec<[f64; 2]>, what: String, layer: &str, source: &str) -> Result<Self, TaskError> {
        if !points.iter().flatten().all(|v| v.is_finite()) {
            return Err(bad(source, format!("{what} has a vertex that is not a finite number")));
        }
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
        Ok(Self {
            what,
            layer: layer.to_string(),
            centre,
            min,
            max,
            area: 0.5 * area2.abs(),
            circle: false,
            points,
            radius: 0.0,
        })
    }

    /// Width and height of the bounding box.
    fn size(&self) -> [f64; 2] {
        [self.max[0] - self.min[0], self.max[1] - self.min[1]]
    }

    /// True for a rectangle with sides along the drawing's axes: a polygon whose area is its
    /// bounding box's (to 1 ppm).
    fn is_axis_rectangle(&self) -> bool {
        let [w, h] = self.size();
        !self.circle && (self.area - w * h).abs() <= 1e-6 * w * h
    }

    /// True when its layer's name marks the sheet outline ([`SHEET_LAYER_WORDS`]).
    fn on_sheet_layer(&self) -> bool {
        let layer = self.layer.to_ascii_lowercase();
        SHEET_LAYER_WORDS.iter().any(|word| layer.contains(word))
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

/// Words that, anywhere in a layer's name (any case), mark the contour on it as the sheet
/// outline: `SHEET`, `Sheet_Outline`, `STOCK`, …
pub const SHEET_LAYER_WORDS: [&str; 2] = ["sheet", "stock"];

/// The sheet outline among the contours, if the drawing has one (the rule of the parent
/// module's doc): the one contour on a sheet layer, which must hold every other; else the contour
/// that encloses every other when it encloses two or more, or only one and is an axis-aligned
/// rectangle (sheets are rectangular stock drawn square to the axes; a part with one hole is
/// more often round or irregular). Each decision is noted.
fn sheet_outline(contours: &[Contour], source: &str, notes: &mut Vec<String>) -> Result<Option<usize>, TaskError> {
    let marked: Vec<usize> = (0..contours.len()).filter(|&i| contours[i].on_sheet_layer()).collect();
    match marked.as_slice() {
        [] => {}
        &[sheet] => {
            let outline = &contours[sheet];
            if let Some(part) = contours.iter().enumerate().find(|&(j, c)| j != sheet && !outline.encloses(c)) {
                let (j, c) = part;
                let [w, h] = outline.size();
                let [pw, ph] = c.size();
                let why = if pw > w || ph > h {
                    format!(
                        "is {:.1} × {:.1} mm, larger than the sheet ({:.1} × {:.1} mm)",
                        1e3 * pw,
                        1e3 * ph,
                        1e3 * w,
                        1e3 * h
                    )
                } else {
                    "lies outside it".to_string()
                };
                return Err(bad(
                    source,
                    format!(
                        "{} on layer {:?} is the sheet outline, and contour {} ({}) {why}; {}",
                        outline.what,
                        outline.layer,
                        j + 1,
                        c.what,
                        "check that every part lies on the sheet and that all are drawn in the units of $INSUNITS"
                    ),
                ));
            }
            notes.push(format!(
                "contour {} ({}) on layer {:?} is the sheet outline",
                sheet + 1,
                outline.what,
                outline.layer
            ));
            return Ok(Some(sheet));
        }
        [a, b, ..] => {
            return Err(bad(
                source,
                format!(
                    "{} (layer {:?}) and {} (layer {:?}) are both on sheet layers; a drawing has one sheet outline",
                    contours[*a].what, contours[*a].layer, contours[*b].what, contours[*b].layer
                ),
            ));
        }
    }
    let n = contours.len();
    let Some(outer) = (0..n).find(|&i| n > 1 && (0..n).all(|j| j == i || contours[i].encloses(&contours[j]))) else {
        return Ok(None);
    };
    if n > 2 || contours[outer].is_axis_rectangle() {
        notes.push(format!(
            "contour {} ({}) encloses all others: taken as the sheet outline",
            outer + 1,
            contours[outer].what
        ));
        Ok(Some(outer))
    } else {
        notes.push(format!(
            "contour {} ({}) holds the only other contour and is not an axis-aligned rectangle: taken as a part with a \
             hole (a sheet outline on a layer named SHEET is taken as such)",
            outer + 1,
            contours[outer].what
        ));
        Ok(None)
    }
}

/// Refuses a drawing larger than any sheet ([`MAX_SHEET_SIDE_M`]) — the sheet outline's box,
/// else all contours' — with a hint about `$INSUNITS`: a drawing in millimetres marked as
/// metres would otherwise make parts a thousand times their size.
fn check_size(contours: &[Contour], sheet: Option<usize>, units: Units, source: &str) -> Result<(), TaskError> {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for c in sheet.map_or(contours, |i| std::slice::from_ref(&contours[i])) {
        for k in 0..2 {
            lo[k] = lo[k].min(c.min[k]);
            hi[k] = hi[k].max(c.max[k]);
        }
    }
    let (w, h) = (hi[0] - lo[0], hi[1] - lo[1]);
    if w > MAX_SHEET_SIDE_M || h > MAX_SHEET_SIDE_M {
        let what = if sheet.is_some() { "the sheet outline" } else { "the drawing" };
        return Err(bad(
            source,
            format!(
                "{what} is {w:.3} × {h:.3} m, larger than any sheet ({MAX_SHEET_SIDE_M} m) when read in $INSUNITS = {} \
                 ({units:?}, {} m per drawing unit); if it is drawn in other units, set $INSUNITS to them \
                 (4 = millimetres, 6 = metres; unset or 0 reads as millimetres)",
                units as i16,
                metres_per_unit(units)
            ),
        ));
    }
    Ok(())
}

/// Metres per drawing unit for the header's `$INSUNITS`; unitless (0, unset) reads as
/// millimetres, as cutting jobs are drawn.
fn metres_per_unit(units: Units) -> f64 {
    match units {
        Units::Unitless | Units::Millimeters => 1e-3,
        Units::Inches => 0.0254,
        Units::Feet => 0.3048,
        Units::Miles => 1609.344,
        Units::Centimeters => 1e-2,
        Units::Meters => 1.0,
        Units::Kilometers => 1e3,
        Units::Microinches => 0.0254e-6,
        Units::Mils => 0.0254e-3,
        Units::Yards => 0.9144,
        Units::Angstroms => 1e-10,
        Units::Nanometers => 1e-9,
        Units::Microns => 1e-6,
        Units::Decimeters => 0.1,
        Units::Decameters => 10.0,
        Units::Hectometers => 100.0,
        Units::Gigameters => 1e9,
        Units::AstronomicalUnits => 1.495_978_707e11,
        Units::LightYears => 9.460_730_472_580_8e15,
        Units::Parsecs => 3.085_677_581_491_367e16,
        Units::USSurveyFeet => 1200.0 / 3937.0,
        Units::USSurveyInch => 100.0 / 3937.0,
        Units::USSurveyYard => 3600.0 / 3937.0,
        Units::USSurveyMile => 6_336_000.0 / 3937.0,
    }
}
