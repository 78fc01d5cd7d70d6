use sightline_sim::{CellKind, render_cell};
use sightline_tasks::labware::*;
use sightline_tasks::{Locator, TargetQuery};

fn run(over: &[(&str, &str)], chain: &str, red: bool) {
    let over: Vec<(String, String)> = over.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect();
    let (frame, gt) = render_cell(CellKind::Labware, 1, 0, &over).unwrap();
    let mut config = LabwareConfig::default();
    config.preprocess = paper_chain(chain).unwrap();
    let env = |k: &str, d: f64| std::env::var(k).ok().and_then(|v| v.parse().ok()).unwrap_or(d);
    config.orb.n_features = env("NF", 1500.0) as usize;
    config.orb.features_per_cell = env("FPC", 3.0) as f32;
    config.orb.fast_threshold = env("FAST", 12.0) as u8;
    config.matching.ratio = Some(env("RATIO", 0.8) as f32);
    config.matching.max_distance = env("MAXD", 80.0) as u32;
    config.orb.min_fast_threshold = env("MINF", 6.0) as u8;
    config.teach.orb.fast_threshold = env("TFAST", 12.0) as u8;
    config.gates.min_inliers = env("MININ", 12.0) as usize;
    config.teach.blur_sigma_px = env("BLUR", 0.7);
    config.teach.orb.n_features = env("TNF", 400.0) as usize;
    let t = std::time::Instant::now();
    let catalog = default_catalog(&config, red).unwrap();
    eprintln!("teach {:?}; kps {:?}", t.elapsed(), catalog.marks().iter().map(|m| m.keypoints.len()).collect::<Vec<_>>());
    let loc = LabwareLocator::new(catalog, config).unwrap();
    loc.detection_view(&frame).unwrap().save("/tmp/lw_top.png").unwrap();
    sightline_sim::mark_image(sightline_sim::MarkKind::Lid, 18, 1.25).save("/tmp/lw_ref18.png").unwrap();
    for _ in 0..2 {
        let r = loc.locate(&frame, &TargetQuery::All).unwrap();
        eprintln!("{:?} {:?}", r.timings_ms, r.targets.iter().filter(|t| t.state=="found").count());
    }
    let r = loc.locate(&frame, &TargetQuery::All).unwrap();
    for t in &r.targets {
        let g = gt.iter().find(|g| g.obj_id == t.id && g.class.starts_with(&t.kind));
        let err = match (&t.pose, g) {
            (Some(p), Some(g)) => {
                let c = g.points_of_interest["mark_centre"];
                let d = p.translation() - nalgebra::Vector3::new(c[0], c[1], c[2]);
                format!("{:.1} mm ({:.1},{:.1},{:.1})", d.norm() * 1000.0, d.x * 1e3, d.y * 1e3, d.z * 1e3)
            }
            _ => "-".into(),
        };
        if t.state != "not_found" || g.is_some() {
            eprintln!("{} {} {} {:.2} err {} | {} | {:?}", t.kind, t.id, t.state, t.score, err, t.reason,
                t.details.get("median_offset_mm"));
        }
    }
    annotate(&frame, &r).save(format!("/tmp/lw_annot_{chain}.png")).unwrap();
}

#[test]
#[ignore]
fn scratch_locate() {
    run(&[], "N", false);
}

#[test]
#[ignore]
fn scratch_eval() {
    let trials = std::env::var("TRIALS").ok().and_then(|v| v.parse().ok()).unwrap_or(3);
    let cfg = LabwareEvalConfig { trials_per_position: trials, ..LabwareEvalConfig::default() };
    let t = std::time::Instant::now();
    let e = evaluate_with_progress(&cfg, &|d, n, c| eprintln!("{d}/{n} {c} {:.0}s", t.elapsed().as_secs_f64())).unwrap();
    println!("{}", format_evaluation(&e));
    println!("{}", serde_json::to_string(&e.summary).unwrap());
    render_bar_chart(&e).save("/tmp/lw_chart.png").unwrap();
    std::fs::write("/tmp/lw_eval.json", serde_json::to_string_pretty(&e).unwrap()).unwrap();
}
