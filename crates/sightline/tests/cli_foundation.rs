//! The foundation subcommands run as a user runs them: `calibrate`, `info`, `cloud`, `plane`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn sightline(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sightline")).args(args).output().unwrap()
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[test]
fn calibrate_recovers_the_shipped_transform() {
    let pairs = repo().join("examples/calibration/pairs.csv");
    let output = sightline(&["calibrate", "--pairs", pairs.to_str().unwrap(), "--json"]);
    assert!(output.status.success(), "{}", stderr(&output));
    let fit: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(repo().join("examples/calibration/truth.json")).unwrap())
            .unwrap();
    for i in 0..9 {
        let (a, b) = (fit["rotation"][i].as_f64().unwrap(), truth["rotation"][i].as_f64().unwrap());
        assert!((a - b).abs() < 2e-3, "rotation[{i}] {a} vs {b}");
    }
    for i in 0..3 {
        let (a, b) = (fit["translation"][i].as_f64().unwrap(), truth["translation"][i].as_f64().unwrap());
        assert!((a - b).abs() < 1.5e-3, "translation[{i}] {a} vs {b}");
    }
    // 0.4 mm per coordinate noise: the residual RMS is near sqrt(3)·0.4 mm.
    let rms = fit["rms_m"].as_f64().unwrap();
    assert!((0.0003..0.0012).contains(&rms), "rms {rms}");
}

#[test]
fn calibrate_refuses_and_names_bad_input() {
    let pairs = repo().join("examples/calibration/pairs.csv");
    let refused = sightline(&["calibrate", "--pairs", pairs.to_str().unwrap(), "--max-rms-mm", "0.1"]);
    assert_eq!(refused.status.code(), Some(1));
    assert!(stderr(&refused).contains("calibration refused"), "{}", stderr(&refused));

    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "camera_x,camera_y,camera_z,base_x,base_y,base_z\n1,2,3,4,5,6\n1,2,x,4,5,6\n").unwrap();
    let output = sightline(&["calibrate", "--pairs", bad.to_str().unwrap()]);
    let message = stderr(&output);
    assert_eq!(output.status.code(), Some(1));
    assert!(message.contains("line 3") && message.contains("camera_z"), "{message}");
    assert_eq!(message.trim().lines().count(), 1, "one clear line: {message}");

    std::fs::write(&bad, "x,y,z\n1,2,3\n").unwrap();
    let message = stderr(&sightline(&["calibrate", "--pairs", bad.to_str().unwrap()]));
    assert!(message.contains("camera_x"), "{message}");

    std::fs::write(&bad, "camera_x,camera_y,camera_z,base_x,base_y,base_z\n0,0,1,0,0,1\n0,0,2,0,0,2\n").unwrap();
    let message = stderr(&sightline(&["calibrate", "--pairs", bad.to_str().unwrap()]));
    assert!(message.contains("at least 3"), "{message}");
}

/// Five pairs on a 0.4 m line, one 2 mm off it, with ±0.5 mm of noise: a small RMS, but the
/// rotation about the line rests on the noise. The calibration is refused and no cell file is
/// written; a tolerance that is not a positive number is refused too.
#[test]
fn calibrate_refuses_pairs_nearly_on_a_line() {
    let dir = tempfile::tempdir().unwrap();
    let pairs = dir.path().join("line.csv");
    let noise = [[0.4, -0.3, 0.5], [-0.5, 0.2, -0.1], [0.1, 0.5, -0.4], [-0.2, -0.5, 0.3], [0.3, 0.1, -0.5]];
    let mut csv = String::from("camera_x,camera_y,camera_z,base_x,base_y,base_z\n");
    for (i, n) in noise.iter().enumerate() {
        let (x, y, z) = (0.1 * i as f64, if i == 2 { 0.002 } else { 0.0 }, 1.0);
        // base = a quarter turn about z, then 0.5 m along x, measured with the noise (mm).
        let base = [0.5 - y + n[0] * 1e-3, x + n[1] * 1e-3, z + n[2] * 1e-3];
        csv.push_str(&format!("{x},{y},{z},{},{},{}\n", base[0], base[1], base[2]));
    }
    std::fs::write(&pairs, csv).unwrap();
    let cell = dir.path().join("cell.toml");
    let output = sightline(&["calibrate", "--pairs", pairs.to_str().unwrap(), "--out", cell.to_str().unwrap()]);
    let message = stderr(&output);
    assert_eq!(output.status.code(), Some(1), "{message}");
    assert!(message.contains("calibration refused") && message.contains("nearly on a line"), "{message}");
    assert!(!cell.exists(), "no cell file from a refused calibration");
    let output = sightline(&["calibrate", "--pairs", pairs.to_str().unwrap(), "--max-rms-mm", "nan"]);
    assert!(stderr(&output).contains("--max-rms-mm NaN must be a positive number"), "{}", stderr(&output));
    // The shipped pairs spread in 3D: their rotation is certain to well under the tolerance.
    let shipped = repo().join("examples/calibration/pairs.csv");
    let output = sightline(&["calibrate", "--pairs", shipped.to_str().unwrap(), "--json"]);
    let fit: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let uncertainty = fit["rotation_uncertainty_deg"].as_f64().unwrap();
    assert!(uncertainty > 0.0 && uncertainty < 0.2, "{fit}");
}

/// Teaching an id the catalog has already is refused unless asked to replace it.
#[test]
fn teach_refuses_to_replace_a_mark_silently() {
    let dir = tempfile::tempdir().unwrap();
    let image = dir.path().join("lid3.png");
    let catalog = dir.path().join("catalog");
    let output = sightline(&[
        "teach",
        "render",
        "--kind",
        "lid",
        "--id",
        "3",
        "--px-per-mm",
        "4",
        "--out",
        image.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let teach = |extra: &[&str]| {
        let mut args = vec!["teach", "mark", "--id", "3", "--kind", "labware", "--size-mm", "90x60"];
        args.extend(["--image", image.to_str().unwrap(), "--out", catalog.to_str().unwrap()]);
        args.extend(extra);
        sightline(&args)
    };
    assert!(teach(&[]).status.success());
    let again = teach(&[]);
    assert_eq!(again.status.code(), Some(1));
    assert!(stderr(&again).contains("labware 3 already") && stderr(&again).contains("--replace"), "{}", stderr(&again));
    let replaced = teach(&["--replace"]);
    assert!(replaced.status.success(), "{}", stderr(&replaced));
}

#[test]
fn missing_scene_is_one_clear_line() {
    let output = sightline(&["info", "/nonexistent/scene"]);
    assert_eq!(output.status.code(), Some(1));
    assert!(stderr(&output).contains("/nonexistent/scene"), "{}", stderr(&output));
}

/// A scene of one frame: a camera 1.2 m above a floor (base z = 0), tilted 20°, seeing the floor.
fn floor_scene(dir: &Path) {
    use sightline_geometry::depth::DepthRange;
    use sightline_geometry::{DepthEncoding, DepthImage, PinholeCamera, Plane, Point3, Ray, RigidTransform, Vector3};
    let camera = PinholeCamera::new(160, 120, 130.0, 130.0, 79.5, 59.5);
    let base_from_camera =
        RigidTransform::look_at(Point3::new(0.0, 0.0, 1.2), Point3::new(1.2, 0.3, 0.0), Vector3::z()).unwrap();
    let floor = Plane::from_point_normal(&Point3::origin(), &Vector3::z()).unwrap();
    let camera_from_base = base_from_camera.inverse();
    let depth: Vec<f32> = (0..120)
        .flat_map(|v| (0..160).map(move |u| (u, v)))
        .map(|(u, v)| {
            let ray = Ray::from_pixel(&camera, &base_from_camera, &sightline_geometry::Pixel::new(u as f64, v as f64));
            ray.intersect_plane(&floor).map_or(f32::NAN, |p| (camera_from_base * p).z as f32)
        })
        .collect();
    let frame = sightline_scene::Frame {
        index: 0,
        timestamp_s: 0.0,
        color: image::RgbImage::from_pixel(160, 120, image::Rgb([90, 90, 90])),
        depth: Some(DepthImage::new(160, 120, depth).unwrap()),
        rig: sightline_scene::CameraRig::registered(camera),
        base_from_camera,
    };
    let mut writer = sightline_scene::SceneWriter::create(dir).unwrap();
    writer.write_frame(&frame, &[], DepthEncoding::MILLIMETRES, DepthRange::ANY).unwrap();
    writer.finish().unwrap();
}

#[test]
fn plane_cloud_and_info_on_a_written_scene() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("floor");
    floor_scene(&scene);
    let scene = scene.to_str().unwrap();

    let output = sightline(&["plane", scene, "--threshold", "0.005"]);
    assert!(output.status.success(), "{}", stderr(&output));
    let plane: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let normal: Vec<f64> = (0..3).map(|i| plane["normal"][i].as_f64().unwrap()).collect();
    // The floor in the base frame: normal +z (towards the camera), d = 0 within millimetre rounding.
    assert!(normal[2] > 0.9999, "normal {normal:?}");
    assert!(plane["d"].as_f64().unwrap().abs() < 0.002, "{plane}");
    assert!(plane["inlier_fraction"].as_f64().unwrap() > 0.99, "{plane}");

    let ply = dir.path().join("floor.ply");
    let output = sightline(&["cloud", scene, "--out", ply.to_str().unwrap()]);
    assert!(output.status.success(), "{}", stderr(&output));
    let bytes = std::fs::read(&ply).unwrap();
    let header_end = bytes.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let header = String::from_utf8_lossy(&bytes[..header_end]);
    let count: usize = header.lines().find_map(|l| l.strip_prefix("element vertex ")).unwrap().parse().unwrap();
    assert_eq!(bytes.len() - header_end, count * 15);
    // Every point lies on the floor (base z ≈ 0).
    for vertex in bytes[header_end..].chunks_exact(15).step_by(97) {
        let z = f32::from_le_bytes(vertex[8..12].try_into().unwrap());
        assert!(z.abs() < 0.003, "z = {z}");
    }

    let output = sightline(&["info", scene]);
    assert!(output.status.success(), "{}", stderr(&output));
    assert!(String::from_utf8_lossy(&output.stdout).contains("frames      1"));
    let output = sightline(&["plane", scene, "--frame", "3"]);
    assert!(stderr(&output).contains("no frame 3"), "{}", stderr(&output));
}

/// The error line of a run that must fail.
fn refusal(args: &[&str]) -> String {
    let output = sightline(args);
    assert!(!output.status.success(), "{args:?} succeeded");
    let text = stderr(&output);
    assert_eq!(text.lines().count(), 1, "{text}");
    text
}

#[test]
fn settings_and_files_that_cannot_work_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("floor");
    floor_scene(&scene);
    let scene_arg = scene.to_str().unwrap();
    for (flag, value, named) in
        [("--max-iterations", "0", "max_iterations"), ("--threshold", "inf", "inlier_threshold")]
    {
        let error = refusal(&["plane", scene_arg, flag, value]);
        assert!(error.contains(named), "{error}");
    }
    #[cfg(target_os = "linux")]
    {
        let error = refusal(&["cloud", scene_arg, "--out", "/dev/full"]);
        assert!(error.contains("/dev/full"), "{error}");
    }
    let png = dir.path().join("mark.png");
    let error = refusal(&[
        "teach",
        "render",
        "--kind",
        "lid",
        "--id",
        "3",
        "--px-per-mm",
        "1000",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(error.contains("--px-per-mm 1000") && !png.exists(), "{error}");

    // A folder where the colour image should be is named as such, once.
    let color = scene.join("rgb/000000.png");
    std::fs::remove_file(&color).unwrap();
    std::fs::create_dir(&color).unwrap();
    let error = refusal(&["cloud", scene_arg, "--out", dir.path().join("x.ply").to_str().unwrap()]);
    assert!(error.contains("rgb/000000.png") && error.contains("a folder, not a file"), "{error}");
    std::fs::remove_dir(&color).unwrap();
    let error = refusal(&["plane", scene_arg]);
    assert!(error.contains("rgb/000000.jpg: missing") && error.matches("missing").count() == 1, "{error}");
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(&color, &color).unwrap();
        let error = refusal(&["plane", scene_arg]);
        assert!(error.contains("rgb/000000.png") && !error.contains(".jpg"), "{error}");
    }

    // Numbers no sensor has, in the scene file, are named with their frame.
    let camera_json = scene.join("scene_camera.json");
    let text = std::fs::read_to_string(&camera_json).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
    json["000000"]["depth_range"] = serde_json::json!({"min_m": 3.0, "max_m": 1.0});
    std::fs::write(&camera_json, json.to_string()).unwrap();
    let error = refusal(&["info", scene_arg]);
    assert!(error.contains("frame 000000") && error.contains("depth_range"), "{error}");
}
