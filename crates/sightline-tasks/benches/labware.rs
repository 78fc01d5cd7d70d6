//! One 1920×1080 Kinect V2 labware frame (8 lid marks, 8 holder marks), located on one core:
//! the whole pipeline (top view, preprocessing, ORB, matching, RANSAC + gates, depth
//! registration, plane, pose) for one target (`labware:ID`, the paper's use) and for every
//! taught mark (`all`, 32 marks). Per-stage medians are printed first.
//! `cargo bench -p sightline-tasks --bench labware`.

use criterion::{Criterion, criterion_group, criterion_main};
use sightline_sim::{CellKind, render_cell};
use sightline_tasks::labware::{LabwareConfig, LabwareLocator, default_catalog};
use sightline_tasks::{Locator, TargetQuery};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let (frame, gt) = render_cell(CellKind::Labware, 7, 0, &[]).expect("render");
    let config = LabwareConfig::default();
    let locator = LabwareLocator::new(default_catalog(&config, false).expect("catalog"), config).expect("locator");
    let id = gt
        .iter()
        .find(|g| g.class == "labware_mark" && g.attributes["position"] == "P4")
        .map(|g| g.obj_id)
        .expect("mark at P4");
    let one = TargetQuery::One { kind: "labware".into(), id };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
    for (name, query) in [("one", &one), ("all", &TargetQuery::All)] {
        let mut stages: Vec<(String, Vec<f64>)> = Vec::new();
        for _ in 0..15 {
            let report = pool.install(|| locator.locate_frame(&frame, query)).expect("locate");
            for (i, (stage, ms)) in report.timings_ms.iter().enumerate() {
                if stages.len() <= i {
                    stages.push((stage.clone(), Vec::new()));
                }
                stages[i].1.push(*ms);
            }
        }
        let medians: Vec<String> = stages
            .iter_mut()
            .map(|(stage, v)| {
                v.sort_by(f64::total_cmp);
                format!("{stage} {:.2}", v[v.len() / 2])
            })
            .collect();
        println!("labware {name}: per-stage medians ms: {}", medians.join(", "));
    }
    c.bench_function("labware_locate_one_1080p_1core", |b| {
        b.iter(|| pool.install(|| black_box(locator.locate_frame(black_box(&frame), &one).expect("locate"))))
    });
    c.bench_function("labware_locate_all_1080p_1core", |b| {
        b.iter(|| {
            pool.install(|| black_box(locator.locate_frame(black_box(&frame), &TargetQuery::All).expect("locate")))
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
