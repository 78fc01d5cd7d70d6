//! Scenes written by `SceneWriter` read back identically; broken scenes give errors naming the
//! file and the problem.

use sightline_geometry::depth::DepthRange;
use sightline_geometry::{DepthEncoding, DepthImage, PinholeCamera, RigidTransform, Vector3};
use sightline_scene::{CameraRig, Cell, Frame, GtObject, Scene, SceneError, SceneWriter};

fn sample_frame(index: usize) -> Frame {
    let color_camera = PinholeCamera::new(32, 24, 30.0, 30.0, 15.5, 11.5);
    let depth_camera = PinholeCamera::new(16, 12, 15.0, 15.0, 7.5, 5.5);
    let mut depth: Vec<f32> = (0..16 * 12).map(|i| 0.8 + 0.01 * i as f32).collect();
    depth[3] = f32::NAN;
    Frame {
        index,
        timestamp_s: index as f64 * 0.1,
        color: image::RgbImage::from_fn(32, 24, |x, y| image::Rgb([x as u8 * 7, y as u8 * 9, 100])),
        depth: Some(DepthImage::new(16, 12, depth).unwrap()),
        rig: CameraRig {
            color: color_camera,
            depth: Some(depth_camera),
            color_from_depth: RigidTransform::from_translation(Vector3::new(0.05, 0.0, 0.0)),
        },
        base_from_camera: RigidTransform::from_translation(Vector3::new(0.1, 0.2, 1.5)),
    }
}

fn write_scene(dir: &std::path::Path) -> Vec<GtObject> {
    let mut writer = SceneWriter::create(dir).unwrap();
    let mut gt = GtObject::new(8, "labware_mark", RigidTransform::identity());
    gt.corners_px = vec![[1.0, 2.0], [3.0, 2.0], [3.0, 4.0], [1.0, 4.0]];
    gt.points_of_interest.insert("mark_centre".into(), [0.1, 0.2, 0.3]);
    for i in 0..2 {
        writer
            .write_frame(&sample_frame(i), std::slice::from_ref(&gt), DepthEncoding::MILLIMETRES, DepthRange::ANY)
            .unwrap();
    }
    writer.finish().unwrap();
    vec![gt]
}

#[test]
fn written_scene_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let gt = write_scene(dir.path());
    let scene = Scene::open(dir.path()).unwrap();
    assert_eq!(scene.len(), 2);
    let frame = scene.frame(1).unwrap();
    let original = sample_frame(1);
    assert_eq!(frame.color, original.color);
    assert_eq!(frame.rig, original.rig);
    assert_eq!(frame.base_from_camera.translation(), original.base_from_camera.translation());
    let (a, b) = (frame.depth.unwrap(), original.depth.unwrap());
    for (x, y) in a.as_slice().iter().zip(b.as_slice()) {
        assert!((x.is_nan() && y.is_nan()) || (x - y).abs() <= 0.0005, "{x} vs {y}");
    }
    assert_eq!(scene.ground_truth(1).unwrap(), gt.as_slice());
    assert!(matches!(scene.frame(2), Err(SceneError::NoSuchFrame { index: 2, count: 2, .. })));
}

#[test]
fn broken_scenes_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    write_scene(dir.path());
    // Corrupt PNG.
    std::fs::write(dir.path().join("rgb/000000.png"), b"not a png").unwrap();
    let error = Scene::open(dir.path()).unwrap().frame(0).unwrap_err().to_string();
    assert!(error.contains("rgb/000000.png"), "{error}");
    // Depth of the wrong size.
    image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::new(10, 10).save(dir.path().join("depth/000001.png")).unwrap();
    let error = Scene::open(dir.path()).unwrap().frame(1).unwrap_err().to_string();
    assert!(error.contains("depth/000001.png") && error.contains("10x10"), "{error}");
    // An 8-bit depth PNG.
    image::GrayImage::new(16, 12).save(dir.path().join("depth/000001.png")).unwrap();
    let error = Scene::open(dir.path()).unwrap().frame(1).unwrap_err().to_string();
    assert!(error.contains("16-bit"), "{error}");
    // Unknown key.
    let path = dir.path().join("scene_camera.json");
    let text = std::fs::read_to_string(&path).unwrap().replacen("\"depth_scale\"", "\"depht_scale\"", 1);
    std::fs::write(&path, text).unwrap();
    let error = Scene::open(dir.path()).unwrap_err().to_string();
    assert!(error.contains("scene_camera.json") && error.contains("depht_scale"), "{error}");
    // Missing folder.
    let error = Scene::open(dir.path().join("nope")).unwrap_err().to_string();
    assert!(error.contains("scene_camera.json") && error.contains("missing"), "{error}");
}

#[test]
fn cell_file_round_trips_and_rejects_unknown_keys() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cell.toml");
    let cell = Cell {
        name: "bench-1".into(),
        pose_format: sightline_geometry::PoseFormat::Kuka,
        base_from_camera: RigidTransform::from_translation(Vector3::new(0.5, 0.0, 1.2)),
        calibration_rms_m: Some(0.0012),
        rig: Some(CameraRig::registered(PinholeCamera::new(640, 480, 525.0, 525.0, 319.5, 239.5))),
    };
    cell.save(&path).unwrap();
    assert_eq!(Cell::load(&path).unwrap(), cell);
    std::fs::write(&path, std::fs::read_to_string(&path).unwrap() + "\nfavourite_colour = \"blue\"\n").unwrap();
    let error = Cell::load(&path).unwrap_err().to_string();
    assert!(error.contains("cell.toml") && error.contains("favourite_colour"), "{error}");
}

#[test]
fn tum_folder_associates_and_reads() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    std::fs::create_dir_all(p.join("rgb")).unwrap();
    std::fs::create_dir_all(p.join("depth")).unwrap();
    image::RgbImage::new(8, 6).save(p.join("rgb/1.000.png")).unwrap();
    image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_pixel(8, 6, image::Luma([10000]))
        .save(p.join("depth/1.010.png"))
        .unwrap();
    std::fs::write(p.join("rgb.txt"), "# color\n1.000 rgb/1.000.png\n5.000 rgb/missing.png\n").unwrap();
    std::fs::write(p.join("depth.txt"), "# depth\n1.010 depth/1.010.png\n").unwrap();
    std::fs::write(p.join("groundtruth.txt"), "1.0 0.1 0.2 0.3 0 0 0 1\n").unwrap();
    let sequence = sightline_scene::TumSequence::open(p, PinholeCamera::new(8, 6, 5.0, 5.0, 3.5, 2.5)).unwrap();
    assert_eq!(sequence.len(), 1, "5.000 has no depth within 20 ms");
    let frame = sequence.frame(0).unwrap();
    assert_eq!(frame.depth.unwrap().get(3, 3), Some(2.0));
    assert!((frame.base_from_camera.translation() - Vector3::new(0.1, 0.2, 0.3)).norm() < 1e-12);
}
