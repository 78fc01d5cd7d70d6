use super::*;
use crate::homography::rectangle_corners;
use crate::{PlanarConfig, match_planar};
use image::Luma;
use imageproc::geometric_transformations::{Interpolation, Projection, warp};

use crate::synthetic::textured_scene as textured;

#[test]
fn detects_requested_number_inside_the_image_deterministically() {
    let img = textured(640, 480, 1);
    let cfg = OrbConfig { n_features: 500, ..OrbConfig::default() };
    let f = detect_and_compute(&img, &cfg).expect("features");
    assert!(f.len() > 400 && f.len() <= 500, "{} keypoints", f.len());
    assert_eq!(f.descriptors.len(), f.len());
    assert_eq!((f.width, f.height), (640, 480));
    for kp in &f.keypoints {
        assert!(kp.x >= EDGE as f32 - 1.0 && kp.x <= 640.0 - EDGE as f32, "{kp:?}");
        assert!(kp.y >= EDGE as f32 - 1.0 && kp.y <= 480.0 - EDGE as f32, "{kp:?}");
        assert!(kp.angle.abs() <= std::f32::consts::PI + 1e-6);
    }
    assert!(f.keypoints.iter().any(|k| k.level > 2), "coarse levels contribute");
    assert_eq!(detect_and_compute(&img, &cfg).expect("features"), f);
}

#[test]
fn grid_spreads_keypoints_into_low_contrast_regions() {
    // Strong texture on the left, the same texture at 1/6 contrast on the right.
    let strong = textured(640, 480, 2);
    let img = GrayImage::from_fn(640, 480, |x, y| {
        let v = strong.get_pixel(x, y)[0];
        if x < 320 { Luma([v]) } else { Luma([(100 + i32::from(v) / 6) as u8]) }
    });
    let f = detect_and_compute(&img, &OrbConfig { n_features: 500, ..OrbConfig::default() }).expect("features");
    let right = f.keypoints.iter().filter(|k| k.x > 330.0).count();
    let share = right as f64 / f.len() as f64;
    println!("{} keypoints, {:.0}% in the weak half", f.len(), 100.0 * share);
    assert!(share > 0.25, "weak half starved: {:.1}%", 100.0 * share);
}

#[test]
fn bad_inputs_are_typed_errors() {
    let cfg = OrbConfig::default();
    assert_eq!(detect_and_compute(&GrayImage::new(0, 0), &cfg), Err(VisionError::EmptyImage { width: 0, height: 0 }));
    assert_eq!(
        detect_and_compute(&GrayImage::new(30, 200), &cfg),
        Err(VisionError::ImageTooSmall { width: 30, height: 200, min_width: 39, min_height: 39 })
    );
    assert_eq!(
        detect_and_compute(&GrayImage::from_pixel(200, 100, Luma([128])), &cfg),
        Err(VisionError::NoFeatures { width: 200, height: 100, fast_threshold: 20 })
    );
    assert!(matches!(
        detect_and_compute(&textured(100, 100, 3), &OrbConfig { scale_factor: 1.0, ..cfg }),
        Err(VisionError::InvalidParameter { name: "scale_factor", .. })
    ));
    // The smallest accepted image works (or reports no features, never panics).
    let tiny = textured(MIN_IMAGE_SIDE, MIN_IMAGE_SIDE, 4);
    match detect_and_compute(&tiny, &cfg) {
        Ok(f) => assert!(f.keypoints.iter().all(|k| k.x >= 18.0 && k.x <= 20.0)),
        Err(e) => assert!(matches!(e, VisionError::NoFeatures { .. }), "{e}"),
    }
}

#[test]
fn rotated_and_scaled_copy_gives_the_true_homography() {
    let (w, h) = (640u32, 480u32);
    let img = textured(w, h, 5);
    // scene_from_reference: rotate 30° and scale 1.2 about the image centre.
    let (s, c) = 30f64.to_radians().sin_cos();
    let k = 1.2;
    let (cx, cy) = (f64::from(w) / 2.0, f64::from(h) / 2.0);
    let m = nalgebra::Matrix3::new(
        k * c,
        -k * s,
        cx - k * (c * cx - s * cy),
        k * s,
        k * c,
        cy - k * (s * cx + c * cy),
        0.0,
        0.0,
        1.0,
    );
    let truth = crate::homography::Homography::from_matrix(m).expect("regular");
    let proj = Projection::from_matrix(std::array::from_fn(|i| m[(i / 3, i % 3)] as f32)).expect("invertible");
    let scene =
        warp(&img, proj, Interpolation::Bilinear, imageproc::geometric_transformations::Border::Constant(Luma([0])));
    let cfg = OrbConfig { n_features: 1500, ..OrbConfig::default() };
    let reference = detect_and_compute(&img, &cfg).expect("reference features");
    let found = detect_and_compute(&scene, &cfg).expect("scene features");
    let planar = match_planar(&reference, &found, &PlanarConfig::default()).expect("planar match");
    // Corners of the central 320x240 region (the part of the reference that stays in view).
    let corners = rectangle_corners(320.0, 240.0).map(|p| nalgebra::Point2::new(p.x + 160.0, p.y + 120.0));
    let err = planar.scene_from_reference.mean_transfer_difference(&truth, &corners);
    println!(
        "rotated+scaled: {} tentative, {} inliers, corner error {err:.3} px",
        planar.tentative_matches, planar.inlier_count
    );
    assert!(err < 2.0, "corner error {err} px");
    assert!(planar.inlier_count >= 50, "{} inliers", planar.inlier_count);
}

#[test]
fn reused_detector_gives_the_same_features_as_fresh_calls() {
    let cfg = OrbConfig { n_features: 800, ..OrbConfig::default() };
    let mut detector = OrbDetector::new(cfg).expect("valid config");
    // Different sizes in turn, so that every buffer is reused at another size.
    for (w, h, seed) in [(640u32, 480u32, 11u64), (300, 200, 12), (640, 480, 13), (1024, 600, 14)] {
        let img = textured(w, h, seed);
        assert_eq!(detector.detect_and_compute(&img), detect_and_compute(&img, &cfg), "{w}x{h}");
    }
    assert!(OrbDetector::new(OrbConfig { n_levels: 0, ..cfg }).is_err());
}

/// FNV-1a over every keypoint field and descriptor bit, in output order.
fn checksum(f: &Features) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |v: u64| {
        for b in v.to_le_bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    for (kp, d) in f.keypoints.iter().zip(&f.descriptors) {
        for v in [kp.x, kp.y, kp.angle, kp.response, kp.size] {
            eat(u64::from(v.to_bits()));
        }
        eat(u64::from(kp.level));
        d.iter().for_each(|&w| eat(w));
    }
    eat(f.len() as u64);
    h
}

/// A textured scene with per-pixel noise (±12 grey levels), like the peer's benchmark scene.
fn noisy(width: u32, height: u32, seed: u64) -> GrayImage {
    let mut img = textured(width, height, seed);
    let mut s = seed | 1;
    for p in img.pixels_mut() {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        p[0] = (i32::from(p[0]) + (s % 25) as i32 - 12).clamp(0, 255) as u8;
    }
    img
}

#[test]
fn output_is_pinned_bit_for_bit() {
    // Keypoints and descriptors of the implementation before the speed work (commit 838d3e6),
    // for the default config, the labware scene config and the labware teaching config
    // (the last on a small image, where the whole level is blurred once). The two default
    // cases changed once since, on purpose: equal scores in `distribute` are ranked by raster
    // order instead of by however the sort left them (Oxford and label corner errors no
    // worse, see BENCH_NOTES.md); the labware cases were not affected.
    let labware = OrbConfig {
        n_features: 10000,
        scale_factor: 1.25,
        n_levels: 3,
        fast_threshold: 12,
        min_fast_threshold: 0,
        features_per_cell: 50.0,
        harris_k: 0.04,
    };
    let teach = OrbConfig {
        n_features: 400,
        scale_factor: 1.25,
        n_levels: 3,
        fast_threshold: 12,
        min_fast_threshold: 5,
        features_per_cell: 2.0,
        harris_k: 0.04,
    };
    let cases = [
        ("default 1280x720", noisy(1280, 720, 21), OrbConfig::default(), 0x0093_ce50_5008_1779u64, 2000usize),
        (
            "default smooth 1000x700",
            textured(1000, 700, 22),
            OrbConfig { n_features: 3000, ..OrbConfig::default() },
            0x1c72_5218_d542_6940,
            3000,
        ),
        ("labware 1488x324", noisy(1488, 324, 23), labware, 0x099f_98c2_5111_a392, 8942),
        ("teach 300x200", textured(300, 200, 24), teach, 0x1acd_d311_0b81_d4d5, 400),
    ];
    // With the default kernel, and with the scalar and AVX2 code (the pyramid, FAST and BRIEF
    // have no other; `every_kernel_gives_the_scalar_features` runs each level).
    let kernels: Vec<Kernel> = [Kernel::Scalar, Kernel::Avx2].into_iter().filter(|k| k.is_supported()).collect();
    let mut bad = Vec::new();
    for (name, img, cfg, sum, len) in cases {
        let f = detect_and_compute(&img, &cfg).expect("features");
        println!("{name}: {} keypoints, checksum {:#018x}", f.len(), checksum(&f));
        if (checksum(&f), f.len()) != (sum, len) {
            bad.push(format!("{name} (default {})", default_kernel()));
        }
        for &kernel in &kernels {
            let f =
                OrbDetector::new(cfg).expect("config").with_kernel(kernel).detect_and_compute(&img).expect("features");
            println!("{name}, {kernel}: {} keypoints, checksum {:#018x}", f.len(), checksum(&f));
            if (checksum(&f), f.len()) != (sum, len) {
                bad.push(format!("{name} ({kernel})"));
            }
        }
    }
    assert!(bad.is_empty(), "output changed: {bad:?}");
}

/// Every kernel level this CPU supports gives the scalar code's features, on a noisy scene
/// (many corners, the whole level blurred on the coarse levels) and a smooth one.
#[test]
fn every_kernel_gives_the_scalar_features() {
    let cfg = OrbConfig { n_features: 1500, ..OrbConfig::default() };
    for img in [noisy(480, 360, 41), textured(300, 200, 42)] {
        let scalar = OrbDetector::new(cfg).unwrap().with_kernel(Kernel::Scalar).detect_and_compute(&img).unwrap();
        assert!(scalar.len() > 300, "{} keypoints", scalar.len());
        for kernel in crate::kernel::available_kernels() {
            let mut detector = OrbDetector::new(cfg).unwrap().with_kernel(kernel);
            assert_eq!(detector.kernel(), kernel);
            assert_eq!(detector.detect_and_compute(&img).unwrap(), scalar, "{kernel}");
        }
    }
}

#[test]
fn parallel_calls_share_no_state() {
    // Calls from rayon workers, each of which also runs its levels on the pool, so that a
    // worker may start a call while its own detector is busy: every result as computed alone.
    let cfg = OrbConfig { n_features: 300, ..OrbConfig::default() };
    let images: Vec<GrayImage> = (0..6).map(|seed| textured(320 + 40 * seed, 240, 30 + u64::from(seed))).collect();
    let alone: Vec<_> =
        images.iter().map(|img| OrbDetector::new(cfg).expect("config").detect_and_compute(img)).collect();
    let together: Vec<_> = images.par_iter().map(|img| detect_and_compute(img, &cfg)).collect();
    assert_eq!(alone, together);
}
