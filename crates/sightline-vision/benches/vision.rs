//! ORB detect+describe at 1920x1080 (2000 features), Hamming ratio matching and RANSAC
//! homography, on synthetic images made here (no data files needed).
//! Run single-core for comparison with OpenCV's `setNumThreads(1)`:
//! `RAYON_NUM_THREADS=1 cargo bench -p sightline-vision --bench vision`.

use criterion::{Criterion, criterion_group, criterion_main};
use image::Luma;
use imageproc::geometric_transformations::{Border, Interpolation, Projection, warp};
use nalgebra::Matrix3;
use sightline_geometry::ransac::RansacConfig;
use sightline_vision::features::{OrbConfig, OrbDetector, detect_and_compute};
use sightline_vision::homography::{Correspondence, estimate_homography};
use sightline_vision::matching::{MatchConfig, match_descriptors};
use std::hint::black_box;

#[path = "../src/synthetic.rs"]
mod synthetic;
use synthetic::textured_scene as scene;

fn benches(c: &mut Criterion) {
    let full = scene(1920, 1080, 1);
    let orb = OrbConfig { n_features: 2000, ..OrbConfig::default() };
    c.bench_function("orb_1920x1080_2000", |b| b.iter(|| detect_and_compute(black_box(&full), &orb)));
    if let Ok(mut detector) = OrbDetector::new(orb) {
        c.bench_function("orb_1920x1080_2000_reused_detector", |b| {
            b.iter(|| detector.detect_and_compute(black_box(&full)))
        });
    }

    // A rotated, scaled copy for matching and RANSAC.
    let (s, co) = 20f64.to_radians().sin_cos();
    let m = Matrix3::new(1.1 * co, -1.1 * s, 150.0, 1.1 * s, 1.1 * co, -120.0, 0.0, 0.0, 1.0);
    let proj = Projection::from_matrix(std::array::from_fn(|i| m[(i / 3, i % 3)] as f32));
    let Some(proj) = proj else { return };
    let warped = warp(&full, proj, Interpolation::Bilinear, Border::Constant(Luma([0])));
    let (Ok(fa), Ok(fb)) = (detect_and_compute(&full, &orb), detect_and_compute(&warped, &orb)) else { return };
    let mc = MatchConfig::default();
    c.bench_function("match_ratio_2000x2000", |b| {
        b.iter(|| match_descriptors(black_box(&fa.descriptors), &fb.descriptors, &mc))
    });
    let Ok(matches) = match_descriptors(&fa.descriptors, &fb.descriptors, &MatchConfig { ratio: None, ..mc }) else {
        return;
    };
    let corr: Vec<Correspondence> = matches
        .iter()
        .map(|m| Correspondence {
            src: nalgebra::Point2::new(f64::from(fa.keypoints[m.query].x), f64::from(fa.keypoints[m.query].y)),
            dst: nalgebra::Point2::new(f64::from(fb.keypoints[m.train].x), f64::from(fb.keypoints[m.train].y)),
        })
        .collect();
    let rc = RansacConfig { inlier_threshold: 3.0, max_iterations: 2000, confidence: 0.999, seed: 0 };
    c.bench_function(&format!("ransac_homography_{}_matches", corr.len()), |b| {
        b.iter(|| estimate_homography(black_box(&corr), &rc, 10))
    });
}

criterion_group!(vision, benches);
criterion_main!(vision);
