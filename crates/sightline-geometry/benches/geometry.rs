//! `cargo bench -p sightline-geometry`: back-projection, RANSAC plane, Kabsch.
//! The side-by-side figures against Open3D and numpy come from `sightline bench geometry`.

use criterion::{Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sightline_geometry::cloud::BackProjector;
use sightline_geometry::{DepthImage, PinholeCamera, PlaneEstimator, Point3, RansacConfig, kabsch, ransac};

fn tilted_plane_depth(camera: &PinholeCamera, rng: &mut ChaCha8Rng) -> DepthImage {
    let depth = (0..camera.pixel_count())
        .map(|i| {
            let v = (i / camera.width as usize) as f32;
            if rng.random_bool(0.3) { rng.random_range(0.5..4.0) } else { 1.5 + 0.001 * v }
        })
        .collect();
    DepthImage::new(camera.width, camera.height, depth).unwrap()
}

fn benches(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for camera in [
        PinholeCamera::from_fov(512, 424, 70.6, 60.0),
        PinholeCamera::new(640, 480, 525.0, 525.0, 319.5, 239.5),
        PinholeCamera::new(1920, 1080, 1050.0, 1050.0, 959.5, 539.5),
    ] {
        let depth = tilted_plane_depth(&camera, &mut rng);
        let projector = BackProjector::new(&camera);
        let mut cloud = projector.project(&depth).unwrap();
        c.bench_function(&format!("back_project_{}x{}", camera.width, camera.height), |b| {
            b.iter(|| projector.project_into(&depth, &mut cloud).unwrap())
        });
    }
    let camera = PinholeCamera::new(640, 480, 525.0, 525.0, 319.5, 239.5);
    let cloud = BackProjector::new(&camera).project(&tilted_plane_depth(&camera, &mut rng)).unwrap();
    let points: Vec<_> = cloud.valid_points().copied().collect();
    let config = RansacConfig { inlier_threshold: 0.005, max_iterations: 1000, confidence: 0.999_999_99, seed: 42 };
    c.bench_function("ransac_plane_307k_30pct_outliers", |b| {
        b.iter(|| ransac(&PlaneEstimator, &points, &config, 3).unwrap())
    });
    let a: Vec<Point3> = (0..10_000).map(|_| Point3::new(rng.random(), rng.random(), rng.random())).collect();
    let b: Vec<Point3> = a.iter().map(|p| Point3::new(p.y + 1.0, -p.x, p.z + 0.5)).collect();
    c.bench_function("kabsch_10000", |bench| bench.iter(|| kabsch(&a, &b).unwrap()));
}

criterion_group! {
    name = geometry;
    config = Criterion::default().sample_size(20);
    targets = benches
}
criterion_main!(geometry);
