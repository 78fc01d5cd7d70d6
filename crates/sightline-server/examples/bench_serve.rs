//! Load benchmark of the server on loopback: N clients × M requests on a cached frame and on
//! fresh frames, with a synthetic application that burns a fixed CPU time per locate.
//!
//! ```text
//! CARGO_TARGET_DIR=/work/target-server cargo run --release -p sightline-server --example bench_serve -- \
//!     [--clients 64] [--requests 100] [--cost-ms 5] [--period-ms 33] [--deadline-s 60]
//! ```
//! `sightline bench serve` calls the same `bench_clients` against the real applications.

use sightline_contract::{CellState, FrameWindow, Locator, Report, TargetQuery, TargetReport, TaskError};
use sightline_geometry::{DepthImage, PinholeCamera, RigidTransform, Vector3};
use sightline_scene::{CameraRig, Frame};
use sightline_scene::{FnSource, FrameSource, StillFrame};
use sightline_server::{BenchResult, Server, ServerConfig, bench_clients};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn frame(index: usize) -> Frame {
    let (w, h) = (640, 480);
    let camera = PinholeCamera::new(w, h, 525.0, 525.0, 319.5, 239.5);
    Frame {
        index,
        timestamp_s: index as f64 / 30.0,
        color: image::RgbImage::from_pixel(w, h, image::Rgb([90, 90, 90])),
        depth: DepthImage::new(w, h, vec![0.8; (w * h) as usize]).ok(),
        rig: CameraRig::registered(camera),
        base_from_camera: RigidTransform::identity(),
    }
}

/// Burns `cost` of CPU per locate and finds every target.
struct Synthetic {
    cost: Duration,
}

impl Locator for Synthetic {
    fn name(&self) -> &str {
        "synthetic"
    }

    fn locate(&self, window: &FrameWindow<'_>, _: &mut CellState, query: &TargetQuery) -> Result<Report, TaskError> {
        let frame = window.newest();
        let start = Instant::now();
        let mut x = 0u64;
        while start.elapsed() < self.cost {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
        let (kind, id) = match query {
            TargetQuery::One { kind, id } => (kind.clone(), *id),
            _ => ("part".to_string(), 1),
        };
        let target = TargetReport {
            id,
            kind,
            state: "found".into(),
            actionable: true,
            reason: "synthetic".into(),
            score: 1.0,
            polygon_px: vec![],
            centre_px: None,
            pose: Some(RigidTransform::from_translation(Vector3::new(0.4, 0.1, 0.2))),
            approach_pose: None,
            details: Default::default(),
        };
        let total = start.elapsed().as_secs_f64() * 1000.0;
        Ok(Report {
            task: "synthetic".into(),
            frame_index: frame.index,
            targets: vec![target],
            timings_ms: vec![("total".into(), total)],
        })
    }
}

fn arg(args: &[String], name: &str, default: u64) -> u64 {
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).and_then(|v| v.parse().ok()).unwrap_or(default)
}

async fn scenario(
    source: Box<dyn FrameSource>,
    cost: Duration,
    clients: usize,
    requests: usize,
    deadline: Duration,
) -> Result<BenchResult, Box<dyn std::error::Error>> {
    let config = ServerConfig { http_port: None, ..ServerConfig::ephemeral() };
    let server = Server::start(config, source, Arc::new(Synthetic { cost }), None).await?;
    let addr = server.tcp_addr();
    // Wait for the first frame.
    let warm = Instant::now();
    while bench_clients(addr, 1, 1, Duration::from_secs(1), "LOCATE part 1").await.errors > 0 {
        if warm.elapsed() > Duration::from_secs(5) {
            return Err("no frame within 5 s".into());
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let result = bench_clients(addr, clients, requests, deadline, "LOCATE part 1").await;
    server.shutdown().await?;
    Ok(result)
}

#[tokio::main]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let clients = arg(&args, "--clients", 64) as usize;
    let requests = arg(&args, "--requests", 100) as usize;
    let cost = Duration::from_millis(arg(&args, "--cost-ms", 5));
    let period = Duration::from_millis(arg(&args, "--period-ms", 33));
    let deadline = Duration::from_secs(arg(&args, "--deadline-s", 60));
    let cores = std::thread::available_parallelism().map_or(0, usize::from);
    println!(
        "{clients} clients x {requests} requests, locate cost {} ms, fresh frames every {} ms, {cores} cores",
        cost.as_millis(),
        period.as_millis()
    );
    let runs = [
        ("cached frame", Box::new(StillFrame::new(frame(0))) as Box<dyn FrameSource>),
        ("fresh frames", Box::new(FnSource::new("stream", period, |i| Ok(frame(i)))) as Box<dyn FrameSource>),
    ];
    println!("| scenario | requests | errors | throughput (req/s) | p50 (ms) | p99 (ms) | max (ms) |");
    println!("| --- | --- | --- | --- | --- | --- | --- |");
    for (name, source) in runs {
        let r = scenario(source, cost, clients, requests, deadline).await?;
        println!(
            "| {name} | {} | {} | {:.0} | {:.2} | {:.2} | {:.2} |",
            r.requests, r.errors, r.throughput, r.p50_ms, r.p99_ms, r.max_ms
        );
        if let Some(e) = r.first_error {
            println!("  first error: {e}");
        }
    }
    Ok(())
}
