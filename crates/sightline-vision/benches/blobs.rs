//! The blob stage (threshold + 3×3 closing + connected components + moments, `detect_blobs`)
//! on the scikit-image coins image (when `SIGHTLINE_DATA` is set; OpenCV's same pipeline is
//! `peers/bench/ellipse.py`) and on a rendered 1920×1080 belt with 120 objects, plus the
//! contrast profiles of those objects. Single-threaded code throughout:
//! `cargo bench -p sightline-vision --bench blobs`.

use criterion::{Criterion, criterion_group, criterion_main};
use sightline_vision::blobs::{
    BlobConfig, Connectivity, Foreground, body_mask, close_3x3, contrast_profile, detect_blobs, label_components,
    otsu_level, threshold,
};
use std::hint::black_box;

#[path = "../src/blobs/render.rs"]
mod render;

/// CPU time this thread has run, ns (Linux `schedstat`, updated at scheduler ticks); `None`
/// elsewhere.
fn thread_cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat").ok()?.split_whitespace().next()?.parse().ok()
}

/// Prints the CPU time per call of `f` over `calls` calls: on a loaded machine criterion's wall
/// times include the waits for a core, this does not (tick resolution over the whole loop).
fn report_cpu_time<T>(name: &str, calls: u32, mut f: impl FnMut() -> T) {
    let Some(start) = thread_cpu_ns() else { return };
    let wall = std::time::Instant::now();
    for _ in 0..calls {
        black_box(f());
    }
    let (Some(end), wall) = (thread_cpu_ns(), wall.elapsed()) else { return };
    let per_call = (end - start) as f64 / f64::from(calls) / 1e6;
    let wall_per_call = wall.as_secs_f64() * 1e3 / f64::from(calls);
    eprintln!("{name}: {per_call:.3} ms CPU per call, {wall_per_call:.3} ms wall ({calls} calls)");
}

fn benches(c: &mut Criterion) {
    let config = BlobConfig::default();
    if let Some(dir) = std::env::var_os("SIGHTLINE_DATA") {
        let path = std::path::Path::new(&dir).join("skimage_coins/coins.png");
        match image::open(&path) {
            Ok(coins) => {
                let coins = coins.to_luma8();
                report_cpu_time("blob_stage_coins_384x303", 2000, || detect_blobs(black_box(&coins), &config));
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
    report_cpu_time("blob_stage_1920x1080_120", 200, || detect_blobs(black_box(&frame), &config));
    c.bench_function("blob_stage_1920x1080_120", |b| b.iter(|| detect_blobs(black_box(&frame), &config)));
    c.bench_function("otsu_level_1920x1080", |b| b.iter(|| otsu_level(black_box(&frame))));
    c.bench_function("threshold_1920x1080", |b| b.iter(|| threshold(black_box(&frame), 100, Foreground::Brighter)));
    if let Ok(mask) = body_mask(&frame, &config) {
        c.bench_function("close_3x3_1920x1080", |b| b.iter(|| close_3x3(black_box(&mask))));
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
