//! `sightline plane SCENE --frame N`: the dominant plane by seeded RANSAC, in the base frame.

use crate::dataset::{SceneInput, base_cloud};
use anyhow::{Context, Result};
use sightline_geometry::{PlaneEstimator, RansacConfig, fit_plane, ransac};

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    input: SceneInput,
    /// Frame index.
    #[arg(long, default_value_t = 0)]
    frame: usize,
    /// Inlier distance, metres.
    #[arg(long, default_value_t = 0.01)]
    threshold: f64,
    /// Upper bound on RANSAC hypotheses.
    #[arg(long, default_value_t = 1000)]
    max_iterations: usize,
    /// RANSAC seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

pub fn run(args: Args) -> Result<()> {
    let dataset = args.input.open()?;
    let (frame, cloud) = base_cloud(&dataset, args.frame)?;
    let points: Vec<_> = cloud.valid_points().copied().collect();
    let config = RansacConfig {
        inlier_threshold: args.threshold,
        max_iterations: args.max_iterations,
        confidence: 0.999,
        seed: args.seed,
    };
    let started = std::time::Instant::now();
    let fit = ransac(&PlaneEstimator, &points, &config, 3)
        .with_context(|| format!("frame {}: {} valid points", args.frame, points.len()))?;
    let elapsed_ms = started.elapsed().as_secs_f64() * 1e3;
    let camera_origin = frame.base_from_camera.transform_point(&sightline_geometry::Point3::origin());
    let plane = fit.model.oriented_towards(&camera_origin);
    let quality = fit_plane(fit.inliers.iter().map(|&i| points[i].cast::<f64>()))?;
    let report = serde_json::json!({
        "frame": args.frame,
        "frame_of_reference": "base",
        "normal": [plane.normal.x, plane.normal.y, plane.normal.z],
        "d": plane.d,
        "centroid": [quality.centroid.x, quality.centroid.y, quality.centroid.z],
        "inliers": fit.inliers.len(),
        "valid_points": points.len(),
        "inlier_fraction": fit.inliers.len() as f64 / points.len() as f64,
        "inlier_rms_m": quality.rms_m,
        "iterations": fit.iterations,
        "threshold_m": args.threshold,
        "seed": args.seed,
        "ms": elapsed_ms,
    });
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
