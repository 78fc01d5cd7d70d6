//! Real Kinect v1 frames from TUM RGB-D, NYU Depth v2 and SUN RGB-D
//! (`$SIGHTLINE_DATA/rgbd_real_tum_nyu_sun/`): decoding, invalid fractions, depth percentiles
//! against the figures in its SOURCE.txt, and the dominant plane.

use sightline_geometry::depth::DepthRange;
use sightline_geometry::{
    DepthEncoding, DepthImage, PinholeCamera, PlaneEstimator, RansacConfig, back_project, ransac,
};
use sightline_scene::{read_depth_pgm_le, read_depth_png};
use std::path::PathBuf;

fn data(file: &str) -> PathBuf {
    PathBuf::from(std::env::var("SIGHTLINE_DATA").expect("SIGHTLINE_DATA names the shared data folder"))
        .join("rgbd_real_tum_nyu_sun")
        .join(file)
}

/// Raw samples of a 16-bit PNG, read independently of the decoder under test.
fn raw_png(file: &str) -> Vec<u16> {
    image::open(data(file)).unwrap().into_luma16().into_raw()
}

fn percentile(sorted: &[f32], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize] as f64
}

fn check(name: &str, depth: &DepthImage, invalid_expected: f64, percentiles: [f64; 3]) {
    assert_eq!((depth.width(), depth.height()), (640, 480), "{name}");
    let sorted = depth.sorted_valid();
    assert!(
        sorted[0] >= 0.5 && *sorted.last().unwrap() <= 10.0,
        "{name}: depth {}..{} m",
        sorted[0],
        sorted.last().unwrap()
    );
    let invalid = depth.invalid_fraction();
    assert!((invalid - invalid_expected).abs() < 0.002, "{name}: invalid {invalid:.4} vs {invalid_expected:.4}");
    let got = [0.01, 0.5, 0.99].map(|p| percentile(&sorted, p));
    for (g, e) in got.iter().zip(percentiles) {
        assert!((g - e).abs() < 0.02, "{name}: percentiles {got:?} vs {percentiles:?}");
    }
    // The dominant plane (floor, wall or desk), as Open3D's segment_plane would find it.
    let camera = PinholeCamera::new(640, 480, 525.0, 525.0, 319.5, 239.5);
    let cloud = back_project(depth, &camera).unwrap();
    let points: Vec<_> = cloud.valid_points().copied().collect();
    let config = RansacConfig { inlier_threshold: 0.02, max_iterations: 1000, confidence: 0.999, seed: 1 };
    let fit = ransac(&PlaneEstimator, &points, &config, 1000).unwrap();
    let residuals: Vec<f64> = fit
        .inliers
        .iter()
        .map(|&i| {
            let p = points[i].cast::<f64>();
            fit.model.signed_distance(&p)
        })
        .collect();
    let rms = (residuals.iter().map(|r| r * r).sum::<f64>() / residuals.len() as f64).sqrt();
    println!(
        "{name}: invalid {invalid:.4}, p1/p50/p99 {got:?} m, plane {:?} with {} inliers ({:.1} %), rms {:.2} cm, {} iterations",
        fit.model.normal,
        fit.inliers.len(),
        100.0 * fit.inliers.len() as f64 / points.len() as f64,
        rms * 100.0,
        fit.iterations
    );
    assert!(rms < 0.015, "{name}: inlier rms {rms} m");
    assert!(fit.inliers.len() as f64 > 0.1 * points.len() as f64, "{name}: plane is not dominant");
}

#[test]
#[ignore = "needs SIGHTLINE_DATA"]
fn tum_frame_decodes_at_5000_per_metre() {
    let raw = raw_png("TUM_depth.png");
    let zeros = raw.iter().filter(|&&v| v == 0).count() as f64 / raw.len() as f64;
    let depth = read_depth_png(&data("TUM_depth.png"), DepthEncoding::TUM, DepthRange::ANY, Some((640, 480))).unwrap();
    check("TUM", &depth, zeros, [1.52, 2.42, 7.33]);
}

#[test]
#[ignore = "needs SIGHTLINE_DATA"]
fn sun_frame_decodes_bit_rotated_millimetres() {
    let raw = raw_png("SUN_depth.png");
    let zeros = raw.iter().filter(|&&v| v == 0).count() as f64 / raw.len() as f64;
    let depth =
        read_depth_png(&data("SUN_depth.png"), DepthEncoding::SunBitRotatedMm, DepthRange::ANY, Some((640, 480)))
            .unwrap();
    check("SUN", &depth, zeros, [1.10, 2.72, 8.85]);
}

#[test]
#[ignore = "needs SIGHTLINE_DATA"]
fn nyu_frame_decodes_little_endian_disparity() {
    let depth = read_depth_pgm_le(&data("NYU_depth.pgm"), DepthEncoding::NyuDisparity, DepthRange::ANY).unwrap();
    // SOURCE.txt: 2047 = invalid, 7.2 % of pixels.
    let invalid = depth.invalid_fraction();
    assert!((invalid - 0.072).abs() < 0.001, "NYU invalid fraction {invalid}");
    check("NYU", &depth, invalid, [1.47, 3.27, 6.33]);
}
