//! One labware frame (1920×1080 color + 512×424 Kinect V2 depth, ground truth included), the unit
//! of work of every evaluation loop. Record figures in BENCH_NOTES.md.
use criterion::{Criterion, criterion_group, criterion_main};
use sightline_sim::{CellKind, render_cell};

fn labware_frame(c: &mut Criterion) {
    let mut group = c.benchmark_group("sim");
    group.sample_size(10);
    // Warm the per-process caches (mark textures, ray tables) as a long-running caller would.
    let _ = render_cell(CellKind::Labware, 1, 0, &[]);
    let mut frame = 0;
    group.bench_function("labware_frame_N", |b| {
        b.iter(|| {
            frame += 1;
            render_cell(CellKind::Labware, 1, frame, &[]).map(|(f, gt)| (f.color.len(), gt.len()))
        })
    });
    let lit = [("lighting".to_string(), "N_L".to_string())];
    group.bench_function("labware_frame_N_L", |b| {
        b.iter(|| {
            frame += 1;
            render_cell(CellKind::Labware, 1, frame, &lit).map(|(f, gt)| (f.color.len(), gt.len()))
        })
    });
    group.finish();
}

criterion_group!(benches, labware_frame);
criterion_main!(benches);
