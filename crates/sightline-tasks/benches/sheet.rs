//! 100 parts on one 640×480 Kinect v1 frame, classified on one core after the temporal median
//! (`cargo bench -p sightline-tasks --bench sheet`).

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Point3, Vector3};
use sightline_geometry::RigidTransform;
use sightline_tasks::sheet::synth::{SynthPart, SynthSheet, kinect_v1_camera};
use sightline_tasks::sheet::{Part, PartShape, PartState, SheetAnalyzer, SheetConfig, crop_to_roi, temporal_median};
use std::hint::black_box;

fn hundred_parts() -> SynthSheet {
    let states = [PartState::Aligned, PartState::Tilted, PartState::Aligned, PartState::Fallen, PartState::Absent];
    let mut parts = Vec::new();
    for r in 0..10 {
        for c in 0..10 {
            let id = parts.len() as u32 + 1;
            let state = states[(r * 10 + c) % states.len()];
            parts.push(SynthPart {
                part: Part {
                    id,
                    x_m: (c as f64 - 4.5) * 0.09,
                    y_m: (r as f64 - 4.5) * 0.08,
                    shape: PartShape::Rectangle,
                    width_m: 0.06,
                    height_m: 0.06,
                    outline_m: Vec::new(),
                },
                state,
                tilt_deg: if state == PartState::Tilted { 15.0 } else { 1.0 },
                tilt_direction_deg: 30.0 * c as f64,
            });
        }
    }
    let eye = Point3::new(0.0, -0.2, 1.25);
    let base_from_camera = RigidTransform::look_at(eye, Point3::origin(), Vector3::y()).expect("camera pose");
    SynthSheet::new(kinect_v1_camera(), base_from_camera, parts)
}

fn bench(c: &mut Criterion) {
    let sheet = hundred_parts();
    let layout = sheet.layout().expect("layout");
    let config = SheetConfig::default();
    let analyzer = SheetAnalyzer::new(&sheet.camera, sheet.base_from_camera, &layout, &config).expect("analyzer");
    let frames = sheet.frames(1, 0, 3).expect("frames");
    let depths: Vec<_> = frames.iter().filter_map(|f| f.depth.as_ref()).collect();
    let median = temporal_median(&depths).expect("median");
    let cropped = crop_to_roi(&median, &sheet.camera, &sheet.base_from_camera, analyzer.roi()).expect("roi");
    let results = analyzer.analyze_sequential(&cropped).expect("parts");
    let wrong = results.iter().zip(&sheet.parts).filter(|(r, t)| r.state != t.state).count();
    eprintln!("100-part bench frame: {wrong} misclassified");
    c.bench_function("sheet/100 parts, 640x480, one core (after median)", |b| {
        b.iter(|| analyzer.analyze_sequential(black_box(&cropped)).expect("parts"))
    });
    c.bench_function("sheet/temporal median of 3, 640x480", |b| {
        b.iter(|| temporal_median(black_box(&depths)).expect("median"))
    });
    c.bench_function("sheet/roi crop, 640x480", |b| {
        b.iter(|| crop_to_roi(black_box(&median), &sheet.camera, &sheet.base_from_camera, analyzer.roi()).expect("roi"))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
