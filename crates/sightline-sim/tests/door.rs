//! The door cell's scan mode, lock covers, distractors and random doors (seed 001).

use sightline_geometry::{Point3, Vector3};
use sightline_marks::{LockDesign, lock_cover_image};
use sightline_scene::GtObject;
use sightline_sim::{CellKind, render_cell, scene_frames};
use sightline_vision::features::{OrbConfig, detect_and_compute};
use sightline_vision::preprocess::grayscale;
use sightline_vision::{PlanarConfig, match_planar};
use std::collections::BTreeMap;

fn o(k: &str, v: &str) -> (String, String) {
    (k.to_string(), v.to_string())
}

/// Quiet sensors and small images (head 80×60, arm 160×120): the tests look at geometry.
fn quiet(extra: &[(&str, &str)]) -> Vec<(String, String)> {
    let mut knobs = vec![o("noise", "false"), o("blur_px", "0"), o("depth_model", "ideal"), o("image_scale", "0.125")];
    knobs.extend(extra.iter().map(|(k, v)| o(k, v)));
    knobs
}

fn find<'a>(gt: &'a [GtObject], class: &str, id: u32) -> &'a GtObject {
    gt.iter().find(|g| g.class == class && g.obj_id == id).unwrap_or_else(|| panic!("no {class} {id}"))
}

/// The scan lowers the head target from the door's top (2 m) to 0.3 m in equal steps ≤ 0.3 m,
/// then looks with the arm camera at every part along the door normal, the part at the image
/// centre; every frame shows the same door.
#[test]
fn scan_lowers_the_head_then_looks_at_each_part_of_one_door() {
    let knobs = quiet(&[("scan", "true"), ("locks", "A,C")]);
    let n = scene_frames(CellKind::Door, &knobs).unwrap().unwrap();
    // 2.0 → 0.3 m in 6 steps of 0.283 m: 7 head frames; handle, 2 locks, doorplate, switch.
    assert_eq!(n, 7 + 5);
    let frames: Vec<_> = (0..n).map(|i| render_cell(CellKind::Door, 11, i, &knobs).unwrap()).collect();
    let points = |gt: &[GtObject]| -> BTreeMap<(String, u32), BTreeMap<String, [f64; 3]>> {
        gt.iter().map(|g| ((g.class.clone(), g.obj_id), g.points_of_interest.clone())).collect()
    };
    let first = points(&frames[0].1);
    let mut heights = Vec::new();
    for (i, (frame, gt)) in frames.iter().enumerate() {
        assert_eq!(points(gt), first, "frame {i} shows another door");
        assert!(gt.iter().all(|g| g.attributes["scan_index"] == i), "frame {i}: scan_index");
        let view = gt[0].attributes["view"].as_str().unwrap();
        if i < 7 {
            assert_eq!(view, "head");
            assert!(frame.depth.is_some(), "head frames have depth");
            heights.push(gt[0].attributes["head_target_height_m"].as_f64().unwrap());
            continue;
        }
        assert_eq!(view, "arm");
        assert!(frame.depth.is_none());
        let targeted: Vec<_> = gt.iter().filter(|g| g.attributes.contains_key("arm_targeted")).collect();
        assert_eq!(targeted.len(), 1, "frame {i}: one part looked at");
        let part = targeted[0];
        let point = if part.class == "lock" { "keyhole" } else { "centre" };
        let px = part.pixels_of_interest[point];
        let centre = [(frame.color.width() as f64 - 1.0) / 2.0, (frame.color.height() as f64 - 1.0) / 2.0];
        assert!(
            (px[0] - centre[0]).abs() < 0.5 && (px[1] - centre[1]).abs() < 0.5,
            "frame {i}: {} {point} at {px:?}, not centred",
            part.class
        );
        // The optical axis is the door normal (into the door, world +x), 0.30 m from the part.
        let axis = frame.base_from_camera.rotation() * Vector3::z();
        assert!((axis - Vector3::x()).norm() < 1e-9, "frame {i}: optical axis {axis:?}");
        let p = part.points_of_interest[point];
        let eye = frame.base_from_camera.transform_point(&Point3::origin());
        assert!((eye - Point3::new(p[0], p[1], p[2])).norm() - 0.30 < 1e-9, "frame {i}: standoff");
    }
    assert_eq!(heights.len(), 7);
    assert!((heights[0] - 2.0).abs() < 1e-12 && (heights[6] - 0.3).abs() < 1e-12, "{heights:?}");
    assert!(heights.windows(2).all(|w| w[1] < w[0] && w[0] - w[1] <= 0.3 + 1e-12), "{heights:?}");
    let arm_classes: Vec<String> =
        frames[7..].iter().map(|(_, gt)| gt[0].attributes["arm_target"].as_str().unwrap().to_string()).collect();
    assert_eq!(arm_classes, ["door_handle 1", "lock 1", "lock 2", "doorplate 1", "light_switch 1"]);
    // Past the scan's end: an error naming the frame count.
    let err = render_cell(CellKind::Door, 11, n, &knobs).unwrap_err().to_string();
    assert!(err.contains("frames") && err.contains(&n.to_string()), "{err}");
    // Without scan, each frame index is another door.
    let plain = quiet(&[]);
    let a = render_cell(CellKind::Door, 11, 0, &plain).unwrap().1;
    let b = render_cell(CellKind::Door, 11, 1, &plain).unwrap().1;
    assert_ne!(points(&a), points(&b));
}

/// The keyhole lies on the cover's front, the design's thickness (7 mm for A) in front of the
/// leaf plane; several covers stand in a row at the lock height, each with its design.
#[test]
fn keyholes_lie_on_the_cover_front_of_each_design() {
    let (_, gt) = render_cell(CellKind::Door, 3, 0, &quiet(&[("locks", "A,B,C,D"), ("jitter_m", "0")])).unwrap();
    let plane = find(&gt, "door_plane", 1);
    let leaf_x = -plane.attributes["plane"][3].as_f64().unwrap();
    let mut ys = Vec::new();
    for (k, design) in LockDesign::ALL.into_iter().enumerate() {
        let id = k as u32 + 1;
        let lock = find(&gt, "lock", id);
        assert_eq!(lock.attributes["design"], design.name());
        let t = design.cover().thickness_m;
        assert_eq!(lock.attributes["thickness_m"].as_f64().unwrap(), t);
        let key = lock.points_of_interest["keyhole"];
        assert!((leaf_x - key[0] - t).abs() < 1e-12, "{design}: keyhole {} m before the leaf", leaf_x - key[0]);
        assert!((key[2] - 0.93).abs() < 1e-12, "{design}: keyhole height {}", key[2]);
        assert_eq!(find(&gt, "keyhole", id).points_of_interest["keyhole"], key);
        ys.push(key[1]);
    }
    assert!((LockDesign::A.cover().thickness_m - 0.007).abs() < 1e-12);
    assert!(ys.windows(2).all(|w| ((w[0] - w[1]).abs() - 0.12).abs() < 1e-12), "spacing {ys:?}");
    let err = render_cell(CellKind::Door, 3, 0, &quiet(&[("lock_design", "E")])).unwrap_err().to_string();
    assert!(err.contains("lock_design") && err.contains('E'), "{err}");
}

/// Distractors are on by default in scan mode only, labelled `distractor` with their kind.
#[test]
fn distractors_are_labelled_and_default_to_scan_mode() {
    let kinds = |knobs: &[(&str, &str)]| -> Vec<String> {
        let (_, gt) = render_cell(CellKind::Door, 5, 0, &quiet(knobs)).unwrap();
        gt.iter().filter(|g| g.class == "distractor").map(|g| g.attributes["kind"].as_str().unwrap().into()).collect()
    };
    assert!(kinds(&[]).is_empty());
    assert_eq!(kinds(&[("scan", "true")]), ["sticker", "sticker", "poster", "light_switch"]);
    assert_eq!(kinds(&[("distractors", "true")]).len(), 4);
    assert!(kinds(&[("scan", "true"), ("distractors", "false")]).is_empty());
}

/// Random doors: the same seed gives the same door, other seeds other doors, every drawn value
/// in its documented range.
#[test]
fn random_doors_differ_by_seed_and_stay_in_range() {
    let knobs = quiet(&[("cell", "random"), ("image_scale", "0.05"), ("jitter_m", "0")]);
    let mut widths = Vec::new();
    let mut handle_types = std::collections::BTreeSet::new();
    let mut designs = std::collections::BTreeSet::new();
    for seed in 0..12 {
        let (_, gt) = render_cell(CellKind::Door, seed, 0, &knobs).unwrap();
        let plane = find(&gt, "door_plane", 1);
        let (w, h) = (plane.attributes["width_m"].as_f64().unwrap(), plane.attributes["height_m"].as_f64().unwrap());
        assert!((0.70..=1.00).contains(&w) && (1.95..=2.15).contains(&h), "seed {seed}: {w} × {h}");
        let wall = plane.attributes["wall_distance_m"].as_f64().unwrap();
        assert!((1.6..=2.0).contains(&wall), "seed {seed}: wall at {wall}");
        let handle = find(&gt, "door_handle", 1);
        let axis = handle.attributes["axis_height_m"].as_f64().unwrap();
        assert!((0.95..=1.10).contains(&axis), "seed {seed}: handle at {axis}");
        handle_types.insert(handle.attributes["handle_type"].as_str().unwrap().to_string());
        let lock = find(&gt, "lock", 1);
        designs.insert(lock.attributes["design"].as_str().unwrap().to_string());
        // The cover's top stays below the rosette.
        let top = lock.points_of_interest["centre"][2] + lock.attributes["height_m"].as_f64().unwrap() / 2.0;
        assert!(top < axis - 0.026, "seed {seed}: lock top {top} meets the handle at {axis}");
        let plate = find(&gt, "doorplate", 1).points_of_interest["centre"][2];
        assert!((1.40..=1.65).contains(&plate), "seed {seed}: doorplate at {plate}");
        widths.push(w);
        if seed == 0 {
            let (_, again) = render_cell(CellKind::Door, 0, 0, &knobs).unwrap();
            assert_eq!(gt, again, "same seed, same door");
        }
    }
    widths.dedup();
    assert_eq!(widths.len(), 12, "every seed draws its own width");
    assert_eq!(handle_types.len(), 2, "levers and knobs: {handle_types:?}");
    assert!(designs.len() >= 3, "lock designs drawn: {designs:?}");
}

/// ORB on arm views of each cover design (640×480, half the arm camera's resolution, noise on):
/// keypoints on the cover, and the taught model (`lock_cover_image` at 4 px/mm) matched in a
/// view 20° off the door normal, its keyhole carried by the homography onto the ground truth.
#[test]
fn orb_finds_each_cover_straight_on_and_20_degrees_off_axis() {
    const MIN_KEYPOINTS: usize = 300;
    const MIN_INLIERS: usize = 25;
    const MAX_KEYHOLE_PX: f64 = 3.0;
    let orb = OrbConfig::default();
    for design in LockDesign::ALL {
        let (model, key_px) = lock_cover_image(design, 4.0);
        let model_features = detect_and_compute(&grayscale(&model).unwrap(), &orb).unwrap();
        let mut report = Vec::new();
        for yaw in ["0", "20"] {
            let knobs =
                [o("camera", "arm"), o("image_scale", "0.5"), o("lock_design", design.name()), o("arm_yaw_deg", yaw)];
            let (frame, gt) = render_cell(CellKind::Door, 2, 0, &knobs).unwrap();
            let features = detect_and_compute(&grayscale(&frame.color).unwrap(), &orb).unwrap();
            let lock = find(&gt, "lock", 1);
            let (lo, hi) = lock.corners_px.iter().fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), c| {
                ([lo[0].min(c[0]), lo[1].min(c[1])], [hi[0].max(c[0]), hi[1].max(c[1])])
            });
            let on_cover = features
                .keypoints
                .iter()
                .filter(|k| {
                    let (x, y) = (k.x as f64, k.y as f64);
                    x >= lo[0] && x <= hi[0] && y >= lo[1] && y <= hi[1]
                })
                .count();
            let m = match_planar(&model_features, &features, &PlanarConfig::default()).unwrap();
            let found = m.scene_from_reference.project(nalgebra::Point2::new(key_px[0], key_px[1])).unwrap();
            let truth = lock.pixels_of_interest["keyhole"];
            let miss = (found.x - truth[0]).hypot(found.y - truth[1]);
            println!(
                "lock {design} yaw {yaw}°: {} keypoints, {on_cover} on the cover, {} inliers, keyhole {miss:.2} px off",
                features.keypoints.len(),
                m.inlier_count
            );
            report.push((yaw, on_cover, m.inlier_count, miss));
        }
        for (yaw, on_cover, inliers, miss) in report {
            if yaw == "0" {
                assert!(on_cover >= MIN_KEYPOINTS, "lock {design}: {on_cover} keypoints on the cover");
            }
            assert!(inliers >= MIN_INLIERS, "lock {design} at {yaw}°: {inliers} inliers");
            assert!(miss < MAX_KEYHOLE_PX, "lock {design} at {yaw}°: keyhole {miss:.2} px off");
        }
    }
}
