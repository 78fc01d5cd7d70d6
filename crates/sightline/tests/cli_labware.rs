//! The labware commands as a newcomer runs them: a folder of mark images taught with
//! `teach marks`, then `locate` on a plain photo (no scene folder, no depth), with no picture
//! written unless asked and a reason that says what the detector saw when nothing is found.

use std::path::Path;
use std::process::{Command, Output};

fn sightline(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sightline")).current_dir(dir).args(args).output().unwrap()
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// Renders the project's lid design `id` (90×60 mm) at `px_per_mm` into `path`.
fn render_lid(dir: &Path, id: u32, px_per_mm: f64, path: &Path) {
    let px = px_per_mm.to_string();
    let id = id.to_string();
    let args = ["teach", "render", "--kind", "lid", "--id", &id, "--px-per-mm", &px, "--out", path.to_str().unwrap()];
    let output = sightline(dir, &args);
    assert!(output.status.success(), "{}", stderr(&output));
}

/// Teaches lid 3 from its file name and lid 5 from `marks.csv`; returns the catalog folder.
fn teach_folder(dir: &Path) -> std::path::PathBuf {
    let marks = dir.join("marks");
    std::fs::create_dir(&marks).unwrap();
    render_lid(dir, 3, 2.5, &marks.join("labware_3_90x60mm.png"));
    render_lid(dir, 5, 2.5, &marks.join("lid five.png"));
    std::fs::write(marks.join("marks.csv"), "file,kind,id,width_mm,height_mm\nlid five.png,labware,5,90,60\n").unwrap();
    let catalog = dir.join("catalog");
    let output = sightline(dir, &["teach", "marks", marks.to_str().unwrap(), "--out", catalog.to_str().unwrap()]);
    assert!(output.status.success(), "{}", stderr(&output));
    let text = String::from_utf8_lossy(&output.stdout);
    assert!(text.contains("taught 2 marks"), "{text}");
    catalog
}

#[test]
fn a_folder_taught_then_a_plain_photo_located_in_pixels() {
    let dir = tempfile::tempdir().unwrap();
    let catalog = teach_folder(dir.path());
    // The photo: lid 3 at the taught resolution (1.25 px/mm; the area gate holds a mark within
    // [0.35, 2.5] times the taught area) pasted at (150, 100) on grey.
    let mark_path = dir.path().join("marks/labware_3_90x60mm.png");
    let rendered = image::open(&mark_path).unwrap().to_rgb8();
    let (rw, rh) = rendered.dimensions();
    let mark = image::imageops::resize(&rendered, rw / 2, rh / 2, image::imageops::FilterType::Triangle);
    let mut photo = image::RgbImage::from_pixel(640, 480, image::Rgb([128, 128, 128]));
    image::imageops::replace(&mut photo, &mark, 150, 100);
    let photo_path = dir.path().join("photo.png");
    photo.save(&photo_path).unwrap();

    let args = ["locate", photo_path.to_str().unwrap(), "--catalog", catalog.to_str().unwrap()];
    let output = sightline(dir.path(), &args);
    assert!(output.status.success(), "{}", stderr(&output));
    let report: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let target = |id: u64| {
        report["targets"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["id"] == id)
            .unwrap_or_else(|| panic!("{report}"))
            .clone()
    };
    let three = target(3);
    assert_eq!(three["state"], "no_depth", "{three}");
    // Corners of the pasted mark, pixel centres at integers: its edges at 149.5 … 374.5.
    let (w, h) = (f64::from(mark.width()), f64::from(mark.height()));
    let truth = [[149.5, 99.5], [149.5 + w, 99.5], [149.5 + w, 99.5 + h], [149.5, 99.5 + h]];
    let polygon = three["polygon_px"].as_array().unwrap();
    assert_eq!(polygon.len(), 4, "{three}");
    let mean_error: f64 = polygon
        .iter()
        .zip(truth)
        .map(|(p, t)| ((p[0].as_f64().unwrap() - t[0]).powi(2) + (p[1].as_f64().unwrap() - t[1]).powi(2)).sqrt())
        .sum::<f64>()
        / 4.0;
    assert!(mean_error < 2.0, "mean corner error {mean_error:.2} px: {three}");
    let five = target(5);
    assert_eq!(five["state"], "not_found", "{five}");
    assert!(five["reason"].as_str().unwrap().contains("keypoints in the 640x480 detection image"), "{five}");
    // No picture unless asked.
    let written: Vec<_> =
        std::fs::read_dir(dir.path()).unwrap().filter_map(|e| e.ok()).map(|e| e.file_name()).collect();
    assert!(!written.iter().any(|n| n.to_string_lossy().ends_with(".png") && n != "photo.png"), "{written:?}");
    // The paper's band from a TOML config: rows 0–89 hold no mark.
    let config = dir.path().join("band.toml");
    std::fs::write(&config, "surface = \"none\"\nroi_band_px = [0, 90]\n").unwrap();
    let output = sightline(dir.path(), &[&args[..], &["--config", config.to_str().unwrap()]].concat());
    assert!(output.status.success(), "{}", stderr(&output));
    let banded: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let three = banded["targets"].as_array().unwrap().iter().find(|t| t["id"] == 3).unwrap();
    assert_eq!(three["state"], "not_found", "{three}");
    assert!(three["reason"].as_str().unwrap().contains("(colour image, 640x90) is empty"), "{three}");
    let picture = dir.path().join("seen.png");
    let output = sightline(dir.path(), &[&args[..], &["--picture", picture.to_str().unwrap()]].concat());
    assert!(output.status.success() && picture.is_file(), "{}", stderr(&output));
}

#[test]
fn an_empty_detection_image_is_named_in_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let catalog = teach_folder(dir.path());
    let blank = dir.path().join("blank.png");
    image::RgbImage::new(320, 240).save(&blank).unwrap();
    let output = sightline(dir.path(), &["locate", blank.to_str().unwrap(), "--catalog", catalog.to_str().unwrap()]);
    assert!(output.status.success(), "{}", stderr(&output));
    let report: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    for t in report["targets"].as_array().unwrap() {
        let reason = t["reason"].as_str().unwrap();
        assert!(reason.contains("the detection image (colour image, 320x240) is empty"), "{reason}");
    }
}

#[test]
fn a_plain_photo_refuses_a_top_view_and_a_misnamed_mark_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let catalog = teach_folder(dir.path());
    let photo = dir.path().join("marks/labware_3_90x60mm.png");
    let args = ["locate", photo.to_str().unwrap(), "--catalog", catalog.to_str().unwrap(), "--surface", "config"];
    let output = sightline(dir.path(), &args);
    assert_eq!(output.status.code(), Some(1));
    assert!(stderr(&output).contains("plain photo"), "{}", stderr(&output));

    let marks = dir.path().join("bad");
    std::fs::create_dir(&marks).unwrap();
    std::fs::copy(&photo, marks.join("my mark.png")).unwrap();
    let output = sightline(dir.path(), &["teach", "marks", marks.to_str().unwrap(), "--out", "c"]);
    assert_eq!(output.status.code(), Some(1));
    assert!(
        stderr(&output).contains("my mark.png") && stderr(&output).contains("KIND_ID_WxHmm"),
        "{}",
        stderr(&output)
    );
}

/// The Oxford "Affine Covariant Regions" pairs (Mikolajczyk et al., IJCV 2005) from
/// `$SIGHTLINE_DATA/oxford_affine`: a crop of img1 taught through `teach marks` at its own
/// resolution (the name's size is the crop's pixels over the teach resolution, 1.25 px/mm), then
/// located in imgN with `locate` as a plain photo; the mark's corners against the crop's corners
/// mapped by the pair's homography: mean < 1 px on bikes (measured 0.400 px); graf's viewpoint
/// change measured 1.369 px, held to 1.5 px until the plain-photo path refines it (issue 21's
/// target is < 1 px for both).
#[test]
#[ignore = "needs SIGHTLINE_DATA"]
fn oxford_pairs_through_teach_marks_and_locate() {
    let data =
        std::path::PathBuf::from(std::env::var_os("SIGHTLINE_DATA").expect("SIGHTLINE_DATA")).join("oxford_affine");
    // (sequence folder, target image, homography file, scale of the folder's images against the H's)
    // (…, largest mean corner error, px)
    let pairs = [("bikes", "img2", "bikes/H1to2p", 1.0, 1.0), ("graf_halfres", "img2", "graf/H1to2p", 0.5, 1.5)];
    for (seq, target, h_file, scale, tolerance_px) in pairs {
        let dir = tempfile::tempdir().unwrap();
        let img1 = image::open(data.join(seq).join("img1.png")).unwrap().to_rgb8();
        let (w, h) = img1.dimensions();
        let (x0, y0, cw, ch) = (w * 3 / 10, h * 3 / 10, w * 2 / 5 / 5 * 5, h * 2 / 5 / 5 * 5);
        let crop = image::imageops::crop_imm(&img1, x0, y0, cw, ch).to_image();
        let marks = dir.path().join("marks");
        std::fs::create_dir(&marks).unwrap();
        let name = format!("labware_1_{}x{}mm.png", f64::from(cw) / 1.25, f64::from(ch) / 1.25);
        crop.save(marks.join(&name)).unwrap();
        let catalog = dir.path().join("catalog");
        let output =
            sightline(dir.path(), &["teach", "marks", marks.to_str().unwrap(), "--out", catalog.to_str().unwrap()]);
        assert!(output.status.success(), "{seq}: {}", stderr(&output));
        let photo = data.join(seq).join(format!("{target}.png"));
        let output =
            sightline(dir.path(), &["locate", photo.to_str().unwrap(), "--catalog", catalog.to_str().unwrap()]);
        assert!(output.status.success(), "{seq}: {}", stderr(&output));
        let report: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
        let mark = &report["targets"][0];
        assert_eq!(mark["state"], "no_depth", "{seq}: {mark}");

        let text = std::fs::read_to_string(data.join("H").join(h_file)).unwrap();
        let v: Vec<f64> = text.split_whitespace().map(|t| t.parse().unwrap()).collect();
        let truth = |x: f64, y: f64| {
            // H in the full-resolution pixels: H_half = S·H·S⁻¹.
            let (x, y) = (x / scale, y / scale);
            let d = v[6] * x + v[7] * y + v[8];
            [(v[0] * x + v[1] * y + v[2]) / d * scale, (v[3] * x + v[4] * y + v[5]) / d * scale]
        };
        // The mark's edges lie half a pixel outside its outer pixel centres.
        let (l, t) = (f64::from(x0) - 0.5, f64::from(y0) - 0.5);
        let (r, b) = (l + f64::from(cw), t + f64::from(ch));
        let expected = [truth(l, t), truth(r, t), truth(r, b), truth(l, b)];
        let polygon = mark["polygon_px"].as_array().unwrap();
        let mean_error = polygon
            .iter()
            .zip(expected)
            .map(|(p, e)| ((p[0].as_f64().unwrap() - e[0]).powi(2) + (p[1].as_f64().unwrap() - e[1]).powi(2)).sqrt())
            .sum::<f64>()
            / 4.0;
        println!("{seq} img1 -> {target}: mean corner error {mean_error:.3} px ({})", mark["reason"]);
        assert!(mean_error < tolerance_px, "{seq}: mean corner error {mean_error:.3} px: {mark}");
    }
}
