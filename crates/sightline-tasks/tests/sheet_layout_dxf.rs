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

fn on_layer(mut entity: dxf::entities::Entity, layer: &str) -> dxf::entities::Entity {
    entity.common.layer = layer.to_string();
    entity
}

fn circle(centre: (f64, f64), radius: f64) -> dxf::entities::Entity {
    let circle =
        dxf::entities::Circle { center: dxf::Point::new(centre.0, centre.1, 0.0), radius, ..Default::default() };
    dxf::entities::Entity::new(dxf::entities::EntityType::Circle(circle))
}

fn drawing_in(units: dxf::enums::Units, entities: Vec<dxf::entities::Entity>) -> dxf::Drawing {
    let mut drawing = new_drawing();
    drawing.header.default_drawing_units = units;
    for entity in entities {
        drawing.add_entity(entity);
    }
    drawing
}

/// Issue #23, item 3: the sheet outline with one part used to be read as one part with a hole,
/// the whole sheet actionable at its centre. A rectangle holding one contour is the sheet; any
/// other shape holding one is a part with its hole; a layer named SHEET says so outright.
#[test]
fn dxf_sheet_outline_with_one_part() {
    let mm = dxf::enums::Units::Millimeters;
    let sheet_and_part = drawing_in(
        mm,
        vec![
            lwpolyline(&[(0.0, 0.0), (1500.0, 0.0), (1500.0, 1000.0), (0.0, 1000.0)], true),
            circle((400.0, 300.0), 50.0),
        ],
    );
    let layout = Layout::from_dxf_drawing(&sheet_and_part, "one.dxf").unwrap();
    assert_eq!(layout.parts.len(), 1, "{:?}", layout.notes);
    let part = &layout.parts[0];
    assert_eq!(part.shape, PartShape::Circle);
    assert!((part.x_m - 0.4).abs() < 1e-9 && (part.y_m - 0.3).abs() < 1e-9 && (part.width_m - 0.1).abs() < 1e-9);
    assert!(layout.notes.iter().any(|n| n.contains("sheet outline")), "{:?}", layout.notes);

    // A washer: a disc with a hole is one part.
    let washer = drawing_in(mm, vec![circle((100.0, 100.0), 40.0), circle((100.0, 100.0), 10.0)]);
    let layout = Layout::from_dxf_drawing(&washer, "washer.dxf").unwrap();
    assert_eq!(layout.parts.len(), 1, "{:?}", layout.notes);
    assert!((layout.parts[0].width_m - 0.08).abs() < 1e-9, "{:?}", layout.parts[0]);
    assert!(layout.notes.iter().any(|n| n.contains("part with a hole")), "{:?}", layout.notes);

    // A hexagonal sheet named by its layer, with one part.
    let hexagon: Vec<(f64, f64)> = (0..6)
        .map(|k| {
            let a = f64::from(k) * std::f64::consts::FRAC_PI_3;
            (500.0 + 500.0 * a.cos(), 500.0 + 500.0 * a.sin())
        })
        .collect();
    let named = drawing_in(
        mm,
        vec![on_layer(lwpolyline(&hexagon, true), "Sheet_Outline"), lwpolyline(&square(450.0, 450.0, 100.0), true)],
    );
    let layout = Layout::from_dxf_drawing(&named, "named.dxf").unwrap();
    assert_eq!(layout.parts.len(), 1, "{:?}", layout.notes);
    assert!((layout.parts[0].x_m - 0.5).abs() < 1e-9 && (layout.parts[0].width_m - 0.1).abs() < 1e-9);
    assert!(layout.notes.iter().any(|n| n.contains("Sheet_Outline")), "{:?}", layout.notes);
}

/// Issue #23, item 3: a drawing in millimetres marked `$INSUNITS` = metres never finished
/// (3.8 GB after 9 min); it is now refused at once with a hint. Other units are honoured, and a
/// part larger than its sheet is refused too.
#[test]
fn dxf_units_are_honoured_and_sizes_checked() {
    let job = |units| {
        drawing_in(
            units,
            vec![
                on_layer(lwpolyline(&[(0.0, 0.0), (3000.0, 0.0), (3000.0, 1500.0), (0.0, 1500.0)], true), "SHEET"),
                lwpolyline(&square(100.0, 100.0, 200.0), true),
                circle((1000.0, 700.0), 150.0),
            ],
        )
    };
    let err = Layout::from_dxf_drawing(&job(dxf::enums::Units::Meters), "metres.dxf").unwrap_err().to_string();
    assert!(err.contains("metres.dxf") && err.contains("$INSUNITS") && err.contains("3000.000 × 1500.000 m"), "{err}");
    let layout = Layout::from_dxf_drawing(&job(dxf::enums::Units::Millimeters), "mm.dxf").unwrap();
    assert_eq!(layout.parts.len(), 2);
    assert!((layout.parts[0].width_m - 0.2).abs() < 1e-12);
    let layout = Layout::from_dxf_drawing(&job(dxf::enums::Units::Decimeters), "dm.dxf");
    assert!(layout.unwrap_err().to_string().contains("$INSUNITS = 14"));
    let inches = drawing_in(dxf::enums::Units::Inches, vec![lwpolyline(&square(1.0, 1.0, 2.0), true)]);
    let layout = Layout::from_dxf_drawing(&inches, "in.dxf").unwrap();
    assert!((layout.parts[0].width_m - 0.0508).abs() < 1e-12 && (layout.parts[0].x_m - 0.0508).abs() < 1e-12);

    let too_large = drawing_in(
        dxf::enums::Units::Millimeters,
        vec![
            on_layer(lwpolyline(&[(0.0, 0.0), (1000.0, 0.0), (1000.0, 500.0), (0.0, 500.0)], true), "SHEET"),
            lwpolyline(&[(-100.0, 100.0), (1100.0, 100.0), (1100.0, 200.0), (-100.0, 200.0)], true),
        ],
    );
    let err = Layout::from_dxf_drawing(&too_large, "large.dxf").unwrap_err().to_string();
    assert!(err.contains("larger than the sheet") && err.contains("$INSUNITS") && err.contains("contour 2"), "{err}");
}

/// Issue #23, item 3: 200 000-vertex contour took over 240 s to map into the depth image (a
/// walk over every vertex per pixel and grid cell). It now maps in linear time; oracle: the
/// part in its cut-out flush with a flat sheet reads aligned, its tilt 0.
#[test]
fn dxf_contour_of_200_000_vertices_is_analysed() {
    use sightline_geometry::{DepthImage, PinholeCamera, Pixel, RigidTransform};
    use sightline_tasks::sheet::{PartState, SheetAnalyzer, SheetConfig};
    let vertices: Vec<(f64, f64)> = (0..200_000)
        .map(|k| {
            let a = f64::from(k) / 200_000.0 * std::f64::consts::TAU;
            // A disc of radius 60 mm with a 0.2 mm ripple: nothing to simplify away.
            let r = 60.0 + 0.2 * (f64::from(k) * 0.5).sin();
            (r * a.cos(), r * a.sin())
        })
        .collect();
    let drawing = drawing_in(dxf::enums::Units::Millimeters, vec![lwpolyline(&vertices, true)]);
    let layout = Layout::from_dxf_drawing(&drawing, "fine.dxf").unwrap();
    assert_eq!(layout.parts.len(), 1);
    assert_eq!(layout.parts[0].outline_m.len(), 200_000);
    let camera = PinholeCamera::new(640, 480, 575.0, 575.0, 319.5, 239.5);
    let eye = nalgebra::Point3::new(0.0, -0.05, 1.3);
    let base_from_camera =
        RigidTransform::look_at(eye, nalgebra::Point3::origin(), nalgebra::Vector3::y()).expect("pose");
    let config = SheetConfig::default();
    let analyzer = SheetAnalyzer::new(&camera, base_from_camera, &layout, &config).unwrap();
    // The sheet plane z = 0 everywhere: depth along the optical axis to it.
    let (origin, rotation) = (base_from_camera.translation(), base_from_camera.rotation_matrix());
    let depth = (0..camera.height)
        .flat_map(|v| (0..camera.width).map(move |u| (u, v)))
        .map(|(u, v)| {
            let (x, y) = camera.normalized(&Pixel::new(f64::from(u), f64::from(v)));
            ((config.sheet_z_m - origin.z) / (rotation * nalgebra::Vector3::new(x, y, 1.0)).z) as f32
        })
        .collect();
    let depth = DepthImage::new(camera.width, camera.height, depth).unwrap();
    let results = analyzer.analyze(&depth, None).unwrap();
    assert_eq!(results[0].state, PartState::Aligned, "{}", results[0].reason);
    assert!(results[0].tilt_deg.is_some_and(|t| t < 0.05), "{:?}", results[0].tilt_deg);
    // The measuring circle: radius 60 mm less the ripple (≤ 0.2 mm), within a grid cell.
    assert!((results[0].radius_m - 0.0598).abs() < 0.003, "{}", results[0].radius_m);
}

/// Issue #23, item 3: 20 000 LINE entities took 32 s to chain (each end searched among all
/// lines). Oracle: 5000 squares of 8 mm on a 10 mm pitch, their lines shuffled and half of them
/// reversed, come back as 5000 parts at the squares' centres.
#[test]
fn dxf_20_000_lines_chain_into_their_rectangles() {
    use rand::{SeedableRng, seq::SliceRandom};
    let (cols, rows) = (100u32, 50u32);
    let count = (cols * rows) as usize;
    let mut lines = Vec::new();
    for j in 0..rows {
        for i in 0..cols {
            let (x, y) = (10.0 * f64::from(i), 10.0 * f64::from(j));
            let c = [(x, y), (x + 8.0, y), (x + 8.0, y + 8.0), (x, y + 8.0)];
            for k in 0..4 {
                lines.push((c[k], c[(k + 1) % 4]));
            }
        }
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
    lines.shuffle(&mut rng);
    let entities =
        lines.iter().enumerate().map(|(n, &(a, b))| if n % 2 == 0 { line(a, b) } else { line(b, a) }).collect();
    let drawing = drawing_in(dxf::enums::Units::Millimeters, entities);
    let layout = Layout::from_dxf_drawing(&drawing, "lines.dxf").unwrap();
    assert_eq!(layout.parts.len(), count, "{:?}", layout.notes);
    let mut seen = vec![false; count];
    for part in &layout.parts {
        let (i, j) = (((part.x_m - 0.004) / 0.01).round(), ((part.y_m - 0.004) / 0.01).round());
        assert!(
            (part.x_m - (0.01 * i + 0.004)).abs() < 1e-9 && (part.y_m - (0.01 * j + 0.004)).abs() < 1e-9,
            "{part:?}"
        );
        assert!((part.width_m - 0.008).abs() < 1e-9 && (part.height_m - 0.008).abs() < 1e-9, "{part:?}");
        seen[j as usize * cols as usize + i as usize] = true;
    }
    assert!(seen.iter().all(|s| *s));
}

/// Issue #23, item 3: two parts at the same place were both actionable. The error names both;
/// parts sharing a cut only touch.
#[test]
fn dxf_overlapping_parts_are_refused_naming_both() {
    let mm = dxf::enums::Units::Millimeters;
    let twice = drawing_in(
        mm,
        vec![
            lwpolyline(&square(0.0, 0.0, 50.0), true),
            lwpolyline(&square(200.0, 0.0, 50.0), true),
            lwpolyline(&square(210.0, 10.0, 50.0), true),
        ],
    );
    let err = Layout::from_dxf_drawing(&twice, "twice.dxf").unwrap_err().to_string();
    assert!(err.contains("twice.dxf") && err.contains("parts 2 and 3 overlap"), "{err}");
    let common_cut =
        drawing_in(mm, vec![lwpolyline(&square(0.0, 0.0, 50.0), true), lwpolyline(&square(50.0, 0.0, 50.0), true)]);
    assert_eq!(Layout::from_dxf_drawing(&common_cut, "cut.dxf").unwrap().parts.len(), 2);
}
