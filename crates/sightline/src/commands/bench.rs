//! `sightline bench …`: timings on this machine, printed as a table and as JSON, for
//! BENCHMARKS.md. Each figure is the median of repeated runs after a warm-up.

use anyhow::{Context, Result};
use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sightline_geometry::cloud::BackProjector;
use sightline_geometry::depth::DepthRange;
use sightline_geometry::{
    DepthEncoding, DepthImage, PinholeCamera, Plane, PlaneEstimator, Point3, RansacConfig, RigidTransform, kabsch,
    ransac,
};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(Debug, clap::Subcommand)]
enum What {
    /// Back-projection, RANSAC plane and Kabsch.
    Geometry(GeometryArgs),
    /// The service under N concurrent loopback clients, on a cached frame and on fresh frames.
    Serve(ServeArgs),
}

#[derive(Debug, clap::Args)]
struct ServeArgs {
    /// Concurrent clients.
    #[arg(long, default_value_t = 64)]
    clients: usize,
    /// Requests per client.
    #[arg(long, default_value_t = 100)]
    requests: usize,
    /// Time limit per scenario, seconds (requests not sent by then count as errors).
    #[arg(long, default_value_t = 60.0)]
    deadline_s: f64,
    /// Distinct simulated frames cycled in the fresh-frames scenario.
    #[arg(long, default_value_t = 4)]
    fresh_frames: usize,
    /// Period of the fresh-frames source, milliseconds.
    #[arg(long, default_value_t = 250)]
    fresh_period_ms: u64,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, clap::Args)]
struct GeometryArgs {
    /// Folder written by `../shared/peers/bench/plane_ransac.py --save-inputs DIR` (the very
    /// depth images Open3D is timed on); without it a synthetic plane of the same recipe is used.
    #[arg(long)]
    plane_inputs: Option<PathBuf>,
    /// Runs per figure.
    #[arg(long, default_value_t = 15)]
    runs: usize,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> Result<()> {
    match args.what {
        What::Geometry(args) => geometry(args),
        What::Serve(args) => serve(args),
    }
}

/// Median milliseconds of `runs` calls after one warm-up call.
pub fn median_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    f();
    let mut times: Vec<f64> = (0..runs.max(1))
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    sightline_geometry::median_in_place(&mut times).unwrap_or(f64::NAN)
}

struct PlaneInput {
    name: String,
    camera: PinholeCamera,
    depth: DepthImage,
    truth: Plane,
}

fn load_plane_inputs(dir: &std::path::Path) -> Result<Vec<PlaneInput>> {
    ["640x480", "1920x1080"]
        .iter()
        .map(|name| {
            let meta_path = dir.join(format!("{name}.json"));
            let text = std::fs::read_to_string(&meta_path).with_context(|| format!("{}", meta_path.display()))?;
            let meta: serde_json::Value =
                serde_json::from_str(&text).with_context(|| format!("{}", meta_path.display()))?;
            let number = |key: &str| {
                meta[key].as_f64().with_context(|| format!("{}: missing number {key:?}", meta_path.display()))
            };
            let camera = PinholeCamera::new(
                number("width")? as u32,
                number("height")? as u32,
                number("fx")?,
                number("fy")?,
                number("cx")?,
                number("cy")?,
            );
            let encoding = DepthEncoding::Scaled { metres_per_unit: number("depth_unit_m")? };
            let depth = sightline_scene::read_depth_png(
                &dir.join(format!("{name}.depth.png")),
                encoding,
                DepthRange::ANY,
                Some((camera.width, camera.height)),
            )?;
            let n = &meta["plane_normal"];
            let normal = Vector3::new(
                n[0].as_f64().unwrap_or(f64::NAN),
                n[1].as_f64().unwrap_or(f64::NAN),
                n[2].as_f64().unwrap_or(f64::NAN),
            );
            let truth = Plane { normal, d: number("plane_d")? };
            Ok(PlaneInput { name: name.to_string(), camera, depth, truth })
        })
        .collect()
}

/// The peer's recipe: a tilted plane at 1.5 m, Kinect-like noise, 30 % outliers, mm rounding.
fn synthetic_plane(name: &str, camera: PinholeCamera) -> PlaneInput {
    let truth = Plane::from_point_normal(&Point3::new(0.0, 0.0, 1.5), &Vector3::new(0.2, -0.5, -1.0))
        .unwrap_or(Plane { normal: Vector3::z(), d: -1.5 });
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let mut depth = Vec::with_capacity(camera.pixel_count());
    for v in 0..camera.height {
        for u in 0..camera.width {
            let (x, y) = camera.normalized(&sightline_geometry::Pixel::new(u as f64, v as f64));
            let z = -truth.d / (truth.normal.x * x + truth.normal.y * y + truth.normal.z);
            let sigma = 0.0012 + 0.0019 * (z - 0.4).powi(2);
            let noisy = if rng.random_bool(0.3) { rng.random_range(0.5..4.0) } else { z + sigma * gaussian(&mut rng) };
            depth.push(((noisy * 1000.0).round() / 1000.0) as f32);
        }
    }
    let depth = DepthImage::new(camera.width, camera.height, depth).unwrap_or_else(|_| unreachable!());
    PlaneInput { name: name.to_string(), camera, depth, truth }
}

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn geometry(args: GeometryArgs) -> Result<()> {
    let mut report = serde_json::Map::new();
    let mut rows: Vec<(String, f64, String)> = Vec::new();

    // Back-projection (seed 003 Eq. 2) at the three sensor sizes.
    for (name, camera) in [
        ("512x424", PinholeCamera::from_fov(512, 424, 70.6, 60.0)),
        ("640x480", PinholeCamera::new(640, 480, 525.0, 525.0, 319.5, 239.5)),
        ("1920x1080", PinholeCamera::new(1920, 1080, 1050.0, 1050.0, 959.5, 539.5)),
    ] {
        let depth = synthetic_plane(name, camera).depth;
        let projector = BackProjector::new(&camera);
        let mut cloud = projector.project(&depth)?;
        let ms = median_ms(args.runs, || {
            let _ = projector.project_into(&depth, &mut cloud);
        });
        rows.push((format!("back-projection {name}"), ms, format!("{} points", camera.pixel_count())));
        report.insert(format!("backproject_{name}_ms"), ms.into());
    }

    // RANSAC plane on the peer's inputs, with Open3D segment_plane's settings.
    let inputs = match &args.plane_inputs {
        Some(dir) => load_plane_inputs(dir)?,
        None => vec![synthetic_plane("640x480", PinholeCamera::new(640, 480, 525.0, 525.0, 319.5, 239.5))],
    };
    for input in &inputs {
        let cloud = BackProjector::new(&input.camera).project(&input.depth)?;
        let points: Vec<_> = cloud.valid_points().copied().collect();
        let config = RansacConfig { inlier_threshold: 0.005, max_iterations: 1000, confidence: 0.999_999_99, seed: 42 };
        let mut result = None;
        let ms = median_ms(args.runs, || result = ransac(&PlaneEstimator, &points, &config, 3).ok());
        let fit = result.context("RANSAC found no plane")?;
        let error_deg = fit.model.angle_to(&input.truth).to_degrees();
        let detail = format!(
            "{} points, {} inliers, {} iterations, normal error {error_deg:.4}°",
            points.len(),
            fit.inliers.len(),
            fit.iterations
        );
        rows.push((format!("RANSAC plane {} (0.005 m, ≤1000 it)", input.name), ms, detail));
        report.insert(format!("ransac_plane_{}_ms", input.name), ms.into());
        report.insert(format!("ransac_plane_{}_normal_err_deg", input.name), error_deg.into());
        report.insert(format!("ransac_plane_{}_iterations", input.name), fit.iterations.into());
    }

    // Kabsch on 10 000 pairs (the peer's recipe: 0.5 m cube, σ = 1 mm).
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let truth =
        RigidTransform::from_parts(UnitQuaternion::from_euler_angles(0.3, -0.7, 1.1), Vector3::new(0.2, -0.4, 1.0));
    let a: Vec<Point3> = (0..10_000)
        .map(|_| {
            Point3::new(rng.random_range(-0.25..0.25), rng.random_range(-0.25..0.25), rng.random_range(-0.25..0.25))
        })
        .collect();
    let b: Vec<Point3> = a
        .iter()
        .map(|p| truth * *p + 0.001 * Vector3::new(gaussian(&mut rng), gaussian(&mut rng), gaussian(&mut rng)))
        .collect();
    let mut fit = None;
    let ms = median_ms(args.runs.max(50), || fit = kabsch(&a, &b).ok());
    let fit = fit.context("Kabsch failed")?;
    let (angle, offset) = fit.b_from_a.distance_to(&truth);
    rows.push((
        "Kabsch 10 000 pairs".into(),
        ms,
        format!("rotation error {:.4}°, translation error {:.3} mm", angle.to_degrees(), offset * 1e3),
    ));
    report.insert("kabsch_10000_ms".into(), ms.into());

    if args.json {
        println!("{}", serde_json::Value::Object(report));
    } else {
        println!("{:<44} {:>10}  notes", "what", "median ms");
        for (what, ms, notes) in rows {
            println!("{what:<44} {ms:>10.3}  {notes}");
        }
    }
    Ok(())
}

/// Starts an in-process server on loopback with the labware application over `frames`
/// (cycled every `period`), runs the clients, and stops the server.
fn serve_scenario(
    frames: Vec<sightline_scene::Frame>,
    period: std::time::Duration,
    args: &ServeArgs,
) -> Result<sightline_server::BenchResult> {
    use sightline_tasks::labware::{LabwareConfig, LabwareLocator, default_catalog};
    let config = LabwareConfig::default();
    let locator: std::sync::Arc<dyn sightline_tasks::Locator> =
        std::sync::Arc::new(LabwareLocator::new(default_catalog(&config, false)?, config)?);
    let source =
        sightline_scene::FnSource::new("benchmark frames", period, move |i| Ok(frames[i % frames.len()].clone()));
    let runtime = tokio::runtime::Runtime::new().context("starting the async runtime")?;
    runtime.block_on(async {
        let server = sightline_server::Server::start(
            sightline_server::ServerConfig { http_port: None, ..sightline_server::ServerConfig::ephemeral() },
            Box::new(source),
            locator,
            None,
        )
        .await?;
        let addr = server.tcp_addr();
        // Wait for the first frame before the clock starts.
        tokio::time::sleep(period.min(std::time::Duration::from_millis(500)) + std::time::Duration::from_millis(200))
            .await;
        let deadline = std::time::Duration::from_secs_f64(args.deadline_s);
        let result =
            sightline_server::bench_clients(addr, args.clients, args.requests, deadline, "LOCATE labware 20").await;
        server.shutdown().await?;
        anyhow::Ok(result)
    })
}

fn serve(args: ServeArgs) -> Result<()> {
    if !(args.deadline_s.is_finite() && args.deadline_s > 0.0) {
        anyhow::bail!("--deadline-s must be positive");
    }
    let render =
        |i: usize| sightline_sim::render_cell(sightline_sim::CellKind::Labware, 1, i, &[]).map(|(frame, _)| frame);
    let cached = serve_scenario(vec![render(0)?], std::time::Duration::from_secs(3600), &args)?;
    let frames = (0..args.fresh_frames.max(1)).map(render).collect::<Result<Vec<_>, _>>()?;
    let fresh = serve_scenario(frames, std::time::Duration::from_millis(args.fresh_period_ms.max(1)), &args)?;
    if args.json {
        println!(
            "{}",
            serde_json::json!({ "cached": cached, "fresh": fresh, "clients": args.clients, "requests_per_client": args.requests })
        );
    } else {
        println!(
            "{:<16} {:>8} {:>9} {:>7} {:>12} {:>9} {:>9} {:>9}",
            "scenario", "clients", "requests", "errors", "req/s", "p50 ms", "p99 ms", "max ms"
        );
        for (name, r) in [("cached frame", &cached), ("fresh frames", &fresh)] {
            println!(
                "{name:<16} {:>8} {:>9} {:>7} {:>12.1} {:>9.2} {:>9.2} {:>9.2}",
                r.clients, r.requests, r.errors, r.throughput, r.p50_ms, r.p99_ms, r.max_ms
            );
            if let Some(error) = &r.first_error {
                println!("  first error: {error}");
            }
        }
    }
    Ok(())
}
