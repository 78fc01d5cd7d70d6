//! The door head scan's first steps on a real Kinect frame: the SUN RGB-D corridor frame in
//! `$SIGHTLINE_DATA/rgbd_real_tum_nyu_sun/` (see its SOURCE.txt). A wooden door fills the
//! left sixth of the 640×480 image, its lever handle near (95, 240); looking at the picture, the
//! leaf's hinge-side edge runs from about x = 2 (top) to x = 30 (bottom) and the dark frame post
//! on the handle side from about x = 100 to x = 125, both leaning about 3° (the camera's roll).
//! The corridor's other verticals (a second door at x ≈ 185, cabinets at x ≈ 390 and 460) must
//! not be taken for this door's frame.

use sightline_geometry::ransac::{RansacConfig, ransac};
use sightline_geometry::{DepthEncoding, DepthImage, PinholeCamera, PlaneEstimator, back_project, depth::DepthRange};
use sightline_vision::edges::{
    CannyConfig, DoorFrame, LineSegment, SegmentConfig, canny, detect_segments, door_frame_lines,
};
use std::path::PathBuf;

/// The paper's limit on the frame lines' angle from vertical (seed 001 §V-A).
const MAX_ANGLE_FROM_VERTICAL_DEG: f64 = 30.0;
/// A column inside the door, between its edges (read off the picture).
const DOOR_COLUMN: f64 = 60.0;

fn data(name: &str) -> PathBuf {
    let Some(dir) = std::env::var_os("SIGHTLINE_DATA") else {
        panic!("SIGHTLINE_DATA is not set (point it at the shared data folder)");
    };
    PathBuf::from(dir).join("rgbd_real_tum_nyu_sun").join(name)
}

fn door_frame() -> DoorFrame {
    let path = data("SUN_color.jpg");
    let gray = image::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).to_luma8();
    let edges = canny(&gray, &CannyConfig::default()).expect("canny");
    let segments = detect_segments(&edges.edges, &SegmentConfig::default()).expect("segments");
    door_frame_lines(&segments, DOOR_COLUMN, MAX_ANGLE_FROM_VERTICAL_DEG).expect("door frame")
}

/// Column of the segment's line at image row `y`.
fn column_at(segment: &LineSegment, y: f64) -> f64 {
    let (a, b) = (segment.start, segment.end);
    a.x + (b.x - a.x) * (y - a.y) / (b.y - a.y)
}

#[test]
#[ignore = "needs SIGHTLINE_DATA"]
fn door_frame_lines_on_the_sun_corridor() {
    let frame = door_frame();
    println!("{frame:#?}");
    for (name, line, top, bottom) in
        [("hinge edge", frame.left, 2.0, 30.0), ("handle-side post", frame.right, 100.0, 125.0)]
    {
        // Where the picture shows them, to 6 px, over most of the image height.
        for (y, expected) in [(0.0, top), (479.0, bottom)] {
            let x = column_at(&line, y);
            assert!((x - expected).abs() <= 6.0, "{name}: column {x:.1} at row {y}, expected about {expected}");
        }
        assert!(line.length >= 300.0 && line.score >= 0.9, "{name}: {line:?}");
        assert!((1.0..6.0).contains(&line.angle_from_vertical_deg()), "{name}: {line:?}");
    }
    // Both lean the same way (one camera roll).
    assert!((frame.left.angle - frame.right.angle).abs().to_degrees() < 2.0, "{frame:?}");
}

/// The door plane by the geometry crate's seeded RANSAC on the depth between the frame lines.
/// SUN RGB-D's depth is registered to the colour image; this copy gives no intrinsics, so the
/// PrimeSense defaults Open3D uses for it (fx = fy = 525, c = (319.5, 239.5)) stand in. Checked:
/// most of the door's pixels lie within 2 cm of one plane (measured 86.7 % of 9930), the plane is
/// vertical (the camera is held level to within its few degrees of roll) and faces across the
/// corridor, the door being in the left wall, seen at a grazing angle (measured normal
/// (−0.996, 0.034, −0.079) in the camera frame, 0.78 m from the camera).
#[test]
#[ignore = "needs SIGHTLINE_DATA"]
fn door_plane_between_the_frame_lines() {
    let frame = door_frame();
    let path = data("SUN_depth.png");
    let raw = image::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).into_luma16();
    let depth =
        DepthImage::from_raw(raw.width(), raw.height(), raw.as_raw(), DepthEncoding::SunBitRotatedMm, DepthRange::ANY)
            .expect("depth");
    let camera = PinholeCamera::new(640, 480, 525.0, 525.0, 319.5, 239.5);
    let cloud = back_project(&depth, &camera).expect("cloud");
    // Pixels 5 px inside both lines, every second row and column.
    let mut door = Vec::new();
    for v in (0..cloud.height).step_by(2) {
        let (left, right) = (column_at(&frame.left, f64::from(v)) + 5.0, column_at(&frame.right, f64::from(v)) - 5.0);
        for u in (0..cloud.width).step_by(2).filter(|&u| (left..right).contains(&f64::from(u))) {
            door.extend(cloud.get(u, v));
        }
    }
    assert!(door.len() > 5000, "{} door points", door.len());
    let config = RansacConfig { inlier_threshold: 0.02, max_iterations: 500, confidence: 0.999, seed: 7 };
    let fit = ransac(&PlaneEstimator, &door, &config, door.len() / 2).expect("door plane");
    let inlier_fraction = fit.inliers.len() as f64 / door.len() as f64;
    let n = fit.model.normal;
    println!("{} points, inliers {inlier_fraction:.3}, normal {n:?}, d {}", door.len(), fit.model.d);
    assert!(inlier_fraction >= 0.8, "inlier fraction {inlier_fraction}");
    assert!(n.y.abs() < 0.1, "door plane not vertical: normal {n:?}");
    assert!(n.x.abs() > 0.95, "door plane does not face across the corridor: normal {n:?}");
    assert!((0.5..1.2).contains(&fit.model.d.abs()), "door plane {} m from the camera", fit.model.d.abs());
}
