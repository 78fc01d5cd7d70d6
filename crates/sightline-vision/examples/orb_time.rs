//! Times ORB detect+describe, matching and RANSAC on image files, for side-by-side comparison
//! with the OpenCV peer (`shared/peers/bench/orb_homography.py --save-images`, which writes
//! `orb_scene.png` and `orb_label.png` and prints the true homography as `H_true`).
//!
//! ```text
//! RAYON_NUM_THREADS=1 cargo run --release -p sightline-vision --example orb_time -- \
//!     SCENE.png [LABEL.png] [--features N] [--runs R] [--h h11,h12,...,h33]
//! ```
//! Prints medians over R runs (default 15) after 2 warm-up runs, and with a label the mean
//! corner error of the label rectangle against `--h` (label → scene).

use sightline_vision::features::{OrbConfig, OrbDetector, detect_and_compute};
use sightline_vision::homography::{Homography, rectangle_corners};
use sightline_vision::matching::match_descriptors;
use sightline_vision::{PlanarConfig, match_planar};
use std::time::Instant;

/// CPU time of all threads of this process so far, ns (Linux schedstat; 0 elsewhere).
fn cpu_ns() -> u64 {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else { return 0 };
    tasks
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .sum()
}

/// Median wall-clock and median CPU time (all threads), ms, over `runs` after 2 warm-ups.
/// CPU below wall means the process waited for a core (a loaded machine).
fn median_ms(runs: usize, mut f: impl FnMut()) -> (f64, f64) {
    for _ in 0..2 {
        f();
    }
    let (mut wall, mut cpu): (Vec<f64>, Vec<f64>) = (0..runs.max(1))
        .map(|_| {
            let c0 = cpu_ns();
            let t0 = Instant::now();
            f();
            (t0.elapsed().as_secs_f64() * 1e3, (cpu_ns() - c0) as f64 / 1e6)
        })
        .unzip();
    wall.sort_by(f64::total_cmp);
    cpu.sort_by(f64::total_cmp);
    (wall[wall.len() / 2], cpu[cpu.len() / 2])
}

/// `wall X ms (cpu Y ms)`.
fn show((wall, cpu): (f64, f64)) -> String {
    format!("wall {wall:.2} ms (cpu {cpu:.2} ms)")
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut paths = Vec::new();
    let (mut features, mut runs, mut truth) = (2000usize, 15usize, None);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--features" => features = args.next().ok_or("--features N")?.parse()?,
            "--runs" => runs = args.next().ok_or("--runs R")?.parse()?,
            "--h" => {
                let v: Vec<f64> =
                    args.next().ok_or("--h 9 numbers")?.split(',').map(str::parse).collect::<Result<_, _>>()?;
                if v.len() != 9 {
                    return Err("--h needs 9 comma-separated numbers".into());
                }
                truth = Homography::from_matrix(nalgebra::Matrix3::from_row_slice(&v));
            }
            _ => paths.push(a),
        }
    }
    let scene_path =
        paths.first().ok_or("usage: orb_time SCENE.png [LABEL.png] [--features N] [--runs R] [--h ...]")?;
    let scene = image::open(scene_path)?.to_luma8();
    let cfg = OrbConfig { n_features: features, ..OrbConfig::default() };
    let threads = rayon::current_num_threads();
    let f_scene = detect_and_compute(&scene, &cfg)?;
    let ms_scene = median_ms(runs, || {
        let _ = detect_and_compute(&scene, &cfg);
    });
    println!(
        "scene {}x{}: {} keypoints, ORB detect+describe median {} ({threads} rayon threads, {runs} runs)",
        scene.width(),
        scene.height(),
        f_scene.len(),
        show(ms_scene)
    );
    let mut detector = OrbDetector::new(cfg)?;
    let ms_reused = median_ms(runs, || {
        let _ = detector.detect_and_compute(&scene);
    });
    println!("scene ORB with a reused OrbDetector (buffers kept between frames) median {}", show(ms_reused));
    if let Some(label_path) = paths.get(1) {
        let label = image::open(label_path)?.to_luma8();
        let f_label = detect_and_compute(&label, &cfg)?;
        let ms_label = median_ms(runs, || {
            let _ = detect_and_compute(&label, &cfg);
        });
        let pc = PlanarConfig::default();
        let ms_match = median_ms(runs, || {
            let _ = match_descriptors(&f_label.descriptors, &f_scene.descriptors, &pc.matching);
        });
        let planar = match_planar(&f_label, &f_scene, &pc)?;
        let ms_planar = median_ms(runs, || {
            let _ = match_planar(&f_label, &f_scene, &pc);
        });
        let ms_total = median_ms(runs, || {
            if let (Ok(a), Ok(b)) = (detect_and_compute(&label, &cfg), detect_and_compute(&scene, &cfg)) {
                let _ = match_planar(&a, &b, &pc);
            }
        });
        println!(
            "label {}x{}: {} keypoints, ORB {}\nratio-test matching {} ({} tentative)\n\
             match+RANSAC {} ({} inliers, {} iterations)\ntotal pipeline (ORB label + scene, match, RANSAC) {}",
            label.width(),
            label.height(),
            f_label.len(),
            show(ms_label),
            show(ms_match),
            planar.tentative_matches,
            show(ms_planar),
            planar.inlier_count,
            planar.iterations,
            show(ms_total)
        );
        if let Some(h) = truth {
            let corners = rectangle_corners(f64::from(label.width()), f64::from(label.height()));
            let err = planar.scene_from_reference.mean_transfer_difference(&h, &corners);
            println!("label corner error vs --h: {err:.3} px");
        }
    }
    Ok(())
}
