//! 100 parts on one 640×480 Kinect v1 frame of sightline-sim's `sheet` cell, classified on one
//! core after the temporal median and mean, which the planes and the floor measure on as
//! `sightline sheet` does (`cargo bench -p sightline-eval --bench sheet`): the first look (mean
//! of the median's 3 frames) and the second look at the empty cut-outs (mean of
//! `second_look_frames`). Every stage runs inside a one-thread rayon pool, so the times are one
//! core's.

use criterion::{Criterion, criterion_group, criterion_main};
use sightline_eval::sheet::hedge_allowed;
use sightline_sim::{CellKind, render_cell};
use sightline_tasks::sheet::{
    FrameMean, Layout, PartState, SheetAnalyzer, SheetConfig, empty_cloud, temporal_mean, temporal_median,
};
use std::hint::black_box;

/// 10 × 10 parts (rect, disc, L; about 0.1 m) on a 1.2 × 1.0 m sheet seen from 1.6 m at 70°:
/// states cycle aligned, tilted 15°, aligned, fallen, absent.
fn hundred_parts() -> Vec<(String, String)> {
    let cycle = ["aligned", "tilted", "aligned", "fallen", "absent"];
    let states: Vec<&str> = (0..100).map(|k| cycle[k % 5]).collect();
    [
        ("sheet_width_m", "1.2".to_string()),
        ("sheet_height_m", "1.0".to_string()),
        ("grid_cols", "10".to_string()),
        ("grid_rows", "10".to_string()),
        ("distance_m", "1.6".to_string()),
        ("elevation_deg", "70".to_string()),
        ("states", states.join(",")),
        ("tilt_deg", "15".to_string()),
        ("tilt_axis_deg", "30".to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

fn bench(c: &mut Criterion) {
    let overrides = hundred_parts();
    let config = SheetConfig::default();
    let look_frames = config.second_look_frames;
    let shots: Vec<_> =
        (0..look_frames).map(|i| render_cell(CellKind::Sheet, 1, i, &overrides).expect("sim frame")).collect();
    let csv = sightline_sim::SheetConfig::from_overrides(&overrides).and_then(|c| c.layout_csv()).expect("layout");
    let layout = Layout::from_csv_str(&csv, "layout.csv").expect("layout");
    let frame = &shots[shots.len() - 1].0;
    let camera = frame.rig.depth.expect("depth camera");
    let analyzer = SheetAnalyzer::new(&camera, frame.base_from_depth_camera(), &layout, &config).expect("analyzer");
    let depths: Vec<_> = shots.iter().filter_map(|(f, _)| f.depth.as_ref()).collect();
    let one_core = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
    let latest = &depths[depths.len() - config.frames..];
    let median = temporal_median(latest).expect("median");
    let short = temporal_mean(latest).expect("mean");
    let long = temporal_mean(&depths).expect("mean");
    let mean = Some(FrameMean { depth: &short, frames: latest.len() });
    let second_look = Some(FrameMean { depth: &long, frames: depths.len() });
    let mut cloud = empty_cloud();
    analyzer.crop(&median, &mut cloud).expect("crop");
    let truth = &shots[shots.len() - 1].1;
    for (look, means) in [("first look", mean), ("second look", second_look)] {
        let results = analyzer.analyze_cloud_sequential(&cloud, means).expect("parts");
        let (mut wrong, mut hedges) = (0, 0);
        for r in &results {
            let gt = truth.iter().find(|g| g.obj_id == r.id).expect("ground truth of every part");
            let state = gt.state.as_deref().and_then(PartState::parse).expect("a part state");
            if r.state == PartState::FallenOrAbsent && hedge_allowed(gt, state) {
                hedges += 1;
            } else if r.state != state {
                wrong += 1;
                eprintln!("{look}: part {:>3} {} -> {}: {}", r.id, state.name(), r.state.name(), r.reason);
            }
        }
        eprintln!(
            "100-part bench frame, {look}: {wrong} of {} wrong, {hedges} fallen_or_absent where the camera could not \
             tell; wants a second look: {}",
            results.len(),
            config.wants_second_look(&results, means.map_or(1, |m| m.frames))
        );
    }
    c.bench_function("sheet/100 parts, 640x480, one core (after median: crop + parts)", |b| {
        b.iter(|| {
            one_core.install(|| {
                analyzer.crop(black_box(&median), &mut cloud).expect("crop");
                analyzer.analyze_cloud_sequential(&cloud, mean).expect("parts")
            })
        })
    });
    c.bench_function("sheet/100 parts, per-part stage only, one core", |b| {
        analyzer.crop(&median, &mut cloud).expect("crop");
        b.iter(|| analyzer.analyze_cloud_sequential(black_box(&cloud), mean).expect("parts"))
    });
    c.bench_function("sheet/roi crop 640x480, one core", |b| {
        b.iter(|| one_core.install(|| analyzer.crop(black_box(&median), &mut cloud).expect("crop")))
    });
    c.bench_function(
        &format!("sheet/100 parts, second look (mean of {look_frames}), per-part stage only, one core"),
        |b| {
            analyzer.crop(&median, &mut cloud).expect("crop");
            b.iter(|| analyzer.analyze_cloud_sequential(black_box(&cloud), second_look).expect("parts"))
        },
    );
    c.bench_function("sheet/temporal median of 3, 640x480, one core", |b| {
        b.iter(|| one_core.install(|| temporal_median(black_box(latest)).expect("median")))
    });
    c.bench_function("sheet/temporal mean of 3, 640x480, one core", |b| {
        b.iter(|| one_core.install(|| temporal_mean(black_box(latest)).expect("mean")))
    });
    c.bench_function(&format!("sheet/temporal mean of {look_frames}, 640x480, one core"), |b| {
        b.iter(|| one_core.install(|| temporal_mean(black_box(&depths)).expect("mean")))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
