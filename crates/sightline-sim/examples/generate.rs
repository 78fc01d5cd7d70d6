//! Writes a scene folder and prints the wall time:
//! `cargo run --example generate -- sheet 30 OUT_DIR [key=value…]` (seed 1).
use sightline_sim::{CellKind, generate};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let cell: CellKind = args.first().map(String::as_str).unwrap_or("sheet").parse()?;
    let frames: usize = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(30);
    let out = std::path::PathBuf::from(args.get(2).map(String::as_str).unwrap_or("/tmp/sim-generate"));
    let overrides: Vec<(String, String)> =
        args.iter().skip(3).filter_map(|a| a.split_once('=').map(|(k, v)| (k.to_string(), v.to_string()))).collect();
    std::fs::create_dir_all(&out)?;
    let summary = generate(cell, 1, frames, &overrides, &out, &|_, _| {})?;
    println!(
        "{cell}: {} frames in {:.2} s ({:.3} s a frame)",
        summary.frames,
        summary.seconds,
        summary.seconds / frames as f64
    );
    Ok(())
}
