//! The sheet application on analytic synthetic sheets (Kinect v1 noise, seeded).

use sightline_geometry::{DepthImage, RigidTransform};
use sightline_tasks::sheet::synth::{SynthPart, SynthSheet};
use sightline_tasks::sheet::{
    Layout, Part, PartShape, PartState, SheetAnalyzer, SheetConfig, SheetEvalConfig, analyze_sheet, annotate_depth,
    evaluate_sheet, format_evaluation,
};
use sightline_tasks::{Locator, TargetQuery, TaskError};

fn part(id: u32, x: f64, y: f64, size: f64) -> Part {
    Part { id, x_m: x, y_m: y, shape: PartShape::Rectangle, width_m: size, height_m: size, outline_m: Vec::new() }
}

fn synth(part: Part, state: PartState, tilt: f64, dir: f64) -> SynthPart {
    SynthPart { part, state, tilt_deg: tilt, tilt_direction_deg: dir }
}

#[test]
fn table1_tilts_are_recovered_within_target() {
    let sheet = SynthSheet::table1(0.2).unwrap();
    let layout = sheet.layout().unwrap();
    let frames = sheet.frames(11, 0, 3).unwrap();
    let report = analyze_sheet(&frames, &layout, &SheetConfig::default()).unwrap();
    for (truth, result) in sheet.parts.iter().zip(&report.parts) {
        assert_eq!(result.state, PartState::Tilted, "{}", result.reason);
        let tilt = result.tilt_deg.unwrap();
        assert!((tilt - truth.tilt_deg).abs() <= 1.0, "part {}: {tilt:.2}° vs {}°", truth.part.id, truth.tilt_deg);
        // Direction of tilt from the normal's projection.
        let dir = result.tilt_direction_deg.unwrap();
        let diff = (dir - truth.tilt_direction_deg).rem_euclid(360.0);
        assert!(
            diff.min(360.0 - diff) < 5.0,
            "part {}: direction {dir:.1}° vs {}",
            truth.part.id,
            truth.tilt_direction_deg
        );
        assert!(result.pickable && result.pose.is_some() && result.approach_pose.is_some());
    }
}

#[test]
fn exact_depth_gives_exact_tilt_and_an_eq4_tool_frame() {
    let mut sheet = SynthSheet::table1(0.2).unwrap();
    sheet.noise.enabled = false;
    let layout = sheet.layout().unwrap();
    let frames = sheet.frames(0, 0, 1).unwrap();
    // Exact depth: a tight inlier band (the default follows Kinect noise and would admit the
    // slat tips that hide bits of the part's sunken half).
    let config = SheetConfig { ransac_threshold_m: Some(0.001), ..SheetConfig::default() };
    let report = analyze_sheet(&frames, &layout, &config).unwrap();
    for (truth, result) in sheet.parts.iter().zip(&report.parts) {
        assert!((result.tilt_deg.unwrap() - truth.tilt_deg).abs() < 0.05, "{}", result.reason);
        let pose = result.pose.unwrap();
        let r = pose.rotation_matrix();
        let z_n = r.column(2).into_owned();
        let n = result.normal.unwrap();
        assert!((z_n - nalgebra::Vector3::from(n)).norm() < 1e-9);
        // Eq. 4: y_n = z_n × x_w (normalized); Eq. 5: x_n = y_n × z_n.
        let y_n = z_n.cross(&nalgebra::Vector3::x()).normalize();
        assert!((r.column(1) - y_n).norm() < 1e-9);
        assert!((r.column(0) - y_n.cross(&z_n)).norm() < 1e-9);
        // Approach pose out along the normal.
        let approach = result.approach_pose.unwrap();
        assert!(((approach.translation() - pose.translation()) - 0.1 * z_n).norm() < 1e-9);
        // Pose at the part centre on its plane (the tilt pivots about the centre).
        assert!((pose.translation() - nalgebra::Vector3::new(truth.part.x_m, truth.part.y_m, 0.0)).norm() < 0.003);
    }
}

fn mixed_sheet() -> SynthSheet {
    let parts = vec![
        synth(part(1, -0.22, -0.11, 0.12), PartState::Aligned, 0.0, 0.0),
        synth(part(2, 0.0, -0.11, 0.12), PartState::Tilted, 15.0, 30.0),
        synth(part(3, 0.22, -0.11, 0.12), PartState::Fallen, 5.0, 0.0),
        synth(part(4, -0.22, 0.11, 0.12), PartState::Absent, 0.0, 0.0),
        synth(part(5, 0.0, 0.11, 0.12), PartState::Aligned, 1.0, 90.0),
        synth(part(6, 0.22, 0.11, 0.12), PartState::Fallen, 12.0, 120.0),
    ];
    let eye = nalgebra::Point3::new(0.0, -0.3, 1.2);
    let base_from_camera = RigidTransform::look_at(eye, nalgebra::Point3::origin(), nalgebra::Vector3::y()).unwrap();
    SynthSheet::new(sightline_tasks::sheet::synth::kinect_v1_camera(), base_from_camera, parts)
}

#[test]
fn fallen_and_absent_parts_are_never_pickable() {
    let sheet = mixed_sheet();
    let layout = sheet.layout().unwrap();
    let frames = sheet.frames(5, 0, 3).unwrap();
    let report = analyze_sheet(&frames, &layout, &SheetConfig::default()).unwrap();
    for (truth, result) in sheet.parts.iter().zip(&report.parts) {
        assert_eq!(result.state, truth.state, "part {}: {}", truth.part.id, result.reason);
        assert_eq!(result.pickable, truth.state.pickable());
        if !result.pickable {
            assert!(result.pose.is_none());
        }
        assert!(!result.reason.is_empty());
    }
    // The common report and its JSON.
    let common = report.to_report();
    assert_eq!(common.targets.len(), 6);
    assert!(!common.target("part", 3).unwrap().actionable);
    let json = serde_json::to_string(&report).unwrap();
    assert!(json.contains("\"fallen\"") && json.contains("tilt_deg"));
    let table = report.to_table();
    assert!(table.contains("absent") && table.contains("tilted"), "{table}");
    // Fig. 6b picture: the circles are drawn in the state colours.
    let picture = annotate_depth(&report, &sheet.base_from_camera);
    let has = |c: image::Rgb<u8>| picture.pixels().any(|p| *p == c);
    assert!(has(sightline_tasks::annotate::GREEN) && has(sightline_tasks::annotate::ORANGE));
    assert!(has(sightline_tasks::annotate::RED));
}

#[test]
fn a_part_outside_the_view_is_not_visible() {
    let mut sheet = mixed_sheet();
    sheet.parts.push(synth(part(7, 3.0, 0.0, 0.12), PartState::Aligned, 0.0, 0.0));
    let mut layout = sheet.layout().unwrap();
    layout.parts.push(part(8, 0.0, -5.0, 0.12));
    let frames = sheet.frames(1, 0, 1).unwrap();
    let roi = sightline_tasks::sheet::Roi { min_m: [-6.0, -6.0, -0.25], max_m: [6.0, 6.0, 0.25] };
    let config = SheetConfig { roi: Some(roi), ..SheetConfig::default() };
    let report = analyze_sheet(&frames, &layout, &config).unwrap();
    for id in [7, 8] {
        let p = report.part(id).unwrap();
        assert_eq!(p.state, PartState::NotVisible, "{}", p.reason);
        assert!(!p.pickable);
    }
}

#[test]
fn locator_answers_by_kind_and_id() {
    let sheet = mixed_sheet();
    let locator = sightline_tasks::sheet::SheetLocator::new(sheet.layout().unwrap(), SheetConfig::default()).unwrap();
    let frame = sheet.frames(2, 0, 1).unwrap().remove(0);
    assert_eq!(locator.name(), "sheet");
    let one = locator.locate(&frame, &TargetQuery::One { kind: "part".into(), id: 2 }).unwrap();
    assert_eq!(one.targets.len(), 1);
    assert_eq!(one.targets[0].state, "tilted");
    assert!(matches!(
        locator.locate(&frame, &TargetQuery::One { kind: "part".into(), id: 99 }),
        Err(TaskError::UnknownId { id: 99, .. })
    ));
    assert!(matches!(locator.locate(&frame, &TargetQuery::Kind("labware".into())), Err(TaskError::UnknownKind { .. })));
}

#[test]
fn a_depth_frame_of_the_wrong_size_is_a_clear_error() {
    let sheet = mixed_sheet();
    let layout = sheet.layout().unwrap();
    let mut frames = sheet.frames(1, 0, 2).unwrap();
    frames[1].index = 41;
    frames[1].depth = Some(DepthImage::new(320, 240, vec![1.0; 320 * 240]).unwrap());
    let err = analyze_sheet(&frames, &layout, &SheetConfig::default()).unwrap_err().to_string();
    assert!(err.contains("frame 41") && err.contains("320x240") && err.contains("640x480"), "{err}");
    let analyzer = SheetAnalyzer::new(&sheet.camera, sheet.base_from_camera, &layout, &SheetConfig::default()).unwrap();
    let err = analyzer.analyze(&DepthImage::new(2, 2, vec![1.0; 4]).unwrap()).unwrap_err().to_string();
    assert!(err.contains("2x2"), "{err}");
}

#[test]
fn evaluation_meets_the_targets_on_a_small_run() {
    let config = SheetEvalConfig { sheets: 2, ..SheetEvalConfig::default() };
    let evaluation = evaluate_sheet(&config).unwrap();
    let text = format_evaluation(&evaluation);
    assert!(evaluation.max_tilt_error_deg <= 1.0, "{text}");
    assert!(evaluation.max_sigma_deg <= 0.5, "{text}");
    assert_eq!(evaluation.classification_accuracy, 1.0, "{text}");
    assert_eq!(evaluation.unsafe_picks, 0);
    assert_eq!(evaluation.parts, 40);
    let json = serde_json::to_value(&evaluation).unwrap();
    for key in ["max_tilt_error_deg", "max_sigma_deg", "classification_accuracy", "parts"] {
        assert!(json.get(key).is_some(), "{key}");
    }
    assert!(text.contains("19.3"), "paper figures beside ours: {text}");
}

#[test]
fn layouts_round_trip_through_csv() {
    let sheet = mixed_sheet();
    let layout = sheet.layout().unwrap();
    let back = Layout::from_csv_str(&layout.to_csv(), "x.csv").unwrap();
    assert_eq!(back.parts, layout.parts);
}

/// `cargo test -p sightline-tasks --test sheet -- --ignored --nocapture` prints the full evaluation.
#[test]
#[ignore]
fn full_evaluation_prints_table() {
    let evaluation = evaluate_sheet(&SheetEvalConfig::default()).unwrap();
    println!("{}", format_evaluation(&evaluation));
    println!(
        "{}",
        serde_json::to_string_pretty(&serde_json::json!({
            "max_tilt_error_deg": evaluation.max_tilt_error_deg,
            "max_sigma_deg": evaluation.max_sigma_deg,
            "classification_accuracy": evaluation.classification_accuracy,
            "parts": evaluation.parts,
        }))
        .unwrap()
    );
    assert!(evaluation.parts >= 200);
}
