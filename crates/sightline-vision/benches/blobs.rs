//! The blob stage (threshold + 3×3 closing + connected components + moments, `detect_blobs`)
//! on the scikit-image coins image (when `SIGHTLINE_DATA` is set; OpenCV's same pipeline is
//! `peers/bench/ellipse.py`) and on a rendered 1920×1080 belt with 120 objects, plus the
//! contrast profiles of those objects. Single-threaded code throughout:
//! `cargo bench -p sightline-vision --bench blobs`.

use criterion::{Criterion, criterion_group, criterion_main};
use sightline_vision::blobs::{BlobConfig, Connectivity, body_mask, contrast_profile, detect_blobs, label_components};
use std::hint::black_box;

#[path = "../src/blobs/render.rs"]
mod render;

fn benches(c: &mut Criterion) {
    let config = BlobConfig::default();
    if let Some(dir) = std::env::var_os("SIGHTLINE_DATA") {
        let path = std::path::Path::new(&dir).join("skimage_coins/coins.png");
        match image::open(&path) {
            Ok(coins) => {
                let coins = coins.to_luma8();
                c.bench_function("blob_stage_coins_384x303", |b| b.iter(|| detect_blobs(black_box(&coins), &config)));
            }
            Err(e) => eprintln!("{}: {e}; coins bench skipped", path.display()),
        }
    } else {
        eprintln!("SIGHTLINE_DATA is not set: coins bench skipped");
    }

    let (frame, ellipses) = render::ellipse_belt(1920, 1080, 12, 10, 7);
    let found = detect_blobs(&frame, &config).map(|(_, b)| b.len()).unwrap_or(0);
    eprintln!("1920x1080 belt: {} ellipses rendered, {found} blobs found", ellipses.len());
    c.bench_function("blob_stage_1920x1080_120", |b| b.iter(|| detect_blobs(black_box(&frame), &config)));
    if let Ok(mask) = body_mask(&frame, &config) {
        c.bench_function("components_1920x1080_120", |b| {
            b.iter(|| label_components(black_box(&mask), Connectivity::Eight))
        });
    }
    if let Ok((_, blobs)) = detect_blobs(&frame, &config) {
        c.bench_function("contrast_profiles_120_k16", |b| {
            b.iter(|| {
                blobs.iter().filter_map(|blob| contrast_profile(black_box(&frame), blob, 16).ok()).collect::<Vec<_>>()
            })
        });
    }
}

criterion_group!(blob_benches, benches);
criterion_main!(blob_benches);
