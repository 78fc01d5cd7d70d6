//! The per-part analysis on analytic depth images: every pixel's depth is the exact distance,
//! along the optical axis, to the nearest of known planes along its ray — the sheet (`z = 0`)
//! with its cut-outs, the parts' tops, the floor `floor_depth_m` below — so tilt, tilt direction
//! and heights have an exact ground truth. Without sensor noise the only errors left are the
//! f32 depths (below 1 µm at 1.3 m), hence the tight tolerances.

use super::SheetAnalyzer;
use crate::sheet::{FrameMean, Layout, Part, PartResult, PartShape, PartState, SheetConfig};
use nalgebra::{Point3, Rotation3, Unit, Vector3};
use sightline_geometry::{DepthImage, PinholeCamera, Pixel, RigidTransform};

/// A rectangle of a plane in the base frame: the points `centre + rotation · (x, y, 0)` with
/// `|x| ≤ half[0]`, `|y| ≤ half[1]`.
struct Plate {
    centre: Point3<f64>,
    rotation: Rotation3<f64>,
    half: [f64; 2],
}

impl Plate {
    /// A part's top lying flat at height `z`, `[dx, dy]` off its centre in the layout.
    fn flat(part: &Part, offset: [f64; 2], z: f64) -> Self {
        Self::tilted(part, offset, z, Vector3::x(), 0.0)
    }

    /// A part's top turned by `angle_deg` about the horizontal `axis` through its centre.
    fn tilted(part: &Part, offset: [f64; 2], z: f64, axis: Vector3<f64>, angle_deg: f64) -> Self {
        Self {
            centre: Point3::new(part.x_m + offset[0], part.y_m + offset[1], z),
            rotation: Rotation3::from_axis_angle(&Unit::new_normalize(axis), angle_deg.to_radians()),
            half: [0.5 * part.width_m, 0.5 * part.height_m],
        }
    }

    /// The plate's upward unit normal.
    fn normal(&self) -> Vector3<f64> {
        self.rotation * Vector3::z()
    }

    /// The ray parameter `t > 0` where `origin + t·direction` meets the plate, if it does.
    fn hit(&self, origin: &Point3<f64>, direction: &Vector3<f64>) -> Option<f64> {
        let n = self.normal();
        let t = n.dot(&(self.centre - origin)) / n.dot(direction);
        let local = self.rotation.inverse() * (origin + t * direction - self.centre);
        (t > 0.0 && local.x.abs() <= self.half[0] && local.y.abs() <= self.half[1]).then_some(t)
    }
}

/// The sheet at `z = 0` with one cut-out per layout part, the parts' tops, the floor.
struct Scene<'a> {
    layout: &'a Layout,
    plates: &'a [Plate],
    floor_z: f64,
}

impl Scene<'_> {
    /// The nearest `t > 0` along `origin + t·direction` (base frame), `None` for no surface.
    fn nearest(&self, origin: &Point3<f64>, direction: &Vector3<f64>) -> Option<f64> {
        let at_height = |z: f64| Some((z - origin.z) / direction.z).filter(|t| *t > 0.0);
        let sheet = at_height(0.0).filter(|&t| {
            let p = origin + t * direction;
            !self
                .layout
                .parts
                .iter()
                .any(|q| (p.x - q.x_m).abs() <= 0.5 * q.width_m && (p.y - q.y_m).abs() <= 0.5 * q.height_m)
        });
        let plates = self.plates.iter().filter_map(|plate| plate.hit(origin, direction));
        [sheet, at_height(self.floor_z)].into_iter().flatten().chain(plates).min_by(f64::total_cmp)
    }

    /// The depth image of the scene: along the ray `(x, y, 1)` of each pixel (camera frame) the
    /// ray parameter is the depth along the optical axis.
    fn render(&self, camera: &PinholeCamera, base_from_camera: &RigidTransform) -> DepthImage {
        let origin = Point3::from(base_from_camera.translation());
        let rotation = base_from_camera.rotation_matrix();
        let depth = (0..camera.height)
            .flat_map(|v| (0..camera.width).map(move |u| (u, v)))
            .map(|(u, v)| {
                let (x, y) = camera.normalized(&Pixel::new(f64::from(u), f64::from(v)));
                self.nearest(&origin, &(rotation * Vector3::new(x, y, 1.0))).map_or(f32::NAN, |t| t as f32)
            })
            .collect();
        DepthImage::new(camera.width, camera.height, depth).expect("camera-sized")
    }
}

/// A Kinect v1 (640 × 480, f = 575 px) 1.3 m above the sheet, looking down at it nearly
/// straight, its image x along base x and its image up along base y.
fn camera() -> (PinholeCamera, RigidTransform) {
    let camera = PinholeCamera::new(640, 480, 575.0, 575.0, 319.5, 239.5);
    let eye = Point3::new(0.0, -0.05, 1.3);
    let base_from_camera = RigidTransform::look_at(eye, Point3::origin(), Vector3::y()).expect("pose");
    (camera, base_from_camera)
}

/// A rectangular part of the layout.
fn part(id: u32, x_m: f64, y_m: f64, width_m: f64, height_m: f64) -> Part {
    Part { id, x_m, y_m, shape: PartShape::Rectangle, width_m, height_m, outline_m: Vec::new() }
}

/// Analyses `depth` (its own temporal mean over `mean_frames` when given) of `layout`.
fn analyze(layout: &Layout, depth: &DepthImage, mean_frames: Option<usize>) -> Vec<PartResult> {
    let (camera, base_from_camera) = camera();
    let analyzer = SheetAnalyzer::new(&camera, base_from_camera, layout, &SheetConfig::default()).expect("analyzer");
    let mean = mean_frames.map(|frames| FrameMean { depth, frames });
    analyzer.analyze(depth, mean).expect("analysis")
}

fn floor_z() -> f64 {
    let config = SheetConfig::default();
    config.sheet_z_m - config.floor_depth_m
}

/// The angle between two directions, degrees.
fn angle_deg(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.angle(b).to_degrees()
}

/// An aligned part standing 2 mm proud of the sheet and a 120 × 80 mm part tilted 15° about a
/// horizontal axis 30° from base x, both in their cut-outs.
fn aligned_and_tilted() -> (Layout, Vec<Plate>) {
    let layout = Layout::new(vec![part(1, -0.12, -0.06, 0.1, 0.1), part(2, 0.12, -0.06, 0.12, 0.08)]).expect("layout");
    let axis = Vector3::new(30f64.to_radians().cos(), 30f64.to_radians().sin(), 0.0);
    let plates = vec![
        Plate::flat(&layout.parts[0], [0.0, 0.0], 0.002),
        Plate::tilted(&layout.parts[1], [0.0; 2], 0.0, axis, 15.0),
    ];
    (layout, plates)
}

/// Checks the aligned part 1 and the tilted part 2 of [`aligned_and_tilted`] against `plates`.
fn assert_true_planes(results: &[PartResult], plates: &[Plate]) {
    let aligned = &results[0];
    assert_eq!(aligned.state, PartState::Aligned, "{}", aligned.reason);
    assert!(aligned.pickable && aligned.approach_pose.is_none());
    let tilt = aligned.tilt_deg.expect("tilt");
    assert!(tilt < 0.1, "aligned part reads {tilt}°");
    // The fitted plane passes 2 mm above the sheet at the part's centre, where the pose is.
    let height = aligned.height_m.expect("height");
    assert!((height - 0.002).abs() < 1e-4, "height {height} m");
    let pose = aligned.pose.expect("pose").translation();
    assert!((pose - Vector3::new(-0.12, -0.06, 0.002)).norm() < 1e-4, "pose at {pose}");

    let tilted = &results[1];
    assert_eq!(tilted.state, PartState::Tilted, "{}", tilted.reason);
    assert!(tilted.pickable && tilted.approach_pose.is_some());
    let truth = plates[1].normal();
    let tilt = tilted.tilt_deg.expect("tilt");
    assert!((tilt - 15.0).abs() < 0.2, "tilted part reads {tilt}°");
    let normal = Vector3::from(tilted.normal.expect("normal"));
    assert!(angle_deg(&normal, &truth) < 0.2, "normal {normal} vs {truth}");
    // It slopes down to the side of the axis the normal leans to: 30° − 90° from base x.
    let direction = tilted.tilt_direction_deg.expect("direction");
    let expected = truth.y.atan2(truth.x).to_degrees();
    assert!((expected + 60.0).abs() < 1e-9, "ground truth {expected}°");
    assert!((direction - expected).abs() < 1.0, "direction {direction}° vs {expected}°");
}

#[test]
fn aligned_and_tilted_parts_read_their_true_planes() {
    let (layout, plates) = aligned_and_tilted();
    let (camera, base_from_camera) = camera();
    let depth = Scene { layout: &layout, plates: &plates, floor_z: floor_z() }.render(&camera, &base_from_camera);
    assert_true_planes(&analyze(&layout, &depth, None), &plates);
}

/// Invalid pixels (NaN: no reading) over a tenth of the image and a hole in the middle of the
/// aligned part are dropped, not measured: the verdicts and planes stand.
#[test]
fn nan_depth_pixels_are_tolerated() {
    let (layout, plates) = aligned_and_tilted();
    let (camera, base_from_camera) = camera();
    let mut depth = Scene { layout: &layout, plates: &plates, floor_z: floor_z() }.render(&camera, &base_from_camera);
    let centre = camera.project(&base_from_camera.inverse().transform_point(&Point3::new(-0.12, -0.06, 0.002)));
    let centre = centre.expect("in view");
    let width = camera.width as usize;
    for (i, z) in depth.as_mut_slice().iter_mut().enumerate() {
        let (u, v) = ((i % width) as f64, (i / width) as f64);
        if i % 10 == 3 || ((u - centre.x).abs() < 6.0 && (v - centre.y).abs() < 6.0) {
            *z = f32::NAN;
        }
    }
    let results = analyze(&layout, &depth, None);
    for r in &results {
        assert!(r.valid_points < r.circle_pixels * 9 / 10, "part {}: {} of {}", r.id, r.valid_points, r.circle_pixels);
    }
    assert_true_planes(&results, &plates);
}

/// Two empty cut-outs: below the first only floor, below the second the part, fallen flat
/// straight down (its edges on the landing grid's cell edges, so that its place covers its top
/// alone). On the temporal mean of `second_look_frames` the first is never pickable and reads
/// bare floor (0 mm); the second is `fallen`, found in its place, its top 3 mm (its thickness)
/// above the floor.
#[test]
fn empty_cut_outs_are_never_pickable_and_a_fallen_part_is_found_below_its_own() {
    let layout = Layout::new(vec![part(3, -0.12, 0.08, 0.1, 0.1), part(4, 0.12, 0.08, 0.115, 0.085)]).expect("layout");
    let config = SheetConfig::default();
    let fallen = Plate::flat(&layout.parts[1], [0.0; 2], floor_z() + config.thickness_m);
    let (camera, base_from_camera) = camera();
    let depth = Scene { layout: &layout, plates: &[fallen], floor_z: floor_z() }.render(&camera, &base_from_camera);
    let results = analyze(&layout, &depth, Some(config.second_look_frames));

    let empty = &results[0];
    assert!(
        matches!(empty.state, PartState::Absent | PartState::FallenOrAbsent),
        "{:?}: {}",
        empty.state,
        empty.reason
    );
    assert!(!empty.pickable && empty.pose.is_none());
    let height = empty.floor_height_mm.expect("floor seen");
    assert!(height.abs() < 0.01, "bare floor at {height} mm");
    assert!(empty.floor_score.expect("score") < 0.0, "{}", empty.reason);

    let fell = &results[1];
    assert_eq!(fell.state, PartState::Fallen, "{}", fell.reason);
    assert!(!fell.pickable && fell.pose.is_none());
    let height = fell.floor_height_mm.expect("floor seen");
    assert!((height - 1000.0 * config.thickness_m).abs() < 0.01, "fallen part's top at {height} mm");
    let [dx, dy, _] = fell.floor_place.expect("place");
    assert!(dx.hypot(dy) <= 1000.0 * super::landing::CELL_M, "found {dx:+.0}, {dy:+.0} mm off");
}

/// A part of the layout whose footprint lies outside the image is `not_visible`; the one in view
/// is measured as usual.
#[test]
fn a_part_outside_the_image_is_not_visible() {
    let layout = Layout::new(vec![part(1, -0.12, -0.06, 0.1, 0.1), part(5, 1.5, 0.0, 0.1, 0.1)]).expect("layout");
    let plates = vec![Plate::flat(&layout.parts[0], [0.0; 2], 0.0)];
    let (camera, base_from_camera) = camera();
    let depth = Scene { layout: &layout, plates: &plates, floor_z: floor_z() }.render(&camera, &base_from_camera);
    let results = analyze(&layout, &depth, None);
    assert_eq!(results[0].state, PartState::Aligned, "{}", results[0].reason);
    let outside = &results[1];
    assert_eq!(outside.state, PartState::NotVisible, "{}", outside.reason);
    assert!(!outside.pickable && outside.pose.is_none());
    assert_eq!(outside.circle_pixels, 0);
    assert!(outside.reason.contains("0 % of the part's footprint lies inside the image"), "{}", outside.reason);
}

#[test]
fn a_depth_image_of_another_size_is_refused_with_both_sizes() {
    let layout = Layout::new(vec![part(1, -0.12, -0.06, 0.1, 0.1)]).expect("layout");
    let (camera, base_from_camera) = camera();
    let analyzer = SheetAnalyzer::new(&camera, base_from_camera, &layout, &SheetConfig::default()).expect("analyzer");
    let depth = DepthImage::new(320, 240, vec![1.3; 320 * 240]).expect("depth");
    let error = analyzer.analyze(&depth, None).expect_err("wrong size").to_string();
    assert!(error.contains("320x240") && error.contains("640x480"), "{error}");
}
