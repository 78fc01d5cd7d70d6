//! DXF nesting drawings as sheet layouts (the `dxf` feature).

use sightline_tasks::sheet::{Layout, PartShape};

fn lwpolyline(points: &[(f64, f64)], closed: bool) -> dxf::entities::Entity {
    let mut poly = dxf::entities::LwPolyline::default();
    for &(x, y) in points {
        poly.vertices.push(dxf::LwPolylineVertex { x, y, ..Default::default() });
    }
    poly.set_is_closed(closed);
    dxf::entities::Entity::new(dxf::entities::EntityType::LwPolyline(poly))
}

/// A drawing saved as AutoCAD 2000: LWPOLYLINE exists from R14 on, and the crate's default
/// (R12) silently drops it on saving.
fn new_drawing() -> dxf::Drawing {
    let mut drawing = dxf::Drawing::new();
    drawing.header.version = dxf::enums::AcadVersion::R2000;
    drawing
}

fn square(x: f64, y: f64, s: f64) -> Vec<(f64, f64)> {
    vec![(x, y), (x + s, y), (x + s, y + s), (x, y + s)]
}

#[test]
fn dxf_closed_polylines_and_circles_become_parts() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("job.dxf");
    let mut drawing = new_drawing();
    drawing.header.default_drawing_units = dxf::enums::Units::Millimeters;
    drawing.add_entity(lwpolyline(&square(0.0, 0.0, 1000.0), true)); // the sheet outline
    drawing.add_entity(lwpolyline(&square(100.0, 100.0, 80.0), true));
    drawing.add_entity(lwpolyline(&square(120.0, 120.0, 20.0), true)); // a hole of part 1
    let circle =
        dxf::entities::Circle { center: dxf::Point::new(500.0, 300.0, 0.0), radius: 40.0, ..Default::default() };
    drawing.add_entity(dxf::entities::Entity::new(dxf::entities::EntityType::Circle(circle)));
    drawing.add_entity(dxf::entities::Entity::new(dxf::entities::EntityType::Line(dxf::entities::Line::default())));
    drawing.save_file(&path).unwrap();
    let layout = Layout::load(&path).unwrap();
    assert_eq!(layout.parts.len(), 2, "{:?}", layout.notes);
    let square_part = &layout.parts[0];
    assert!((square_part.x_m - 0.14).abs() < 1e-9 && (square_part.y_m - 0.14).abs() < 1e-9);
    assert!((square_part.width_m - 0.08).abs() < 1e-9);
    assert_eq!(square_part.shape, PartShape::Polygon);
    let disc = &layout.parts[1];
    assert_eq!(disc.shape, PartShape::Circle);
    assert!((disc.x_m - 0.5).abs() < 1e-9 && (disc.width_m - 0.08).abs() < 1e-9);
    assert!(layout.notes.iter().any(|n| n.contains("sheet outline")), "{:?}", layout.notes);
    assert!(layout.notes.iter().any(|n| n.contains("hole")), "{:?}", layout.notes);
}

#[test]
fn dxf_with_an_open_polyline_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("open.dxf");
    let mut drawing = new_drawing();
    drawing.add_entity(lwpolyline(&square(0.0, 0.0, 50.0), true));
    drawing.add_entity(lwpolyline(&square(100.0, 0.0, 50.0), false));
    drawing.save_file(&path).unwrap();
    let err = Layout::load(&path).unwrap_err().to_string();
    assert!(err.contains("open.dxf") && err.contains("entity #2") && err.contains("open polyline"), "{err}");
}

fn line(a: (f64, f64), b: (f64, f64)) -> dxf::entities::Entity {
    let line = dxf::entities::Line {
        p1: dxf::Point::new(a.0, a.1, 0.0),
        p2: dxf::Point::new(b.0, b.1, 0.0),
        ..Default::default()
    };
    dxf::entities::Entity::new(dxf::entities::EntityType::Line(line))
}

fn arc(centre: (f64, f64), radius: f64, start_deg: f64, end_deg: f64) -> dxf::entities::Entity {
    let arc = dxf::entities::Arc {
        center: dxf::Point::new(centre.0, centre.1, 0.0),
        radius,
        start_angle: start_deg,
        end_angle: end_deg,
        ..Default::default()
    };
    dxf::entities::Entity::new(dxf::entities::EntityType::Arc(arc))
}

#[test]
fn dxf_line_and_arc_chains_become_parts() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("chains.dxf");
    let mut drawing = new_drawing();
    drawing.header.default_drawing_units = dxf::enums::Units::Millimeters;
    // A 100 × 60 mm rectangle from four lines, out of order and one reversed.
    drawing.add_entity(line((100.0, 0.0), (100.0, 60.0)));
    drawing.add_entity(line((0.0, 60.0), (0.0, 0.0)));
    drawing.add_entity(line((100.0, 0.0), (0.0, 0.0)));
    drawing.add_entity(line((100.0, 60.0), (0.0, 60.0)));
    // A slot: two 80 mm lines joined by half circles of radius 20 mm, centred at (280, 30).
    drawing.add_entity(line((240.0, 10.0), (320.0, 10.0)));
    drawing.add_entity(arc((320.0, 30.0), 20.0, 270.0, 90.0));
    drawing.add_entity(line((320.0, 50.0), (240.0, 50.0)));
    drawing.add_entity(arc((240.0, 30.0), 20.0, 90.0, 270.0));
    drawing.save_file(&path).unwrap();
    let layout = Layout::load(&path).unwrap();
    assert_eq!(layout.parts.len(), 2, "{:?}", layout.notes);
    let rect = &layout.parts[0];
    assert!((rect.x_m - 0.05).abs() < 1e-9 && (rect.y_m - 0.03).abs() < 1e-9, "{rect:?}");
    assert!((rect.width_m - 0.1).abs() < 1e-9 && (rect.height_m - 0.06).abs() < 1e-9, "{rect:?}");
    assert_eq!(rect.shape, PartShape::Polygon);
    let slot = &layout.parts[1];
    // Symmetric: centroid at the slot's centre; extent 120 × 40 mm (chords touch the arcs' ends).
    assert!((slot.x_m - 0.28).abs() < 1e-6 && (slot.y_m - 0.03).abs() < 1e-6, "{slot:?}");
    assert!((slot.width_m - 0.12).abs() < 1e-6 && (slot.height_m - 0.04).abs() < 1e-6, "{slot:?}");
    assert!(layout.notes.iter().any(|n| n.contains("8 LINE/ARC entities assembled into 2")), "{:?}", layout.notes);
}

#[test]
fn dxf_with_an_open_line_chain_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("gap.dxf");
    let mut drawing = new_drawing();
    drawing.header.default_drawing_units = dxf::enums::Units::Millimeters;
    drawing.add_entity(line((0.0, 0.0), (50.0, 0.0)));
    drawing.add_entity(line((50.0, 0.0), (50.0, 50.0)));
    drawing.add_entity(line((50.0, 50.0), (0.0, 50.0)));
    drawing.add_entity(line((0.0, 50.0), (0.0, 0.5))); // 0.5 mm short of closing
    drawing.save_file(&path).unwrap();
    let err = Layout::load(&path).unwrap_err().to_string();
    assert!(err.contains("gap.dxf") && err.contains("open chain") && err.contains("entity #1"), "{err}");
}
