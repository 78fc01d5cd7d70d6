//! A bounded, seeded mutation test of every reader a user's file or a robot's line reaches: the
//! protocol parser, scene JSON, cell files, layouts (CSV, JSON, DXF) and mark catalogs.
//!
//! Each reader gets valid inputs mutated a few hundred times (bytes flipped, dropped, duplicated or
//! inserted, the text cut short, numbers replaced by `NaN`, `-1`, `0`, `1e308` or a huge count).
//! A mutant must be read or refused with an error that names the input; a panic or a reader that
//! does not return within [`BOUND`] fails the test. The seed is fixed, so a failure replays.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sightline_scene::{CameraRig, Cell, Scene, SceneWriter};
use sightline_tasks::labware::{Catalog, LabwareConfig, MarkClass};
use sightline_tasks::sheet::Layout;
use std::path::Path;
use std::time::{Duration, Instant};

/// Mutants per input.
const MUTANTS: usize = 150;
/// Longest a reader may take on one mutant (a debug build on a loaded 2-core machine).
const BOUND: Duration = Duration::from_secs(10);

/// Numbers that readers must not take at face value.
const HOSTILE_NUMBERS: [&str; 8] = ["NaN", "-1", "0", "1e308", "-1e308", "4294967296", "1e-300", "99999999999"];

/// One mutation of `input`.
fn mutate(input: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut out = input.to_vec();
    for _ in 0..rng.random_range(1..=3) {
        if out.is_empty() {
            out.push(rng.random());
            continue;
        }
        let at = rng.random_range(0..out.len());
        match rng.random_range(0..7) {
            0 => out[at] = rng.random(),
            1 => {
                out.remove(at);
            }
            2 => {
                let end = (at + rng.random_range(1..16)).min(out.len());
                let chunk = out[at..end].to_vec();
                out.splice(at..at, chunk);
            }
            3 => out.insert(at, *b"{}[],:\"\n=.-e0\r\t\x00\xff".get(rng.random_range(0..17)).unwrap()),
            4 => out.truncate(at),
            _ => {
                // Replace the number that starts at or after `at` by a hostile one.
                let Some(start) = (at..out.len()).find(|&i| out[i].is_ascii_digit()) else { continue };
                let end =
                    (start..out.len()).find(|&i| !(out[i].is_ascii_digit() || out[i] == b'.')).unwrap_or(out.len());
                let number = HOSTILE_NUMBERS[rng.random_range(0..HOSTILE_NUMBERS.len())];
                out.splice(start..end, number.bytes());
            }
        }
    }
    out
}

/// Runs `read` on `MUTANTS` mutants of `input`: each must return (within [`BOUND`], without a
/// panic), and an error must name `name`.
fn survive(label: &str, name: &str, input: &[u8], seed: u64, read: impl Fn(&[u8]) -> Result<(), String> + Sync) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut accepted, mut refused) = (0, 0);
    for index in 0..MUTANTS {
        let mutant = mutate(input, &mut rng);
        let started = Instant::now();
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read(&mutant)));
        let elapsed = started.elapsed();
        let shown = String::from_utf8_lossy(&mutant);
        assert!(elapsed < BOUND, "{label} mutant {index} took {elapsed:?}: {shown:?}");
        match outcome {
            Err(_) => panic!("{label} mutant {index} panicked: {shown:?}"),
            Ok(Ok(())) => accepted += 1,
            Ok(Err(message)) => {
                assert!(message.contains(name), "{label} mutant {index}: {message:?} does not name {name}");
                refused += 1;
            }
        }
    }
    assert!(refused > 0, "{label}: no mutant was refused ({accepted} accepted)");
}

#[test]
fn protocol_lines_survive_mutation() {
    let lines: [&[u8]; 8] = [
        b"PING",
        b"007 PING",
        b"17 LOCATE labware 8",
        b"GRASP 8",
        b"3 PLACE holder 2",
        b"AUTH 0123456789abcdef",
        b"STATUS",
        b"{\"seq\":17,\"cmd\":\"locate\",\"kind\":\"labware\",\"id\":8}",
    ];
    for (seed, line) in lines.iter().enumerate() {
        // A protocol error names itself by its code (the reply's `ERR CODE`).
        survive("protocol", "", line, seed as u64, |mutant| {
            sightline_server::protocol::parse_request(mutant)
                .map(drop)
                .map_err(|e| format!("{} {}", e.code.as_str(), e.message))
        });
    }
}

/// A one-frame RGB-D scene of 8×6 pixels.
fn tiny_scene(dir: &Path) {
    use sightline_geometry::depth::DepthRange;
    use sightline_geometry::{DepthEncoding, DepthImage, PinholeCamera, RigidTransform, Vector3};
    let camera = PinholeCamera::new(8, 6, 7.0, 7.0, 3.5, 2.5);
    let frame = sightline_scene::Frame {
        index: 0,
        timestamp_s: 0.0,
        color: image::RgbImage::from_pixel(8, 6, image::Rgb([90, 90, 90])),
        depth: Some(DepthImage::new(8, 6, vec![1.0; 48]).unwrap()),
        rig: CameraRig::registered(camera),
        base_from_camera: RigidTransform::from_translation(Vector3::new(0.1, 0.2, 1.5)),
    };
    let mut truth = sightline_scene::GtObject::new(3, "labware_mark", RigidTransform::identity());
    truth.corners_px = vec![[1.0, 1.0], [5.0, 1.0], [5.0, 4.0], [1.0, 4.0]];
    let mut writer = SceneWriter::create(dir).unwrap();
    writer.write_frame(&frame, &[truth], DepthEncoding::MILLIMETRES, DepthRange::KINECT_V2).unwrap();
    writer.finish().unwrap();
}

#[test]
fn scene_files_survive_mutation() {
    let dir = tempfile::tempdir().unwrap();
    tiny_scene(dir.path());
    for (seed, file) in [(10, "scene_camera.json"), (11, "scene_gt.json")] {
        let path = dir.path().join(file);
        let original = std::fs::read(&path).unwrap();
        survive(file, file, &original, seed, |mutant| {
            std::fs::write(&path, mutant).unwrap();
            let scene = Scene::open(dir.path()).map_err(|e| e.to_string())?;
            (0..scene.len()).try_for_each(|i| scene.frame(i).map(drop)).map_err(|e| e.to_string())
        });
        std::fs::write(&path, original).unwrap();
    }
}

#[test]
fn cell_files_survive_mutation() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cell.toml");
    let camera = sightline_geometry::PinholeCamera::new(640, 480, 525.0, 525.0, 319.5, 239.5);
    let cell = Cell {
        name: "bench-1".into(),
        pose_format: sightline_geometry::PoseFormat::Abb,
        base_from_camera: sightline_geometry::RigidTransform::from_translation(sightline_geometry::Vector3::new(
            0.5, 0.0, 1.2,
        )),
        calibration_rms_m: Some(0.0012),
        rig: Some(CameraRig::registered(camera)),
    };
    cell.save(&path).unwrap();
    let original = std::fs::read(&path).unwrap();
    survive("cell file", "cell.toml", &original, 20, |mutant| {
        std::fs::write(&path, mutant).unwrap();
        Cell::load(&path).map(drop).map_err(|e| e.to_string())
    });
}

#[test]
fn layouts_survive_mutation() {
    let csv = "id,x_m,y_m,shape,width_m,height_m\n1,0.1,0.1,rectangle,0.08,0.06\n2,0.3,0.12,circle,0.07,0.07\n";
    survive("csv layout", "layout.csv", csv.as_bytes(), 30, |mutant| {
        let text = String::from_utf8_lossy(mutant);
        Layout::from_csv_str(&text, "layout.csv").map(drop).map_err(|e| e.to_string())
    });
    let json = r#"{"parts": [{"id": 3, "x_m": 0.5, "y_m": 0.25, "shape": "rect", "width_m": 0.1, "height_m": 0.2},
        {"id": 4, "x_m": 0.2, "y_m": 0.25, "shape": "circle", "width_m": 0.08, "height_m": 0.08}]}"#;
    survive("json layout", "layout.json", json.as_bytes(), 31, |mutant| {
        let text = String::from_utf8_lossy(mutant);
        Layout::from_json_str(&text, "layout.json").map(drop).map_err(|e| e.to_string())
    });
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("layout.dxf");
    let mut drawing = dxf::Drawing::new();
    // LWPOLYLINE exists from R14 on; the crate's default (R12) drops it on saving.
    drawing.header.version = dxf::enums::AcadVersion::R2000;
    drawing.header.default_drawing_units = dxf::enums::Units::Millimeters;
    let square = |x: f64, y: f64, side: f64| {
        let mut polyline = dxf::entities::LwPolyline::default();
        for (dx, dy) in [(0.0, 0.0), (side, 0.0), (side, side), (0.0, side)] {
            polyline.vertices.push(dxf::LwPolylineVertex { x: x + dx, y: y + dy, ..Default::default() });
        }
        polyline.set_is_closed(true);
        dxf::entities::Entity::new(dxf::entities::EntityType::LwPolyline(polyline))
    };
    drawing.add_entity(square(0.0, 0.0, 600.0));
    drawing.add_entity(square(100.0, 100.0, 80.0));
    drawing.add_entity(square(300.0, 100.0, 60.0));
    drawing.save_file(&path).unwrap();
    let original = std::fs::read(&path).unwrap();
    survive("dxf layout", "layout.dxf", &original, 32, |mutant| {
        std::fs::write(&path, mutant).unwrap();
        Layout::load(&path).map(drop).map_err(|e| e.to_string())
    });
}

#[test]
fn catalogs_survive_mutation() {
    let dir = tempfile::tempdir().unwrap();
    let config = LabwareConfig::default();
    let mut catalog = Catalog::new();
    let image = sightline_marks::mark_image(sightline_marks::MarkKind::Lid, 3, 4.0);
    catalog.teach(MarkClass::Labware, 3, &image, [60.0, 60.0], &config.preprocess, &config.teach).unwrap();
    catalog.save(dir.path()).unwrap();
    let path = dir.path().join("catalog.json");
    let original = std::fs::read(&path).unwrap();
    // Errors name the file they are about, in the catalog's folder.
    let folder = dir.path().display().to_string();
    survive("catalog", &folder, &original, 40, |mutant| {
        std::fs::write(&path, mutant).unwrap();
        Catalog::load(dir.path()).map(drop).map_err(|e| e.to_string())
    });
}
