//! The sheet application on sightline-sim's `sheet` cell (Kinect v1 model, seeded).

use sightline_contract::{FrameWindow, Locator, TargetQuery, TaskError};
use sightline_eval::sheet::{
    HEDGE_MAX_TOP_SEEN, SheetEvalConfig, SheetScenario, confusion_scenarios, evaluate_sheet, format_evaluation,
    hedge_allowed, sim_shot, sim_shot_with, table1_scenario,
};
use sightline_geometry::DepthImage;
use sightline_tasks::sheet::{
    FrameMean, Layout, Part, PartResult, PartShape, PartState, SheetAnalyzer, SheetConfig, analyze_sheet, analyze_with,
    analyze_with_second_look, annotate_depth, temporal_median,
};

/// Two rows of three parts (rect, disc, L, …) at ~1.2 m, one of each state and a second aligned.
fn mixed_scenario() -> SheetScenario {
    use PartState::*;
    SheetScenario {
        name: "mixed".into(),
        seed: 7,
        sheet_size_m: [0.66, 0.44],
        grid: [3, 2],
        distance_m: 1.2,
        elevation_deg: 55.0,
        azimuth_deg: 10.0,
        states: vec![Aligned, Tilted, Fallen, Absent, Aligned, Tilted],
        tilts_deg: vec![0.0, 15.0, 0.0, 0.0, 0.0, 24.0],
        tilt_axis_deg: 60.0,
    }
}

fn truth_state(shot: &sightline_eval::sheet::SheetShot, id: u32) -> PartState {
    let gt = shot.truth.iter().find(|g| g.obj_id == id).unwrap();
    PartState::parse(gt.state.as_deref().unwrap()).unwrap()
}

#[test]
fn exact_depth_gives_exact_tilt_and_an_eq4_tool_frame() {
    let scenario = table1_scenario(2);
    let shot = sim_shot_with(&scenario, 0, 1, &[("depth_model", "ideal"), ("raw_depth", "false")]).unwrap();
    // Exact depth: a tight inlier band (the default follows Kinect noise and would admit the
    // slat tips that show through the gap along the part's sunken edge).
    let config = SheetConfig { ransac_threshold_m: Some(0.001), ..SheetConfig::default() };
    let report = analyze_sheet(&FrameWindow::from_slice(&shot.frames).unwrap(), &shot.layout, &config).unwrap();
    for result in &report.parts {
        let gt = shot.truth.iter().find(|g| g.obj_id == result.id).unwrap();
        let tilt = result.tilt_deg.unwrap();
        assert!(
            (tilt - gt.tilt_deg.unwrap()).abs() < 0.1,
            "part {}: {tilt}° vs {:?}: {}",
            result.id,
            gt.tilt_deg,
            result.reason
        );
        let pose = result.pose.unwrap();
        let r = pose.rotation_matrix();
        let z_n = r.column(2).into_owned();
        let n = result.normal.unwrap();
        assert!((z_n - nalgebra::Vector3::from(n)).norm() < 1e-9);
        // The part normal is the ground truth's z axis (the part is a rotated plate).
        let gt_z = gt.base_from_object.rotation_matrix().column(2).into_owned();
        assert!(z_n.dot(&gt_z) > (0.1f64).to_radians().cos(), "part {}", result.id);
        // Eq. 4: y_n = z_n × x_w (normalized); Eq. 5: x_n = y_n × z_n.
        let y_n = z_n.cross(&nalgebra::Vector3::x()).normalize();
        assert!((r.column(1) - y_n).norm() < 1e-9);
        assert!((r.column(0) - y_n.cross(&z_n)).norm() < 1e-9);
        // Approach pose out along the normal.
        let approach = result.approach_pose.unwrap();
        assert!(((approach.translation() - pose.translation()) - 0.1 * z_n).norm() < 1e-9);
        // Pose on the part's top surface above its centre.
        let c = gt.points_of_interest["part_centre"];
        assert!((pose.translation() - nalgebra::Vector3::from(c)).norm() < 0.003, "part {}", result.id);
    }
}

#[test]
fn fallen_and_absent_parts_are_never_pickable() {
    let scenario = mixed_scenario();
    let shot = sim_shot(&scenario, 0, 3).unwrap();
    let report =
        analyze_sheet(&FrameWindow::from_slice(&shot.frames).unwrap(), &shot.layout, &SheetConfig::default()).unwrap();
    for result in &report.parts {
        let truth = truth_state(&shot, result.id);
        assert_eq!(result.pickable, truth.pickable(), "part {} ({truth:?}): {}", result.id, result.reason);
        assert_four_way(result, shot.truth.iter().find(|g| g.obj_id == result.id).unwrap(), truth);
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
    assert!(json.contains("tilt_deg") && json.contains("\"tilted\""));
    let table = report.to_table();
    assert!(table.contains("aligned") && table.contains("tilted"), "{table}");
    // Fig. 6b picture: the circles are drawn in the state colours.
    let base_from_depth = shot.frames[2].base_from_depth_camera();
    let picture = annotate_depth(&report, &base_from_depth);
    let has = |c: image::Rgb<u8>| picture.pixels().any(|p| *p == c);
    assert!(has(sightline_tasks::annotate::GREEN) && has(sightline_tasks::annotate::ORANGE));
    assert!(has(sightline_tasks::annotate::RED));
}

/// A second look: the fallen part of the mixed sheet (an L, slid and turned on the tray, seen
/// from above) is `fallen` on `second_look_frames` frames, found where the ground truth put it
/// (within one 5 mm cell and one 10° turn step), and the picked one is not called fallen. The
/// median's 3 frames alone ask for the second look, which asks for the frames that follow up to
/// `second_look_frames`.
#[test]
fn a_second_look_finds_the_part_that_fell_where_it_lies() {
    // Seen from nearly overhead, where the floor below the cut-outs is in view.
    let scenario = SheetScenario { elevation_deg: 84.0, distance_m: 1.5, ..mixed_scenario() };
    let config = SheetConfig::default();
    let shot = sim_shot(&scenario, 0, config.second_look_frames).unwrap();
    let last = &shot.frames[shot.frames.len() - 1];
    let analyzer =
        SheetAnalyzer::new(&last.rig.depth.unwrap(), last.base_from_depth_camera(), &shot.layout, &config).unwrap();
    let mut frames = shot.frames[..config.frames].to_vec();
    let mut asked = Vec::new();
    let looks = analyze_with_second_look(&analyzer, &mut frames, |count| {
        asked.push(count);
        Ok(shot.frames[config.frames..config.frames + count].to_vec())
    })
    .unwrap();
    assert_eq!(asked, [config.second_look_frames - config.frames]);
    assert_eq!(looks.len(), 2);
    assert!(looks[0].wants_second_look && looks[0].mean_frames == config.frames);
    let report = &looks[1];
    assert!(!report.wants_second_look);
    assert_eq!((report.frames_used, report.mean_frames), (config.frames, config.second_look_frames));
    let fallen = report.part(3).unwrap();
    assert_eq!(fallen.state, PartState::Fallen, "{}", fallen.reason);
    let gt = shot.truth.iter().find(|g| g.obj_id == 3).unwrap();
    let part = shot.layout.part(3).unwrap();
    let [dx, dy, turn] = fallen.floor_place.unwrap();
    let at = gt.base_from_object.translation();
    let true_turn = gt.base_from_object.rotation().euler_angles().2.to_degrees();
    assert!(
        (dx - 1000.0 * (at.x - part.x_m)).abs() <= 5.0 && (dy - 1000.0 * (at.y - part.y_m)).abs() <= 5.0,
        "found {dx:+.0}, {dy:+.0} mm; truth {:+.1}, {:+.1} mm",
        1000.0 * (at.x - part.x_m),
        1000.0 * (at.y - part.y_m)
    );
    let off = (turn - true_turn).rem_euclid(360.0);
    assert!(off.min(360.0 - off) <= 10.0, "found turned {turn}°, truth {true_turn:.1}°");
    assert!(fallen.floor_height_mm.unwrap() > 2.0, "{}", fallen.reason);
    let absent = report.part(4).unwrap();
    assert_ne!(absent.state, PartState::Fallen, "{}", absent.reason);
    assert_four_way(absent, shot.truth.iter().find(|g| g.obj_id == 4).unwrap(), PartState::Absent);
}

/// Why the second look is 30 frames: part 5 of the third confusion sheet of seed 3 fell and shows
/// an eighth of its top (`seen_top` 0.125) through its cut-out. On 15 frames its best place holds
/// 30 points at +1.9 mm (score +0.4) and it is hedged; on 30 it is `fallen`. Its true place read
/// +1.55 mm on 15 frames (65 points, a throwaway example): there the 15-frame mean could not tell.
#[test]
fn a_fallen_part_with_an_eighth_of_its_top_in_view_is_found_on_thirty_frames() {
    let scenario = &confusion_scenarios(3, 3)[2];
    let config = SheetConfig::default();
    let shot = sim_shot(scenario, 0, config.second_look_frames).unwrap();
    let gt = shot.truth.iter().find(|g| g.obj_id == 5).unwrap();
    assert_eq!(gt.state.as_deref(), Some("fallen"));
    assert!(gt.attributes["seen_top"].as_f64().unwrap() > HEDGE_MAX_TOP_SEEN, "the hedge is not allowed");
    let last = &shot.frames[shot.frames.len() - 1];
    let analyzer =
        SheetAnalyzer::new(&last.rig.depth.unwrap(), last.base_from_depth_camera(), &shot.layout, &config).unwrap();
    let verdict = |frames: &[sightline_scene::Frame]| {
        analyze_with(&analyzer, &FrameWindow::from_slice(frames).unwrap()).unwrap().part(5).cloned().unwrap()
    };
    let half = verdict(&shot.frames[..15]);
    assert_eq!(half.state, PartState::FallenOrAbsent, "{}", half.reason);
    let whole = verdict(&shot.frames);
    assert_eq!(whole.state, PartState::Fallen, "{}", whole.reason);
}

/// Which verdicts want the second look: an empty cut-out, or a tilt within the band around the
/// aligned line; none once the mean has `second_look_frames`.
#[test]
fn a_near_line_tilt_or_an_empty_cut_out_wants_a_second_look() {
    let scenario = SheetScenario { states: vec![PartState::Aligned; 6], ..mixed_scenario() };
    let shot = sim_shot(&scenario, 0, 3).unwrap();
    let config = SheetConfig::default();
    let report = analyze_sheet(&FrameWindow::from_slice(&shot.frames).unwrap(), &shot.layout, &config).unwrap();
    assert!(report.parts.iter().all(|p| p.state == PartState::Aligned && p.tilt_deg.unwrap() < 2.0));
    assert!(!report.wants_second_look, "aligned parts reading under 2°");
    let mut parts = report.parts.clone();
    for (tilt, wants) in [(2.1, true), (5.0, true), (7.9, true), (8.1, false), (30.0, false)] {
        parts[1].tilt_deg = Some(tilt);
        parts[1].state = if tilt < 5.0 { PartState::Aligned } else { PartState::Tilted };
        assert_eq!(config.wants_second_look(&parts, 3), wants, "tilt {tilt}°");
        assert!(!config.wants_second_look(&parts, config.second_look_frames), "tilt {tilt}° on the second look");
    }
    parts[1].state = PartState::FallenOrAbsent;
    parts[1].tilt_deg = None;
    assert!(config.wants_second_look(&parts, 3));
}

/// The planes' least squares take the frames' mean depth only where it lies within one raw count
/// of the median: a stray reading in one frame (here 60 mm too far over the left half of an
/// aligned part) moves the tilt as much as it moves the median's, which there takes the farther
/// of the two clean frames (0.13° → 0.74° on the median alone, 0.14° → 0.76° with the mean).
/// The oracle is the same frames analysed on the median alone; on the unguarded mean that half
/// sinks by 20 mm and the part reads tilted 19.2°.
#[test]
fn a_stray_reading_in_one_frame_does_not_tilt_a_part() {
    let scenario = mixed_scenario();
    let shot = sim_shot(&scenario, 0, 3).unwrap();
    let config = SheetConfig::default();
    let clean = analyze_sheet(&FrameWindow::from_slice(&shot.frames).unwrap(), &shot.layout, &config).unwrap();
    let part = clean.part(1).unwrap();
    assert_eq!(part.state, PartState::Aligned, "{}", part.reason);
    let ([cu, cv], radius) = (part.centre_px.unwrap(), part.radius_px.unwrap());
    let mut frames = shot.frames.clone();
    let depth = frames[0].depth.as_mut().unwrap();
    let width = depth.width() as usize;
    let mut strays = 0;
    for (i, z) in depth.as_mut_slice().iter_mut().enumerate() {
        let (u, v) = ((i % width) as f64, (i / width) as f64);
        if u < cu && (u - cu).hypot(v - cv) < radius && z.is_finite() {
            *z += 0.06;
            strays += 1;
        }
    }
    assert!(strays > 100, "{strays} stray pixels");
    let stray = analyze_sheet(&FrameWindow::from_slice(&frames).unwrap(), &shot.layout, &config).unwrap();
    let part_after = stray.part(1).unwrap();
    assert_eq!(part_after.state, PartState::Aligned, "{}", part_after.reason);
    // The same frames on the median alone (no mean handed to the analyzer).
    let camera = frames[2].rig.depth.unwrap();
    let analyzer = SheetAnalyzer::new(&camera, frames[2].base_from_depth_camera(), &shot.layout, &config).unwrap();
    let depths: Vec<&DepthImage> = frames.iter().map(|f| f.depth.as_ref().unwrap()).collect();
    let median_only = analyzer.analyze(&temporal_median(&depths).unwrap(), None).unwrap();
    let oracle = median_only.iter().find(|r| r.id == 1).unwrap().tilt_deg.unwrap();
    let (before, after) = (part.tilt_deg.unwrap(), part_after.tilt_deg.unwrap());
    assert!(
        (after - oracle).abs() < 0.2,
        "tilt {before:.2}° → {after:.2}° with {strays} stray pixels; {oracle:.2}° on the median alone"
    );
}

/// The verdict against the truth: exact, or `fallen_or_absent` (saying why) for a part that fell
/// or was picked where the ground truth says the depth camera could not tell.
fn assert_four_way(result: &PartResult, gt: &sightline_scene::GtObject, truth: PartState) {
    if result.state == PartState::FallenOrAbsent {
        assert!(hedge_allowed(gt, truth), "part {} ({truth:?}): {}", result.id, result.reason);
        assert!(result.reason.contains("cannot tell"), "part {}: {}", result.id, result.reason);
    } else {
        assert_eq!(result.state, truth, "part {}: {}", result.id, result.reason);
    }
}

fn extra_part(id: u32, x: f64, y: f64) -> Part {
    Part { id, x_m: x, y_m: y, shape: PartShape::Rectangle, width_m: 0.1, height_m: 0.1, outline_m: Vec::new() }
}

#[test]
fn a_part_outside_the_view_is_not_visible_and_errors_are_clear() {
    let scenario = mixed_scenario();
    let shot = sim_shot(&scenario, 0, 2).unwrap();
    let mut layout = shot.layout.clone();
    layout.parts.push(extra_part(7, 4.0, 0.2));
    layout.parts.push(extra_part(8, 0.3, -6.0));
    let roi = sightline_tasks::sheet::Roi { min_m: [-7.0, -7.0, -0.25], max_m: [7.0, 7.0, 0.25] };
    let config = SheetConfig { roi: Some(roi), frames: 1, ..SheetConfig::default() };
    let report = analyze_sheet(&FrameWindow::from_slice(&shot.frames[..1]).unwrap(), &layout, &config).unwrap();
    for id in [7, 8] {
        let p = report.part(id).unwrap();
        assert_eq!(p.state, PartState::NotVisible, "{}", p.reason);
        assert!(!p.pickable);
    }
    // A depth frame of the wrong size names the frame and both sizes.
    let mut frames = shot.frames.clone();
    frames[1].index = 41;
    frames[1].depth = Some(DepthImage::new(320, 240, vec![1.0; 320 * 240]).unwrap());
    let err = analyze_sheet(&FrameWindow::from_slice(&frames).unwrap(), &shot.layout, &SheetConfig::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("frame 41") && err.contains("320x240") && err.contains("640x480"), "{err}");
    let camera = shot.frames[0].rig.depth.unwrap();
    let analyzer =
        SheetAnalyzer::new(&camera, shot.frames[0].base_from_depth_camera(), &shot.layout, &SheetConfig::default())
            .unwrap();
    let err = analyzer.analyze(&DepthImage::new(2, 2, vec![1.0; 4]).unwrap(), None).unwrap_err().to_string();
    assert!(err.contains("2x2"), "{err}");
    // A temporal mean of another size than the median is refused, naming both sizes.
    let median = shot.frames[0].depth.as_ref().unwrap();
    let small = DepthImage::new(320, 240, vec![1.0; 320 * 240]).unwrap();
    let err = analyzer.analyze(median, Some(FrameMean { depth: &small, frames: 3 }));
    let err = err.unwrap_err().to_string();
    assert!(err.contains("temporal mean is 320x240") && err.contains("640x480"), "{err}");
    // The locator answers by kind and id.
    let locator = sightline_tasks::sheet::SheetLocator::new(shot.layout.clone(), SheetConfig::default()).unwrap();
    assert_eq!(locator.name(), "sheet");
    let one = locator.locate_frame(&shot.frames[0], &TargetQuery::One { kind: "part".into(), id: 2 }).unwrap();
    assert_eq!(one.targets.len(), 1);
    assert_eq!(one.targets[0].state, "tilted");
    assert!(matches!(
        locator.locate_frame(&shot.frames[0], &TargetQuery::One { kind: "part".into(), id: 99 }),
        Err(TaskError::UnknownId { id: 99, .. })
    ));
    assert!(matches!(
        locator.locate_frame(&shot.frames[0], &TargetQuery::Kind("labware".into())),
        Err(TaskError::UnknownKind { .. })
    ));
    // The sim's layout.csv round-trips, L parts included.
    assert!(shot.layout.parts.iter().any(|p| p.shape == PartShape::L));
    let back = Layout::from_csv_str(&shot.layout.to_csv(), "x.csv").unwrap();
    assert_eq!(back.parts, shot.layout.parts);
}

#[test]
fn evaluation_meets_the_targets_on_a_small_run() {
    let config = SheetEvalConfig { sheets: 1, ..SheetEvalConfig::default() };
    let evaluation = evaluate_sheet(&config).unwrap();
    let text = format_evaluation(&evaluation);
    assert_eq!(evaluation.table.len(), 4, "{text}");
    let d: Vec<f64> = evaluation.table.iter().map(|r| r.distance_m).collect();
    assert!((d[0] - 1.0).abs() < 0.08 && (d[3] - 1.7).abs() < 0.08, "Table 1 distances {d:?}");
    assert!(evaluation.max_tilt_error_deg <= 1.0, "{text}");
    assert!(evaluation.max_sigma_deg <= 0.5, "{text}");
    assert_eq!(evaluation.decision_accuracy, 1.0, "{text}");
    // Every part has its true state, or `fallen_or_absent` where the camera could not tell.
    assert_eq!(evaluation.classification_accuracy, 1.0, "{text}");
    assert_eq!(evaluation.needless_hedges, 0, "{text}");
    let c = &evaluation.confusion;
    let diagonal: usize = (0..c.counts.len()).map(|i| c.counts[i][i]).sum();
    assert_eq!(diagonal + evaluation.hedges, evaluation.parts, "{text}");
    assert_eq!(evaluation.unsafe_picks, 0, "{text}");
    assert_eq!(evaluation.parts, 24);
    let json = serde_json::to_value(&evaluation).unwrap();
    for key in ["max_tilt_error_deg", "max_sigma_deg", "classification_accuracy", "decision_accuracy", "parts"] {
        assert!(json.get(key).is_some(), "{key}");
    }
    // Each Table 1 row prints the measured mean beside the paper's for the same piece.
    for row in &evaluation.table {
        let line = text.lines().find(|l| l.contains(&format!("{:.2}", row.mean_deg)) && l.contains('|'));
        let line = line.unwrap_or_else(|| panic!("no row with μ {:.2}: {text}", row.mean_deg));
        assert!(line.contains(&format!("{:.1}", row.paper.2)), "paper μ beside ours: {line}");
    }
}
