//! `sightline calibrate --pairs pairs.csv --out cell.toml`: `base_from_camera` by Kabsch
//! (seed 003 Eq. 3) from points measured both by the camera and by the robot (e.g. the tool
//! tip touching marks the camera sees). Refuses a calibration whose RMS exceeds the tolerance.

use anyhow::{Context, Result, bail};
use sightline_geometry::{Point3, PoseFormat, kabsch};
use sightline_scene::Cell;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// CSV with header camera_x,camera_y,camera_z,base_x,base_y,base_z (metres).
    #[arg(long)]
    pairs: PathBuf,
    /// Cell file to write.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Cell name written into the cell file.
    #[arg(long, default_value = "cell")]
    name: String,
    /// Largest acceptable RMS residual, millimetres.
    #[arg(long, default_value_t = 5.0)]
    max_rms_mm: f64,
    /// Largest acceptable rotation uncertainty, degrees: the residual RMS over the pairs'
    /// spread across their main axis (pairs nearly on a line leave the rotation to the noise).
    #[arg(long, default_value_t = 1.0)]
    max_rotation_deg: f64,
    /// Print `{"rotation": [9, row-major], "translation": [3], "rms_m": …}` instead of the table.
    #[arg(long)]
    json: bool,
}

const HEADER: [&str; 6] = ["camera_x", "camera_y", "camera_z", "base_x", "base_y", "base_z"];

/// Reads the point pairs, naming the file and line of any problem.
pub fn read_pairs(path: &Path) -> Result<(Vec<Point3>, Vec<Point3>)> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .with_context(|| format!("{}: cannot open", path.display()))?;
    let header = reader.headers().with_context(|| format!("{}: no header", path.display()))?.clone();
    let columns: Vec<usize> = HEADER
        .iter()
        .map(|name| {
            header.iter().position(|h| h == *name).with_context(|| {
                format!("{}: header lacks column {name:?} (expected {})", path.display(), HEADER.join(","))
            })
        })
        .collect::<Result<_>>()?;
    let (mut camera, mut base) = (Vec::new(), Vec::new());
    for (row, record) in reader.records().enumerate() {
        let line = row + 2;
        let record = record.with_context(|| format!("{}: line {line}", path.display()))?;
        let mut values = [0.0; 6];
        for (value, (&column, name)) in values.iter_mut().zip(columns.iter().zip(HEADER)) {
            let text = record.get(column).unwrap_or("");
            *value = text.parse::<f64>().ok().filter(|v| v.is_finite()).with_context(|| {
                format!("{}: line {line}: {name} = {text:?} is not a finite number", path.display())
            })?;
        }
        camera.push(Point3::new(values[0], values[1], values[2]));
        base.push(Point3::new(values[3], values[4], values[5]));
    }
    Ok((camera, base))
}

pub fn run(args: Args) -> Result<()> {
    for (flag, value) in [("--max-rms-mm", args.max_rms_mm), ("--max-rotation-deg", args.max_rotation_deg)] {
        if !(value.is_finite() && value > 0.0) {
            bail!("{flag} {value} must be a positive number");
        }
    }
    let (camera, base) = read_pairs(&args.pairs)?;
    let fit = kabsch(&camera, &base).with_context(|| format!("{}: Kabsch", args.pairs.display()))?;
    let rms_mm = fit.rms_m * 1e3;
    let rotation_deg = fit.rotation_uncertainty_rad().to_degrees();
    // The working volume as the pairs span it: the farthest pair from their centroid.
    let centre = camera.iter().fold(nalgebra::Vector3::zeros(), |acc, p| acc + p.coords) / camera.len() as f64;
    let reach_m = camera.iter().map(|p| (p.coords - centre).norm()).fold(0.0, f64::max);
    let predicted_mm = fit.predicted_error_m(reach_m) * 1e3;
    if args.json {
        let r = fit.b_from_a.rotation_matrix();
        let t = fit.b_from_a.translation();
        let rotation: Vec<f64> = (0..3).flat_map(|row| (0..3).map(move |col| r[(row, col)])).collect();
        let json = serde_json::json!({
            "rotation": rotation,
            "translation": [t.x, t.y, t.z],
            "rms_m": fit.rms_m,
            "rotation_uncertainty_deg": rotation_deg,
            "predicted_error_mm": predicted_mm,
        });
        println!("{json}");
    } else {
        println!("pair  camera (m)                    base (m)                      residual (mm)");
        for (i, ((c, b), r)) in camera.iter().zip(&base).zip(&fit.residuals_m).enumerate() {
            println!(
                "{:>4}  {:>8.4} {:>8.4} {:>8.4}    {:>8.4} {:>8.4} {:>8.4}    {:>7.2}",
                i + 1,
                c.x,
                c.y,
                c.z,
                b.x,
                b.y,
                b.z,
                r * 1e3
            );
        }
        let t = fit.b_from_a.translation();
        let (roll, pitch, yaw) = fit.b_from_a.rotation().euler_angles();
        println!(
            "base_from_camera: t = ({:.4}, {:.4}, {:.4}) m, rpy = ({:.2}, {:.2}, {:.2})°",
            t.x,
            t.y,
            t.z,
            roll.to_degrees(),
            pitch.to_degrees(),
            yaw.to_degrees()
        );
        println!("RMS residual {rms_mm:.3} mm over {} pairs (tolerance {:.3} mm)", camera.len(), args.max_rms_mm);
        println!(
            "rotation uncertain by {rotation_deg:.3}° (tolerance {:.3}°; spread across the pairs' main axis {:.1} mm); \
             predicted error {predicted_mm:.2} mm at {:.0} mm from their centroid",
            args.max_rotation_deg,
            fit.spread_m[1] * 1e3,
            reach_m * 1e3
        );
    }
    if rms_mm > args.max_rms_mm {
        let (worst, worst_m) = fit
            .residuals_m
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(i, r)| (i + 1, *r))
            .unwrap_or_default();
        bail!(
            "{}: calibration refused: RMS {rms_mm:.3} mm exceeds {:.3} mm (worst: pair {worst}, {:.2} mm); check the pairs",
            args.pairs.display(),
            args.max_rms_mm,
            worst_m * 1e3
        );
    }
    if rotation_deg > args.max_rotation_deg {
        bail!(
            "{}: calibration refused: the rotation is uncertain by {rotation_deg:.2}° (tolerance {:.2}°): the \
             pairs spread only {:.1} mm across their main axis (nearly on a line), so the rotation about it \
             rests on the noise; add pairs away from that line",
            args.pairs.display(),
            args.max_rotation_deg,
            fit.spread_m[1] * 1e3
        );
    }
    if let Some(out) = &args.out {
        let cell = Cell {
            name: args.name.clone(),
            pose_format: PoseFormat::Abb,
            base_from_camera: fit.b_from_a,
            calibration_rms_m: Some(fit.rms_m),
            rig: None,
        };
        cell.save(out)?;
        if !args.json {
            println!("wrote {}", out.display());
        }
    }
    Ok(())
}
