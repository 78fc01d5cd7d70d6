//! The labware application on simulated Kinect V2 cells (seed 000): marks at P1–P8 located
//! against ground truth, no false positives on scenes without marks or with look-alike decoys,
//! a half-hidden mark (Fig. 17), the red-white marks through the HSV red path (Fig. 16), and
//! bad input.

use sightline_geometry::Vector3;
use sightline_scene::{Frame, GtObject};
use sightline_sim::{CellKind, render_cell};
use sightline_tasks::labware::{
    Catalog, CatalogError, LabwareConfig, LabwareLocator, MarkClass, annotate, default_catalog, paper_chain,
};
use sightline_tasks::{Locator, Report, TargetQuery, TaskError};
use std::sync::OnceLock;

/// Position error target of the issue: ≤ 3 mm RMS with the Kinect V2 model; we assert every
/// single mark within it.
const TOLERANCE_MM: f64 = 3.0;

fn locator() -> &'static LabwareLocator {
    static LOCATOR: OnceLock<LabwareLocator> = OnceLock::new();
    LOCATOR.get_or_init(|| {
        let config = LabwareConfig::default();
        let catalog = default_catalog(&config, false).expect("default catalog");
        LabwareLocator::new(catalog, config).expect("locator")
    })
}

fn render(overrides: &[(&str, &str)]) -> (Frame, Vec<GtObject>) {
    let overrides: Vec<(String, String)> = overrides.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
    render_cell(CellKind::Labware, 7, 0, &overrides).expect("render")
}

fn found(report: &Report) -> Vec<&sightline_tasks::TargetReport> {
    report.targets.iter().filter(|t| t.centre_px.is_some()).collect()
}

fn error_mm(report: &Report, kind: &str, g: &GtObject) -> Option<f64> {
    let t = report.targets.iter().find(|t| t.kind == kind && t.id == g.obj_id && t.pose.is_some())?;
    let c = g.points_of_interest["mark_centre"];
    Some((t.pose?.translation() - Vector3::new(c[0], c[1], c[2])).norm() * 1000.0)
}

#[test]
fn every_lid_mark_at_p1_to_p8_is_found_within_tolerance() {
    let (frame, gt) = render(&[]);
    let report = locator().locate_frame(&frame, &TargetQuery::All).expect("locate");
    let lids: Vec<&GtObject> = gt.iter().filter(|g| g.class == "labware_mark").collect();
    assert_eq!(lids.len(), 8);
    for g in &lids {
        let err = error_mm(&report, "labware", g).unwrap_or_else(|| {
            panic!(
                "labware {} at {:?} not located: {:?}",
                g.obj_id,
                g.attributes["position"],
                report.target("labware", g.obj_id)
            )
        });
        assert!(err <= TOLERANCE_MM, "labware {} at {:?}: error {err:.2} mm", g.obj_id, g.attributes["position"]);
        let t = report.target("labware", g.obj_id).expect("target");
        assert_eq!(t.state, "found");
        assert!(t.actionable);
        // Grasp convention: tool z into the mark (down), x along the mark's x.
        let pose = t.pose.expect("pose");
        let r = pose.rotation_matrix();
        let gt_r = g.base_from_object.rotation_matrix();
        assert!(r.column(2).dot(&-gt_r.column(2)) > 0.995, "tool z vs -mark normal: {}", r.column(2));
        assert!(r.column(0).dot(&gt_r.column(0)) > 0.99, "tool x vs mark x: {}", r.column(0));
        let approach = t.approach_pose.expect("approach pose");
        assert!((approach.translation() - pose.translation()).norm() > 0.05);
        assert!(approach.translation().z > pose.translation().z);
    }
    // No detection without a ground-truth counterpart (holder marks included).
    for t in found(&report) {
        let class = if t.kind == "labware" { "labware_mark" } else { "holder_mark" };
        let g = gt.iter().find(|g| g.class == class && g.obj_id == t.id);
        let g = g.unwrap_or_else(|| panic!("false positive {}:{} ({})", t.kind, t.id, t.reason));
        let err = error_mm(&report, &t.kind, g).expect("pose");
        assert!(err <= 10.0, "{}:{} is {err:.1} mm from its ground truth", t.kind, t.id);
    }
    assert!(report.timings_ms.iter().any(|(name, _)| name == "total"));
    // The annotated picture differs from the frame where marks are drawn.
    let picture = annotate(&frame, &report);
    assert_eq!(picture.dimensions(), frame.color.dimensions());
    assert_ne!(picture, frame.color);
}

#[test]
fn no_marks_and_decoys_give_no_detection() {
    let (frame, _) = render(&[("lids", "false"), ("holder_marks", "false")]);
    let report = locator().locate_frame(&frame, &TargetQuery::All).expect("locate");
    assert!(found(&report).is_empty(), "detections on a scene without marks: {:?}", found(&report));
    assert!(report.targets.iter().all(|t| t.state == "not_found" && !t.reason.is_empty()));

    let (frame, gt) = render(&[("decoys", "8"), ("holder_marks", "false")]);
    assert_eq!(gt.iter().filter(|g| g.class == "decoy_mark").count(), 8);
    let report = locator().locate_frame(&frame, &TargetQuery::All).expect("locate");
    assert!(found(&report).is_empty(), "detections on look-alike decoys: {:?}", found(&report));
}

#[test]
fn red_white_marks_are_found_through_the_hsv_red_path() {
    // Table 5's condition: red-white marks, the ceiling lamp, the filters' darker exposure.
    let (frame, gt) = render(&[("mark_style", "red_white"), ("lighting", "N_L"), ("exposure", "0.72")]);
    let config = LabwareConfig { preprocess: paper_chain("red").expect("red chain"), ..LabwareConfig::default() };
    let locator = LabwareLocator::new(default_catalog(&config, true).expect("red catalog"), config).expect("locator");
    let report = locator.locate_frame(&frame, &TargetQuery::Kind("labware".into())).expect("locate");
    let lids: Vec<&GtObject> = gt.iter().filter(|g| g.class == "labware_mark").collect();
    assert_eq!(lids.len(), 8);
    for g in &lids {
        let err = error_mm(&report, "labware", g)
            .unwrap_or_else(|| panic!("red mark {} not located: {:?}", g.obj_id, report.target("labware", g.obj_id)));
        assert!(err <= TOLERANCE_MM, "red mark {}: error {err:.2} mm", g.obj_id);
    }
    assert_eq!(found(&report).len(), 8, "only the eight marks present are reported");
}

#[test]
fn a_half_hidden_mark_is_found() {
    let (frame, gt) = render(&[("occlusion", "0.45"), ("occluded_position", "4"), ("holder_marks", "false")]);
    let g = gt.iter().find(|g| g.class == "labware_mark" && g.attributes["position"] == "P4").expect("mark at P4");
    let hidden = g.attributes["occluded_fraction"].as_f64().expect("fraction");
    assert!(hidden > 0.3, "occluded fraction {hidden}");
    let report =
        locator().locate_frame(&frame, &TargetQuery::One { kind: "labware".into(), id: g.obj_id }).expect("locate");
    assert_eq!(report.targets.len(), 1);
    let err = error_mm(&report, "labware", g).unwrap_or_else(|| panic!("not found: {:?}", report.targets[0]));
    assert!(err <= 2.0 * TOLERANCE_MM, "occluded mark error {err:.2} mm");
}

#[test]
fn bad_input_gives_clear_errors() {
    let (mut frame, gt) = render(&[("holder_marks", "false")]);
    let loc = locator();
    // Unknown id and kind.
    match loc.locate_frame(&frame, &TargetQuery::One { kind: "labware".into(), id: 99 }) {
        Err(TaskError::UnknownId { kind, id: 99, known }) => {
            assert_eq!(kind, "labware");
            assert!(known.contains("24"));
        }
        other => panic!("expected UnknownId, got {other:?}"),
    }
    assert!(matches!(
        loc.locate_frame(&frame, &TargetQuery::Kind("sprocket".into())),
        Err(TaskError::UnknownKind { .. })
    ));
    // Empty catalog.
    match LabwareLocator::new(Catalog::new(), LabwareConfig::default()) {
        Err(TaskError::BadInput { message, .. }) => assert!(message.contains("no marks"), "{message}"),
        other => panic!("expected BadInput, got {other:?}"),
    }
    // A frame without depth: a 2D answer that says why there is no pose.
    frame.depth = None;
    let g = gt.iter().find(|g| g.class == "labware_mark" && g.attributes["position"] == "P5").expect("P5");
    let report = loc.locate_frame(&frame, &TargetQuery::One { kind: "labware".into(), id: g.obj_id }).expect("locate");
    let t = &report.targets[0];
    assert_eq!(t.state, "no_depth", "{t:?}");
    assert!(!t.actionable && t.pose.is_none());
    assert!(t.reason.contains("NoDepthImage"), "{}", t.reason);
    let c = t.centre_px.expect("2D centre");
    let truth = g.pixels_of_interest["mark_centre"];
    assert!((c[0] - truth[0]).hypot(c[1] - truth[1]) < 3.0, "2D centre {c:?} vs {truth:?}");
}

#[test]
fn catalog_round_trip_and_corrupt_files() {
    let config = LabwareConfig::default();
    let mut catalog = Catalog::new();
    let image = sightline_marks::mark_image(sightline_marks::MarkKind::Lid, 8, 2.5);
    catalog.teach(MarkClass::Labware, 8, &image, [90.0, 60.0], &config.preprocess, &config.teach).expect("teach");
    let holder = sightline_marks::mark_image(sightline_marks::MarkKind::Holder, 3, 2.5);
    catalog.teach(MarkClass::Holder, 3, &holder, [80.0, 50.0], &config.preprocess, &config.teach).expect("teach");
    let dir = tempfile::tempdir().expect("tempdir");
    catalog.save(dir.path()).expect("save");
    let loaded = Catalog::load(dir.path()).expect("load");
    assert_eq!(loaded, catalog);
    assert_eq!(loaded.ids(MarkClass::Labware), vec![8]);

    // A corrupt mark file: the error names it.
    let file = dir.path().join("labware_008.json");
    let text = std::fs::read_to_string(&file).expect("read");
    std::fs::write(&file, &text[..text.len() / 2]).expect("write");
    match Catalog::load(dir.path()) {
        Err(e @ CatalogError::Corrupt { .. }) => assert!(e.to_string().contains("labware_008.json"), "{e}"),
        other => panic!("expected Corrupt, got {other:?}"),
    }
    // A bad descriptor.
    std::fs::write(&file, text.replacen("\"descriptor\": \"", "\"descriptor\": \"zz", 1)).expect("write");
    assert!(matches!(Catalog::load(dir.path()), Err(CatalogError::Corrupt { .. })));
    let current = format!("\"version\": {}", sightline_tasks::labware::catalog::CATALOG_VERSION);
    assert!(text.contains(&current), "the mark file states its version");
    // An appearance of the wrong size.
    let cut = text.replacen("\"appearance\": \"", "\"appearance\": \"00", 1);
    std::fs::write(&file, cut).expect("write");
    assert!(matches!(Catalog::load(dir.path()), Err(CatalogError::Corrupt { .. })));
    // Another version.
    std::fs::write(&file, text.replacen(&current, "\"version\": 9", 1)).expect("write");
    assert!(matches!(Catalog::load(dir.path()), Err(CatalogError::Version { found: 9, .. })));
    // No catalog at all.
    let empty = tempfile::tempdir().expect("tempdir");
    assert!(matches!(Catalog::load(empty.path()), Err(CatalogError::Io { .. })));
    // A mark taught with another chain is refused by the locator.
    let other = LabwareConfig {
        preprocess: sightline_tasks::labware::paper_chain("GS_HE").expect("chain"),
        ..LabwareConfig::default()
    };
    assert!(matches!(LabwareLocator::new(loaded, other), Err(TaskError::BadInput { .. })));
    // Teaching a blank image fails with the mark named.
    let blank = image::RgbImage::from_pixel(200, 120, image::Rgb([128, 128, 128]));
    let err = Catalog::new()
        .teach(MarkClass::Labware, 5, &blank, [90.0, 60.0], &config.preprocess, &config.teach)
        .expect_err("blank mark");
    assert!(err.to_string().contains("labware:5"), "{err}");
}

/// The lid at `position` in frame `index` of `seed` under the ceiling lamp, as the paper's
/// GS_HE_L condition sees it: the frame, the lid's ground truth, the query for it, the GS_HE
/// configuration and its catalog. Located, it must be found within the tolerance; the report
/// is returned.
fn locate_lid_under_the_lamp(
    seed: u64,
    index: usize,
    position: &str,
) -> (Frame, GtObject, LabwareConfig, Catalog, Report) {
    let overrides = vec![("lighting".to_string(), "N_L".to_string())];
    let (frame, gt) = render_cell(CellKind::Labware, seed, index, &overrides).expect("render");
    let g = gt.into_iter().find(|g| g.class == "labware_mark" && g.attributes["position"] == position).expect("lid");
    let config = LabwareConfig { preprocess: paper_chain("GS_HE").expect("chain"), ..LabwareConfig::default() };
    let catalog = default_catalog(&config, false).expect("catalog");
    let locator = LabwareLocator::new(catalog.clone(), config.clone()).expect("locator");
    let report = locator.locate_frame(&frame, &lid_query(&g)).expect("locate");
    let err = error_mm(&report, "labware", &g).unwrap_or_else(|| panic!("not found: {:?}", report.targets[0]));
    assert!(err <= TOLERANCE_MM, "seed {seed} frame {index} {position}: error {err:.2} mm");
    (frame, g, config, catalog, report)
}

fn lid_query(g: &GtObject) -> TargetQuery {
    TargetQuery::One { kind: "labware".into(), id: g.obj_id }
}

/// Under the paper's global equalization with the ceiling lamp (GS_HE_L), the lid at P1 of
/// seed 2017's first frame keeps fewer homography inliers than the 9 needed. In the top view it
/// is found as a weak hit, a similarity from fewer inliers that agrees with its reference over
/// most of the mark. With weak similarity hits disabled it was lost; now the search on the
/// shared print (module `detect`) finds it too, with 13 inliers partly shared.
#[test]
fn a_washed_out_lid_is_found_as_a_weak_similarity_hit() {
    let (frame, g, config, catalog, report) = locate_lid_under_the_lamp(2017, 0, "P1");
    let details = &report.targets[0].details;
    assert!(details["inliers"] < f64::from(config.gates.min_inliers as u32), "{details:?}");
    assert_eq!(details["similarity_model"], 1.0);
    assert!(details["cells_agreeing"] >= 12.0, "{details:?}");

    let mut strict = config;
    strict.gates.min_similarity_inliers = strict.gates.min_inliers;
    let locator = LabwareLocator::new(catalog, strict).expect("locator");
    let report = locator.locate_frame(&frame, &lid_query(&g)).expect("locate");
    let details = &report.targets[0].details;
    assert_eq!(report.targets[0].state, "found", "{:?}", report.targets[0]);
    assert!(details["own_inliers"] < details["inliers"], "{details:?}");
}

/// Under GS_HE_L the lid at P1 of seed 2017's frame 14, mark 16, shows little but its number,
/// and its digits are printed at the same places on other marks ("1" on marks 10–19, "6" on
/// mark 6): the plain ratio test kept 10 of its matches and 4 inliers. Looking past the copies,
/// it is found, partly on features it shares.
#[test]
fn a_lid_that_shows_only_print_it_shares_with_other_marks_is_found() {
    let (.., report) = locate_lid_under_the_lamp(2017, 14, "P1");
    let details = &report.targets[0].details;
    assert!(details["own_inliers"] < details["inliers"], "{details:?}");
}

/// A mark asked for alone is not found on a look-alike that prints the same digits at the same
/// places: mark 10, asked alone in seed 2017's frame 4, was found on mark 19 (a weak similarity
/// of 6 inliers) while the overlap judgement saw only the marks asked; with shared features
/// matched and that judgement so, it was also found on mark 18 in frames 3 and 6. Each lid not
/// in frames 3 and 6, asked alone, is not found (frame 4:
/// `a_mark_asked_alone_gets_its_answer_among_all_marks`).
#[test]
fn a_lid_asked_alone_is_not_found_on_a_look_alike() {
    for index in [3, 6] {
        let (frame, gt) = render_cell(CellKind::Labware, 2017, index, &[]).expect("render");
        for id in (1..=24).filter(|&id| !gt.iter().any(|g| g.class == "labware_mark" && g.obj_id == id)) {
            let query = TargetQuery::One { kind: "labware".into(), id };
            let report = locator().locate_frame(&frame, &query).expect("locate");
            assert!(found(&report).is_empty(), "frame {index}: labware:{id} found: {}", report.targets[0].reason);
        }
    }
}

/// Asked alone, a mark gets the all-marks answer for it: the same state and the same pose.
/// One mark is matched first on the scene features that could match it, then every mark around
/// its hits; this checks that shortcut for every mark of the catalog on seed 2017's frame 4,
/// where mark 10, asked alone, is found on mark 19 unless mark 19 is searched around it.
#[test]
fn a_mark_asked_alone_gets_its_answer_among_all_marks() {
    let (frame, _) = render_cell(CellKind::Labware, 2017, 4, &[]).expect("render");
    let all = locator().locate_frame(&frame, &TargetQuery::All).expect("locate all");
    for mark in locator().catalog().marks() {
        let query = TargetQuery::One { kind: mark.kind.as_str().into(), id: mark.id };
        let one = locator().locate_frame(&frame, &query).expect("locate one");
        let alone = &one.targets[0];
        let among = all.target(mark.kind.as_str(), mark.id).expect("in the all-marks report");
        assert_eq!(alone.state, among.state, "{}: alone {} / among all {}", mark.label(), alone.reason, among.reason);
        let position = |t: &sightline_tasks::TargetReport| t.pose.map(|p| p.translation());
        assert_eq!(position(alone), position(among), "{}", mark.label());
    }
}

/// Look-alike lids that fooled the similarity fallback at the normal appearance allowance (6
/// of 24 cells contradicting passed): seed 5 frame 32 and seed 11 frames 2 and 17, three
/// decoys each. Every detection must be a mark of the ground truth, within 25 px of it.
#[test]
fn look_alike_lids_do_not_pass_as_similarities() {
    for (seed, index) in [(5, 32), (11, 2), (11, 17)] {
        let overrides = vec![("decoys".to_string(), "3".to_string())];
        let (frame, gt) = render_cell(CellKind::Labware, seed, index, &overrides).expect("render");
        let report = locator().locate_frame(&frame, &TargetQuery::All).expect("locate");
        for t in found(&report) {
            let class = if t.kind == "labware" { "labware_mark" } else { "holder_mark" };
            let c = t.centre_px.expect("centre");
            let near = gt.iter().any(|g| {
                let p = g.pixels_of_interest.get("mark_centre");
                g.class == class && g.obj_id == t.id && p.is_some_and(|p| (c[0] - p[0]).hypot(c[1] - p[1]) < 25.0)
            });
            assert!(near, "seed {seed} frame {index}: false positive {}:{} at {c:?} ({})", t.kind, t.id, t.reason);
        }
    }
}

/// Under GS_HE_L the lid at P8 of seed 7's frame 1 gives a homography of 18 inliers, all on the
/// left of the mark; it extrapolates the right edge 25 px short and 13 of 24 cells contradict,
/// from there and from its nearest similarity alike. Realigned from the least-squares
/// similarity of its inliers, it is found.
#[test]
fn a_homography_from_one_side_of_a_mark_is_realigned_from_its_inliers_similarity() {
    let (.., report) = locate_lid_under_the_lamp(7, 1, "P8");
    let details = &report.targets[0].details;
    assert_eq!((details["realigned"], details["similarity_model"]), (1.0, 0.0), "{details:?}");
    assert!(details["cells_contradicting"] <= 3.0, "{details:?}");
}
