//! Sensor models against their stated parameters: exact ideal depth, and σ and invalid fraction
//! over a flat wall at 1 m and 2 m within 10 % of what each model's module doc states.

use sightline_geometry::{Distortion, PinholeCamera, Pixel, Point3, RigidTransform, Vector3};
use sightline_sim::{
    CameraDesc, CompiledScene, DepthModel, KinectV1Params, KinectV2Params, Material, SceneDesc, Shape, render_depth,
};

fn wall(distance: f64, ir: f32) -> CompiledScene {
    let mut desc = SceneDesc::default();
    let m = desc.add_material(Material::matte([0.8; 3]).with_ir(ir));
    desc.add(Shape::Plane, m, RigidTransform::from_translation(Vector3::new(0.0, 0.0, distance)));
    CompiledScene::new(&desc).unwrap()
}

fn camera(intrinsics: PinholeCamera) -> CameraDesc {
    CameraDesc { intrinsics, world_from_camera: RigidTransform::identity() }
}

/// Incidence angle of the ray through each pixel on a fronto-parallel wall.
fn thetas(intr: &PinholeCamera) -> Vec<f64> {
    let mut out = Vec::with_capacity(intr.pixel_count());
    for v in 0..intr.height {
        for u in 0..intr.width {
            out.push(intr.ray_direction(&Pixel::new(u as f64, v as f64)).z.clamp(-1.0, 1.0).acos());
        }
    }
    out
}

struct Measured {
    rms: f64,
    invalid: f64,
}

fn measure(scene: &CompiledScene, cam: &CameraDesc, model: &DepthModel, distance: f64, seeds: u64) -> Measured {
    let (mut sum2, mut n, mut invalid, mut total) = (0.0, 0usize, 0usize, 0usize);
    for seed in 0..seeds {
        let out = render_depth(scene, cam, model, seed).unwrap();
        for z in out.image.as_slice() {
            total += 1;
            if z.is_nan() {
                invalid += 1;
            } else {
                sum2 += (*z as f64 - distance).powi(2);
                n += 1;
            }
        }
    }
    Measured { rms: (sum2 / n as f64).sqrt(), invalid: invalid as f64 / total as f64 }
}

fn within(measured: f64, stated: f64, what: &str) {
    let rel = (measured - stated).abs() / stated;
    assert!(rel <= 0.10, "{what}: measured {measured:.6}, stated {stated:.6} ({:.1} % off)", rel * 100.0);
}

#[test]
fn ideal_depth_equals_the_analytic_plane() {
    // A tilted plane through (0, 0, 1.5) seen by a distorted camera.
    let normal = Vector3::new(0.3, -0.2, -1.0).normalize();
    let point = Point3::new(0.0, 0.0, 1.5);
    let mut desc = SceneDesc::default();
    let m = desc.add_material(Material::matte([0.5; 3]));
    let rotation = nalgebra::UnitQuaternion::rotation_between(&Vector3::z(), &normal).unwrap();
    desc.add(Shape::Plane, m, RigidTransform::from_parts(rotation, point.coords));
    let scene = CompiledScene::new(&desc).unwrap();
    let intr = PinholeCamera::from_fov(160, 120, 70.0, 55.0).with_distortion(Distortion {
        k1: 0.1,
        k2: -0.05,
        ..Default::default()
    });
    let out = render_depth(&scene, &camera(intr), &DepthModel::Ideal, 0).unwrap();
    let mut worst = 0.0f64;
    for v in 0..intr.height {
        for u in 0..intr.width {
            let (x, y) = intr.normalized(&Pixel::new(u as f64, v as f64));
            let ray = Vector3::new(x, y, 1.0);
            let z = normal.dot(&point.coords) / normal.dot(&ray);
            let got = out.image.get(u, v).expect("every pixel sees the plane") as f64;
            worst = worst.max((got - z).abs());
        }
    }
    assert!(worst < 1e-6, "worst ideal depth error {worst:e} m");
}

#[test]
fn kinect_v1_noise_and_dropout_match_stated_figures() {
    let p = KinectV1Params::default();
    let intr = PinholeCamera::from_fov(640, 480, 57.0, 43.0);
    let cam = camera(intr);
    let th = thetas(&intr);
    for distance in [1.0, 2.0] {
        // σ over a bright wall, stated: σ_z(z, θ) averaged in variance over the pixels.
        let scene = wall(distance, 0.8);
        let stated_sigma =
            (th.iter().map(|t| p.noise.sigma_m(distance, *t).powi(2)).sum::<f64>() / th.len() as f64).sqrt();
        let stated_invalid =
            th.iter().map(|t| p.invalid_probability(distance, *t, 0.8, 0.0)).sum::<f64>() / th.len() as f64;
        let m = measure(&scene, &cam, &DepthModel::KinectV1(p), distance, 3);
        within(m.rms, stated_sigma, &format!("kinect_v1 σ at {distance} m"));
        within(m.invalid, stated_invalid, &format!("kinect_v1 invalid fraction at {distance} m"));
        // A dark wall (black plastic, ρ_IR = 0.03) drops out as stated.
        let dark = wall(distance, 0.03);
        let stated_dark =
            th.iter().map(|t| p.invalid_probability(distance, *t, 0.03, 0.0)).sum::<f64>() / th.len() as f64;
        let m = measure(&dark, &cam, &DepthModel::KinectV1(p), distance, 1);
        within(m.invalid, stated_dark, &format!("kinect_v1 dark-wall invalid fraction at {distance} m"));
    }
    // The stated figures themselves: 1.9 mm at 1 m, 6.1 mm at 2 m (Nguyen et al. 2012).
    assert!((p.noise.sigma_m(1.0, 0.0) - 0.001884).abs() < 1e-6);
    assert!((p.noise.sigma_m(2.0, 0.0) - 0.006064).abs() < 1e-6);
}

#[test]
fn kinect_v2_noise_and_dropout_match_stated_figures() {
    let p = KinectV2Params::default();
    let intr = PinholeCamera::from_fov(512, 424, 70.6, 60.0);
    let cam = camera(intr);
    let th = thetas(&intr);
    for distance in [1.0, 2.0] {
        let scene = wall(distance, 0.8);
        let stated_sigma = (th.iter().map(|t| p.sigma_z(distance, *t).powi(2)).sum::<f64>() / th.len() as f64).sqrt();
        let stated_invalid =
            th.iter().map(|t| p.invalid_probability(distance, *t, 0.8, 0.0, 20.0)).sum::<f64>() / th.len() as f64;
        let m = measure(&scene, &cam, &DepthModel::KinectV2(p), distance, 5);
        within(m.rms, stated_sigma, &format!("kinect_v2 σ at {distance} m"));
        within(m.invalid, stated_invalid, &format!("kinect_v2 invalid fraction at {distance} m"));
        let ir = 0.02;
        let dark = wall(distance, ir);
        let stated_dark =
            th.iter().map(|t| p.invalid_probability(distance, *t, ir as f64, 0.0, 20.0)).sum::<f64>() / th.len() as f64;
        let m = measure(&dark, &cam, &DepthModel::KinectV2(p), distance, 1);
        within(m.invalid, stated_dark, &format!("kinect_v2 dark-wall invalid fraction at {distance} m"));
    }
    // Fankhauser et al. 2015 at θ = 0: 1.3 mm at 1 m, 1.7 mm at 2 m.
    assert!((p.sigma_z(1.0, 0.0) - 0.0013).abs() < 1e-9);
    assert!((p.sigma_z(2.0, 0.0) - 0.0017).abs() < 1e-9);
    // Nothing below 0.5 m.
    let near = render_depth(&wall(0.45, 0.8), &cam, &DepthModel::KinectV2(p), 0).unwrap();
    assert_eq!(near.image.invalid_fraction(), 1.0);
}

#[test]
fn kinect_v1_raw_values_follow_eq_1() {
    let intr = PinholeCamera::from_fov(64, 48, 57.0, 43.0);
    let out = render_depth(&wall(1.5, 0.8), &camera(intr), &DepthModel::kinect_v1(), 3).unwrap();
    let raw = out.raw.expect("kinect_v1 gives raw values");
    for (r, z) in raw.iter().zip(out.image.as_slice()) {
        if z.is_nan() {
            assert_eq!(*r, 0);
        } else {
            let decoded = 0.1236 * (*r as f64 / 2842.5 + 1.1863).tan();
            assert!((decoded - *z as f64).abs() < 1e-6);
        }
    }
}
