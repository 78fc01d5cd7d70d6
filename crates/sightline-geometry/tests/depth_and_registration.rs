//! Depth encodings (seed 003 Eq. 1, NYU, TUM, SUN), back-projection (Eq. 2) and color→depth
//! registration, checked against closed-form values.

use sightline_geometry::cloud::BackProjector;
use sightline_geometry::depth::{DepthRange, KINECT_V1_INVALID};
use sightline_geometry::{
    DepthEncoding, DepthImage, DepthRegistration, NoDepthReason, PinholeCamera, Pixel, Plane, Point3, Ray,
    RigidTransform, Vector3, back_project,
};

#[test]
fn kinect_v1_raw_follows_eq_1_and_inverts() {
    let e = DepthEncoding::KinectV1Raw;
    // d_m = 0.1236 tan(d_k / 2842.5 + 1.1863)
    let expected = 0.1236 * (800.0f64 / 2842.5 + 1.1863).tan();
    assert!((e.decode(800).unwrap() - expected).abs() < 1e-12);
    assert!(e.decode(0).is_none(), "0 is no reading");
    assert!(e.decode(KINECT_V1_INVALID).is_none(), "2047 is no reading");
    for metres in [0.8, 1.0, 1.7, 3.0, 4.0] {
        let raw = e.encode(metres).unwrap();
        let back = e.decode(raw).unwrap();
        // One count of quantization at distance z is about dz = z² / (0.1236 · 2842.5) m.
        let step = metres * metres / (0.1236 * 2842.5);
        assert!((back - metres).abs() <= step, "{metres} m -> {raw} -> {back} m (step {step})");
    }
    // Quantization grows with distance.
    let step_at = |m: f64| e.decode(e.encode(m).unwrap() + 1).unwrap() - e.decode(e.encode(m).unwrap()).unwrap();
    assert!(step_at(3.5) > 5.0 * step_at(1.0));
}

#[test]
fn other_encodings() {
    assert!((DepthEncoding::NyuDisparity.decode(800).unwrap() - 351.3 / 292.5).abs() < 1e-12);
    assert!(DepthEncoding::NyuDisparity.decode(2047).is_none());
    assert!((DepthEncoding::TUM.decode(5000).unwrap() - 1.0).abs() < 1e-12);
    assert_eq!(DepthEncoding::MILLIMETRES.encode(1.2345), Some(1235));
    let sun = DepthEncoding::SunBitRotatedMm;
    let raw = sun.encode(2.5).unwrap();
    assert_eq!(raw, 2500u16.rotate_left(3));
    assert!((sun.decode(raw).unwrap() - 2.5).abs() < 1e-12);
}

#[test]
fn out_of_range_and_invalid_are_nan_not_zero() {
    let raw = [0u16, 400, 1500, 4000, 9000];
    let image = DepthImage::from_raw(5, 1, &raw, DepthEncoding::MILLIMETRES, DepthRange::KINECT_V2).unwrap();
    let got: Vec<Option<f32>> = (0..5).map(|u| image.get(u, 0)).collect();
    assert_eq!(got, vec![None, None, Some(1.5), Some(4.0), None]);
    assert!((image.invalid_fraction() - 0.6).abs() < 1e-12);
    let wrong = DepthImage::from_raw(4, 1, &raw, DepthEncoding::MILLIMETRES, DepthRange::ANY);
    assert!(wrong.is_err());
}

fn wall_depth(camera: &PinholeCamera, distance: f64) -> DepthImage {
    // A wall perpendicular to the optical axis at `distance`: z is constant.
    DepthImage::new(camera.width, camera.height, vec![distance as f32; camera.pixel_count()]).unwrap()
}

#[test]
fn back_projection_is_eq_2() {
    let camera = PinholeCamera::new(64, 48, 50.0, 52.0, 31.5, 23.5);
    let mut depth = wall_depth(&camera, 2.0);
    depth.as_mut_slice()[5] = f32::NAN;
    let cloud = back_project(&depth, &camera).unwrap();
    let p = cloud.get(40, 10).unwrap();
    assert!((p.x as f64 - 2.0 * (40.0 - 31.5) / 50.0).abs() < 1e-6);
    assert!((p.y as f64 - 2.0 * (10.0 - 23.5) / 52.0).abs() < 1e-6);
    assert!(cloud.get(5, 0).is_none());
    assert_eq!(cloud.valid_count(), camera.pixel_count() - 1);
    let other = PinholeCamera::new(10, 10, 50.0, 50.0, 4.5, 4.5);
    assert!(back_project(&depth, &other).is_err(), "wrong-sized depth must be refused");
}

/// A Kinect V2-like rig: 512×424 depth at 70.6°×60°, 1920×1080 color at 84.1°×53.8°, 5 cm apart.
fn kinect_v2_rig() -> (PinholeCamera, PinholeCamera, RigidTransform) {
    let depth = PinholeCamera::from_fov(512, 424, 70.6, 60.0);
    let color = PinholeCamera::from_fov(1920, 1080, 84.1, 53.8);
    let color_from_depth = RigidTransform::from_translation(Vector3::new(0.052, 0.0, 0.0));
    (depth, color, color_from_depth)
}

#[test]
fn registration_finds_the_point_behind_a_color_pixel() {
    let (depth_camera, color_camera, color_from_depth) = kinect_v2_rig();
    let wall_z = 1.6;
    let mut depth = wall_depth(&depth_camera, wall_z);
    // A dropout hole around depth pixel (300, 200).
    for v in 190..210 {
        for u in 290..310 {
            depth.as_mut_slice()[v * 512 + u] = f32::NAN;
        }
    }
    let registration = DepthRegistration::new(&depth, &depth_camera, &color_camera, &color_from_depth).unwrap();
    // The wall in the color frame: z = wall_z (the cameras are parallel).
    let wall = Plane::from_point_normal(&Point3::new(0.0, 0.0, wall_z), &Vector3::z()).unwrap();
    for pixel in [Pixel::new(960.0, 540.0), Pixel::new(700.0, 300.0), Pixel::new(1300.0, 800.0)] {
        let point = registration.point_at(&pixel, 3).unwrap();
        let ray = Ray::from_pixel(&color_camera, &RigidTransform::identity(), &pixel);
        let truth = ray.intersect_plane(&wall).unwrap();
        assert!((point - truth).norm() < 1e-4, "{pixel:?}: {point:?} vs {truth:?}");
    }
    // The far left of the color image is outside the narrower depth view.
    let outside = registration.point_at(&Pixel::new(5.0, 540.0), 3).unwrap_err();
    assert_eq!(outside.reason, NoDepthReason::OutsideDepthView);
    // The hole: project depth pixel (300, 200) into color.
    let hole_point = color_from_depth * depth_camera.unproject(&Pixel::new(300.0, 200.0), wall_z);
    let hole_pixel = color_camera.project(&hole_point).unwrap();
    let hole = registration.point_at(&hole_pixel, 3).unwrap_err();
    assert_eq!(hole.reason, NoDepthReason::InvalidDepth);
    let off_image = registration.point_at(&Pixel::new(-10.0, 5.0), 3).unwrap_err();
    assert_eq!(off_image.reason, NoDepthReason::OutsideColorImage);

    // Registered for a window only: the same answers inside it (window edges included), a
    // reason outside it.
    let projector = BackProjector::new(&depth_camera);
    let window = [600, 250, 1400, 850];
    let part =
        DepthRegistration::with_projector_in(&depth, &projector, &color_camera, &color_from_depth, window).unwrap();
    for pixel in
        [Pixel::new(960.0, 540.0), Pixel::new(700.0, 300.0), Pixel::new(1300.0, 800.0), Pixel::new(600.0, 250.0)]
    {
        assert_eq!(part.point_at(&pixel, 3).unwrap(), registration.point_at(&pixel, 3).unwrap(), "{pixel:?}");
    }
    assert_eq!(part.point_at(&hole_pixel, 3).unwrap_err().reason, NoDepthReason::InvalidDepth);
    let beyond = part.point_at(&Pixel::new(1500.0, 540.0), 3).unwrap_err();
    assert_eq!(beyond.reason, NoDepthReason::OutsideRegisteredWindow);
    // A window past the image is clipped, not a panic.
    let clipped = DepthRegistration::with_projector_in(
        &depth,
        &projector,
        &color_camera,
        &color_from_depth,
        [1000, 700, 5000, 5000],
    )
    .unwrap();
    assert!(clipped.point_at(&Pixel::new(1200.0, 1070.0), 1).is_ok());
}

/// A window's registration holds, pixel for pixel, what the whole frame's holds there — with
/// lens distortion on both cameras, a rotated baseline and a slanted, stepped surface, so that
/// the shortcut which skips points far from the window must not skip one that lands in it.
#[test]
fn a_window_registers_what_the_whole_frame_registers_there() {
    use sightline_geometry::Distortion;
    let lens = Distortion { k1: 0.09, k2: -0.25, p1: 0.002, p2: -0.001, k3: 0.09 };
    let depth_camera = PinholeCamera::from_fov(512, 424, 70.6, 60.0).with_distortion(lens);
    let color_camera = PinholeCamera::from_fov(1920, 1080, 84.1, 53.8).with_distortion(Distortion {
        k1: 0.02,
        k2: -0.03,
        p1: 0.001,
        ..Distortion::default()
    });
    let color_from_depth = RigidTransform::from_parts(
        nalgebra::UnitQuaternion::from_euler_angles(0.01, -0.02, 0.005),
        Vector3::new(0.052, 0.003, -0.002),
    );
    let metres: Vec<f32> = (0..424 * 512)
        .map(|i| {
            let (u, v) = ((i % 512) as f32, (i / 512) as f32);
            let step = if (200.0..260.0).contains(&u) && (150.0..230.0).contains(&v) { -0.4 } else { 0.0 };
            if i % 97 == 0 { f32::NAN } else { 1.2 + 0.002 * u + 0.001 * v + step }
        })
        .collect();
    let depth = DepthImage::new(512, 424, metres).unwrap();
    let projector = BackProjector::new(&depth_camera);
    let whole = DepthRegistration::with_projector(&depth, &projector, &color_camera, &color_from_depth).unwrap();
    for window in [[700, 300, 1150, 720], [0, 0, 240, 200], [1700, 900, 1920, 1080]] {
        let part =
            DepthRegistration::with_projector_in(&depth, &projector, &color_camera, &color_from_depth, window).unwrap();
        let mut seen = 0;
        for v in window[1]..window[3] {
            for u in window[0]..window[2] {
                let pixel = Pixel::new(f64::from(u), f64::from(v));
                let (a, b) = (part.median_z(&pixel, 0).ok(), whole.median_z(&pixel, 0).ok());
                assert_eq!(a, b, "window {window:?}, pixel ({u}, {v})");
                seen += usize::from(a.is_some());
            }
        }
        assert!(seen > 0, "window {window:?} registered nothing");
    }
}
