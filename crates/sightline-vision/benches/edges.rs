//! Canny and line segments at 640×480 and 1920×1080, ours beside imageproc's Canny, on the
//! synthetic cluttered scenes of the other benches (no data files needed). Same thresholds
//! for both (40, 100, Sobel magnitude units). Single core:
//! `RAYON_NUM_THREADS=1 cargo bench -p sightline-vision --bench edges`.

use criterion::{Criterion, criterion_group, criterion_main};
use sightline_vision::edges::{CannyConfig, CannyThresholds, SegmentConfig, canny, detect_segments};
use std::hint::black_box;

#[path = "../src/synthetic.rs"]
mod synthetic;

fn benches(c: &mut Criterion) {
    let (low, high) = (40.0, 100.0);
    let config = CannyConfig { sigma: 1.4, thresholds: CannyThresholds::Fixed { low, high } };
    for (width, height) in [(640, 480), (1920, 1080)] {
        let image = synthetic::textured_scene(width, height, 1);
        c.bench_function(&format!("canny_{width}x{height}"), |b| b.iter(|| canny(black_box(&image), &config)));
        c.bench_function(&format!("canny_auto_{width}x{height}"), |b| {
            b.iter(|| canny(black_box(&image), &CannyConfig::default()))
        });
        c.bench_function(&format!("imageproc_canny_{width}x{height}"), |b| {
            b.iter(|| imageproc::edges::canny(black_box(&image), low, high))
        });
        let Ok(edges) = canny(&image, &config) else { return };
        let segment_config = SegmentConfig::default();
        c.bench_function(&format!("segments_{width}x{height}"), |b| {
            b.iter(|| detect_segments(black_box(&edges.edges), &segment_config))
        });
    }
}

criterion_group!(edges, benches);
criterion_main!(edges);
