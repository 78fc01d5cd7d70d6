//! `sightline sim labware|door|belt|sheet --seed N --frames K --out DIR [--set key=value]`:
//! renders a simulated robot cell with exact ground truth into a scene folder.

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use sightline_sim::CellKind;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Which cell: labware, door, belt or sheet.
    cell: String,
    /// Random seed: the same seed gives byte-identical files.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Number of frames (default: 1, or the whole scan of `door --set scan=true`).
    #[arg(long)]
    frames: Option<usize>,
    /// Output scene folder.
    #[arg(long)]
    out: PathBuf,
    /// Knob overrides, e.g. `--set lighting=N_L --set distance_m=1.4`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

/// Splits `key=value` overrides, naming the malformed one.
pub fn parse_overrides(overrides: &[String]) -> Result<Vec<(String, String)>> {
    overrides
        .iter()
        .map(|kv| match kv.split_once('=') {
            Some((k, v)) if !k.trim().is_empty() => Ok((k.trim().to_string(), v.trim().to_string())),
            _ => bail!("--set {kv:?}: expected KEY=VALUE"),
        })
        .collect()
}

pub fn parse_cell(name: &str) -> Result<CellKind> {
    name.parse::<CellKind>().map_err(|e| anyhow::anyhow!("{e}"))
}

pub fn run(args: Args) -> Result<()> {
    let cell = parse_cell(&args.cell)?;
    let overrides = parse_overrides(&args.overrides)?;
    let frames = match args.frames {
        Some(n) => n,
        None => sightline_sim::scene_frames(cell, &overrides)
            .with_context(|| format!("sim {}: checking the knobs", args.cell))?
            .unwrap_or(1),
    };
    let bar = ProgressBar::new(frames as u64);
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} frames {elapsed_precise} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_prefix(format!("sim {}", args.cell));
    let summary = sightline_sim::generate(cell, args.seed, frames, &overrides, &args.out, &|done, _| {
        bar.set_position(done as u64)
    })
    .with_context(|| format!("simulating {} into {}", args.cell, args.out.display()))?;
    bar.finish_and_clear();
    println!(
        "wrote {} frames, {} ground-truth objects to {} in {:.2} s",
        summary.frames,
        summary.objects,
        summary.dir.display(),
        summary.seconds
    );
    Ok(())
}
