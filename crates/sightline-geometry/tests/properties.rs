//! Property tests of the geometry core: each would fail on a sign, frame or convention error.

use nalgebra::{UnitQuaternion, Vector3 as V3};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sightline_geometry::{
    Distortion, PinholeCamera, Pixel, Plane, PlaneEstimator, Point3, PoseFormat, RansacConfig, RigidTransform, Vector3,
    fit_plane, kabsch, ransac, tool_frame,
};

fn rotation_strategy() -> impl Strategy<Value = UnitQuaternion<f64>> {
    (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0).prop_filter_map("non-zero quaternion", |(w, x, y, z)| {
        let q = nalgebra::Quaternion::new(w, x, y, z);
        (q.norm() > 0.1).then(|| UnitQuaternion::from_quaternion(q))
    })
}

fn transform_strategy() -> impl Strategy<Value = RigidTransform> {
    (rotation_strategy(), -2.0f64..2.0, -2.0f64..2.0, -2.0f64..2.0)
        .prop_map(|(q, x, y, z)| RigidTransform::from_parts(q, Vector3::new(x, y, z)))
}

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    // Box–Muller.
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn project_then_unproject_returns_the_point(
        x in -1.0f64..1.0, y in -0.8f64..0.8, z in 0.3f64..5.0,
        k1 in -0.2f64..0.2, k2 in -0.05f64..0.05, p1 in -0.002f64..0.002, p2 in -0.002f64..0.002,
    ) {
        let camera = PinholeCamera::new(640, 480, 525.0, 523.0, 319.5, 239.5)
            .with_distortion(Distortion { k1, k2, p1, p2, k3: 0.0 });
        let p = Point3::new(x * z * 0.6, y * z * 0.45, z);
        let pixel = camera.project(&p).unwrap();
        let back = camera.unproject(&pixel, z);
        prop_assert!((back - p).norm() < 1e-7 * z.max(1.0), "{p:?} -> {pixel:?} -> {back:?}");
    }

    #[test]
    fn ray_through_projected_pixel_passes_through_the_point(x in -1.0f64..1.0, y in -1.0f64..1.0, z in 0.5f64..4.0) {
        let camera = PinholeCamera::from_fov(512, 424, 70.6, 60.0);
        let p = Point3::new(x, y, z);
        if let Some(pixel) = camera.project(&p) {
            let direction = camera.ray_direction(&pixel);
            prop_assert!((direction.cross(&p.coords.normalize())).norm() < 1e-9);
        }
    }

    #[test]
    fn kabsch_recovers_rigid_motion_under_noise(truth in transform_strategy(), seed in 0u64..1000) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let sigma = 0.001;
        let a: Vec<Point3> = (0..50)
            .map(|_| Point3::new(rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5), rng.random_range(0.5..1.5)))
            .collect();
        let b: Vec<Point3> = a
            .iter()
            .map(|p| truth * *p + sigma * Vector3::new(gaussian(&mut rng), gaussian(&mut rng), gaussian(&mut rng)))
            .collect();
        let fit = kabsch(&a, &b).unwrap();
        let (angle, offset) = fit.b_from_a.distance_to(&truth);
        prop_assert!(angle.to_degrees() < 0.3, "rotation off by {} deg", angle.to_degrees());
        prop_assert!(offset < 0.003, "translation off by {offset} m");
        prop_assert!((fit.rms_m - sigma * 3f64.sqrt()).abs() < 0.6 * sigma, "rms {}", fit.rms_m);
        prop_assert!((fit.b_from_a.rotation_matrix().determinant() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn kabsch_never_returns_a_reflection(seed in 0u64..500) {
        // A mirrored copy is best fit by a reflection; Kabsch must return a proper rotation.
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let a: Vec<Point3> = (0..10).map(|_| Point3::new(rng.random(), rng.random(), rng.random())).collect();
        let b: Vec<Point3> = a.iter().map(|p| Point3::new(-p.x, p.y, p.z)).collect();
        let fit = kabsch(&a, &b).unwrap();
        prop_assert!((fit.b_from_a.rotation_matrix().determinant() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn plane_fit_recovers_random_planes(
        nx in -1.0f64..1.0, ny in -1.0f64..1.0, nz in 0.2f64..1.0, offset in -2.0f64..2.0, seed in 0u64..1000,
    ) {
        let truth = Plane::from_point_normal(&Point3::new(0.0, 0.0, offset), &Vector3::new(nx, ny, nz)).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (u, v) = orthonormal_basis(&truth.normal);
        let sigma = 0.002;
        let points: Vec<Point3> = (0..400)
            .map(|_| {
                let (s, t) = (rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
                truth.point() + s * u + t * v + sigma * gaussian(&mut rng) * truth.normal
            })
            .collect();
        let fit = fit_plane(points.iter().copied()).unwrap();
        prop_assert!(fit.plane.angle_to(&truth).to_degrees() < 0.5);
        prop_assert!((fit.rms_m - sigma).abs() < 0.25 * sigma, "rms {}", fit.rms_m);
        for p in &points {
            prop_assert!(fit.plane.signed_distance(p).abs() < 8.0 * sigma);
        }
    }

    #[test]
    fn pose_encodings_round_trip(pose in transform_strategy()) {
        for format in PoseFormat::ALL {
            let encoded = format.encode(&pose);
            prop_assert_eq!(encoded.values.len(), format.value_count());
            let decoded = format.decode(&encoded.values).unwrap();
            let (angle, offset) = decoded.distance_to(&pose);
            prop_assert!(angle < 1e-9 && offset < 1e-9, "{format}: {angle} rad, {offset} m");
        }
    }

    #[test]
    fn tool_frame_z_is_the_normal(nx in -0.9f64..0.9, ny in -0.9f64..0.9) {
        let normal = Vector3::new(nx, ny, 1.0).normalize();
        let q = tool_frame(&normal, &Vector3::x()).unwrap();
        let r = q.to_rotation_matrix();
        prop_assert!((r * Vector3::z() - normal).norm() < 1e-12);
        // x stays in the plane spanned by the normal and the reference axis (Eq. 4–5).
        prop_assert!((r * Vector3::x()).dot(&normal.cross(&Vector3::x())).abs() < 1e-12);
    }
}

fn orthonormal_basis(n: &Vector3) -> (V3<f64>, V3<f64>) {
    let helper = if n.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let u = n.cross(&helper).normalize();
    (u, n.cross(&u))
}

fn noisy_plane_cloud(seed: u64, outlier_fraction: f64) -> (Plane, Vec<nalgebra::Point3<f32>>) {
    let truth = Plane::from_point_normal(&Point3::new(0.0, 0.0, 1.5), &Vector3::new(0.2, -0.5, -1.0)).unwrap();
    let (u, v) = orthonormal_basis(&truth.normal);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let points = (0..20_000)
        .map(|_| {
            if rng.random_bool(outlier_fraction) {
                Point3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(0.5..4.0))
            } else {
                let (s, t) = (rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
                truth.point() + s * u + t * v + 0.002 * gaussian(&mut rng) * truth.normal
            }
        })
        .map(|p| p.cast::<f32>())
        .collect();
    (truth, points)
}

#[test]
fn ransac_survives_half_outliers_and_is_reproducible() {
    let (truth, points) = noisy_plane_cloud(7, 0.5);
    let config = RansacConfig { inlier_threshold: 0.008, max_iterations: 1000, confidence: 0.999, seed: 42 };
    let first = ransac(&PlaneEstimator, &points, &config, 100).unwrap();
    let second = ransac(&PlaneEstimator, &points, &config, 100).unwrap();
    assert_eq!(first.inliers, second.inliers);
    assert_eq!(first.iterations, second.iterations);
    assert_eq!(first.model, second.model);
    let angle = first.model.angle_to(&truth).to_degrees();
    assert!(angle < 0.2, "normal off by {angle} deg");
    let fraction = first.inliers.len() as f64 / points.len() as f64;
    assert!((0.48..0.56).contains(&fraction), "inlier fraction {fraction}");
    // Adaptive stop: at ~50 % inliers and m = 3, about 52 hypotheses suffice for 0.999.
    assert!(first.iterations < 200, "{} iterations", first.iterations);
    let other_seed = ransac(&PlaneEstimator, &points, &RansacConfig { seed: 43, ..config }, 100).unwrap();
    assert!(other_seed.model.angle_to(&truth).to_degrees() < 0.2);
}

#[test]
fn ransac_reports_too_few_inliers() {
    let (_, points) = noisy_plane_cloud(3, 1.0);
    let config = RansacConfig { inlier_threshold: 0.001, max_iterations: 50, confidence: 0.99, seed: 1 };
    let error = ransac(&PlaneEstimator, &points, &config, 5_000).unwrap_err();
    assert!(matches!(error, sightline_geometry::RansacError::TooFewInliers { needed: 5_000, .. }), "{error}");
}

#[test]
fn ray_plane_intersection_matches_seed_001_eq_4() {
    let camera = PinholeCamera::new(640, 480, 525.0, 525.0, 319.5, 239.5);
    let base_from_camera =
        RigidTransform::look_at(Point3::new(0.0, 0.0, 1.5), Point3::new(2.0, 0.0, 1.5), Vector3::z()).unwrap();
    let door = Plane::from_point_normal(&Point3::new(2.0, 0.0, 0.0), &Vector3::x()).unwrap();
    let target = Point3::new(2.0, 0.3, 1.1);
    let pixel = camera.project(&(base_from_camera.inverse() * target)).unwrap();
    let ray = sightline_geometry::Ray::from_pixel(&camera, &base_from_camera, &pixel);
    let hit = ray.intersect_plane(&door).unwrap();
    assert!((hit - target).norm() < 1e-9, "{hit:?}");
    let behind = sightline_geometry::Ray::new(Point3::new(3.0, 0.0, 0.0), Vector3::x()).unwrap();
    assert!(behind.intersect_plane(&door).is_none());
    let _ = Pixel::new(0.0, 0.0);
}

#[test]
fn look_at_keeps_the_image_upright() {
    // Looking along +x with z up: a point above the axis is in the upper half of the image
    // (smaller v) and a point to the right (−y) has larger u.
    let camera = PinholeCamera::new(640, 480, 525.0, 525.0, 319.5, 239.5);
    let world_from_camera =
        RigidTransform::look_at(Point3::new(0.0, 0.0, 1.0), Point3::new(3.0, 0.0, 1.0), Vector3::z()).unwrap();
    let camera_from_world = world_from_camera.inverse();
    let above = camera.project(&(camera_from_world * Point3::new(3.0, 0.0, 1.5))).unwrap();
    let right = camera.project(&(camera_from_world * Point3::new(3.0, -0.5, 1.0))).unwrap();
    assert!(above.y < 239.5 && (above.x - 319.5).abs() < 1e-9, "{above:?}");
    assert!(right.x > 319.5 && (right.y - 239.5).abs() < 1e-9, "{right:?}");
    assert!((world_from_camera.rotation_matrix().determinant() - 1.0).abs() < 1e-12);
}

#[test]
fn ransac_refuses_settings_that_cannot_give_a_model() {
    let (_, points) = noisy_plane_cloud(3, 1.0);
    let good = RansacConfig { inlier_threshold: 0.01, max_iterations: 100, confidence: 0.99, seed: 1 };
    assert!(ransac(&PlaneEstimator, &points, &good, 3).is_ok());
    for (config, name) in [
        (RansacConfig { max_iterations: 0, ..good }, "max_iterations"),
        (RansacConfig { inlier_threshold: f64::INFINITY, ..good }, "inlier_threshold"),
        (RansacConfig { inlier_threshold: 0.0, ..good }, "inlier_threshold"),
        (RansacConfig { inlier_threshold: f64::NAN, ..good }, "inlier_threshold"),
        (RansacConfig { confidence: 1.0, ..good }, "confidence"),
    ] {
        let error = ransac(&PlaneEstimator, &points, &config, 3).unwrap_err();
        assert!(
            matches!(error, sightline_geometry::RansacError::InvalidConfig { name: n, .. } if n == name),
            "{error}"
        );
    }
}

#[test]
fn cameras_and_depth_figures_that_no_sensor_has_are_refused() {
    use sightline_geometry::depth::DepthRange;
    use sightline_geometry::{DepthEncoding, Distortion};
    let kinect = PinholeCamera::new(640, 480, 525.0, 525.0, 319.5, 239.5);
    assert!(kinect.validate().is_ok());
    // A real barrel lens (an OpenCV calibration of a wide camera) passes.
    let wide = kinect.with_distortion(Distortion { k1: -0.28, k2: 0.08, p1: 0.001, p2: -0.0005, k3: 0.0 });
    assert!(wide.validate().is_ok());
    let refused = [
        (PinholeCamera { fx: 1e-300, ..kinect }, "fx"),
        (PinholeCamera { fy: 1e12, ..kinect }, "fy"),
        (PinholeCamera { cx: f64::NAN, ..kinect }, "cx"),
        (PinholeCamera { cy: 1e6, ..kinect }, "cy"),
        (kinect.with_distortion(Distortion { k1: 1000.0, ..Distortion::default() }), "distortion"),
        // Strong barrel distortion folds the image over before its corners.
        (kinect.with_distortion(Distortion { k1: -2.0, ..Distortion::default() }), "distortion"),
        (kinect.with_distortion(Distortion { p1: f64::INFINITY, ..Distortion::default() }), "p1"),
    ];
    for (camera, name) in refused {
        let error = camera.validate().unwrap_err().to_string();
        assert!(error.contains(name), "{name}: {error}");
    }
    for scale in [0.0, -0.001, f64::NAN, 5.0] {
        let error = DepthEncoding::Scaled { metres_per_unit: scale }.validate().unwrap_err().to_string();
        assert!(error.contains("metres_per_unit"), "{error}");
    }
    assert!(DepthEncoding::TUM.validate().is_ok());
    assert!(DepthRange::KINECT_V1.validate().is_ok() && DepthRange::ANY.validate().is_ok());
    for (min_m, max_m) in [(2.0, 1.0), (f64::NAN, 1.0), (-1.0, 1.0), (1.0, 1.0)] {
        let error = DepthRange { min_m, max_m }.validate().unwrap_err().to_string();
        assert!(error.contains("depth_range"), "{error}");
    }
}
