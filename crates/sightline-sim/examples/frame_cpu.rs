//! CPU and wall time per frame of a cell, caches warm (the machine is shared, so CPU time is the
//! figure to compare): `cargo run --release --example frame_cpu -- labware 5 [key=value…]`.
use sightline_sim::{CellKind, render_cell};
use std::time::Instant;

/// User + system CPU seconds of this process so far (all threads), from `/proc/self/stat`.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (which is in parentheses and may contain spaces).
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let cell: CellKind = args.first().map(String::as_str).unwrap_or("labware").parse()?;
    let frames: usize = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(5);
    let overrides: Vec<(String, String)> =
        args.iter().skip(2).filter_map(|a| a.split_once('=').map(|(k, v)| (k.to_string(), v.to_string()))).collect();
    for frame in 0..3 {
        render_cell(cell, 1, 1000 + frame, &overrides)?; // warm the per-process caches (marks, rays)
    }
    let (cpu0, wall0) = (cpu_seconds().unwrap_or(f64::NAN), Instant::now());
    for frame in 1..=frames {
        render_cell(cell, 1, frame, &overrides)?;
    }
    let cpu = (cpu_seconds().unwrap_or(f64::NAN) - cpu0) / frames as f64;
    let wall = wall0.elapsed().as_secs_f64() / frames as f64;
    println!("{cell} {overrides:?}: {frames} frames, {:.0} ms CPU/frame, {:.0} ms wall/frame", cpu * 1e3, wall * 1e3);
    Ok(())
}
