//! `sightline sheet SCENE --layout parts.csv|job.dxf [--frames 3] [--serial /dev/ttyUSB0]`:
//! the laser-cut part check of seed 003 on a recorded or simulated scene — per-part table, the
//! Fig. 6b picture, and optionally each pick sent to an ABB robot over a serial line. A sheet
//! with an empty cut-out, or a tilt near the aligned line, is looked at a second time on the
//! scene's following frames, up to `second_look_frames` (those verdicts rest on their mean).

use crate::dataset::SceneInput;
use anyhow::{Context, Result, bail};
use sightline_serial::{LinkConfig, Pick, RobotLink};
use sightline_tasks::TaskError;
use sightline_tasks::sheet::{Layout, SheetAnalyzer, SheetConfig, analyze_with_second_look, annotate_depth};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    input: SceneInput,
    /// Part layout from the cutting job: CSV, JSON or DXF. Defaults to SCENE/layout.csv.
    #[arg(long)]
    layout: Option<PathBuf>,
    /// Frames in the temporal median (the paper uses 3).
    #[arg(long, default_value_t = 3)]
    frames: usize,
    /// First frame of the median window.
    #[arg(long, default_value_t = 0)]
    first: usize,
    /// Analysis settings (TOML with the fields of SheetConfig); the paper's defaults otherwise.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Where to write the Fig. 6b picture.
    #[arg(long, default_value = "sheet.png")]
    picture: PathBuf,
    /// Print the report as JSON instead of the table.
    #[arg(long)]
    json: bool,
    /// Serial port of the robot controller: each pickable part is sent and acknowledged.
    #[arg(long)]
    serial: Option<String>,
    /// Baud rate of the serial port (8N1).
    #[arg(long, default_value_t = 115_200)]
    baud: u32,
}

pub fn run(args: Args) -> Result<()> {
    let dataset = args.input.open()?;
    let layout_path = args.layout.clone().unwrap_or_else(|| args.input.scene.join("layout.csv"));
    let layout = Layout::load(&layout_path)?;
    let mut config: SheetConfig = crate::commands::read_toml(args.config.as_deref())?;
    if args.frames == 0 {
        bail!("--frames must be at least 1");
    }
    config.frames = args.frames;
    config.second_look_frames = config.second_look_frames.max(args.frames);
    let end = args.first + args.frames;
    if end > dataset.len() {
        bail!(
            "{}: the median needs frames {}..{} but the scene has {}",
            args.input.scene.display(),
            args.first,
            end,
            dataset.len()
        );
    }
    let mut frames = (args.first..end).map(|i| dataset.frame(i)).collect::<Result<Vec<_>, _>>()?;
    let camera = frames[frames.len() - 1].rig.depth.context("the scene's frames have no depth camera")?;
    let analyzer = SheetAnalyzer::new(&camera, frames[frames.len() - 1].base_from_depth_camera(), &layout, &config)?;
    // An empty cut-out or a near-line tilt is judged on the mean of `second_look_frames`.
    let mut looks = analyze_with_second_look(&analyzer, &mut frames, |count| {
        (end..(end + count).min(dataset.len()))
            .map(|i| dataset.frame(i))
            .collect::<Result<Vec<_>, _>>()
            .map_err(TaskError::from)
    })?;
    let report = looks.pop().context("no report")?;
    if looks.len() == 1 {
        eprintln!("second look: temporal mean of {} frames", report.mean_frames);
    }
    if report.wants_second_look {
        eprintln!(
            "a second look wants {2} frames (second_look_frames) but the scene has {1}: the verdicts rest on \
             a mean of {0}",
            report.mean_frames,
            dataset.len(),
            config.second_look_frames
        );
    }
    let base_from_depth = frames[frames.len() - 1].base_from_depth_camera();
    let picture = annotate_depth(&report, &base_from_depth);
    picture.save(&args.picture).with_context(|| format!("writing {}", args.picture.display()))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report.to_report())?);
    } else {
        print!("{}", report.to_table());
        eprintln!("picture: {}", args.picture.display());
    }
    if let Some(port) = &args.serial {
        let mut link = RobotLink::open(port, args.baud, LinkConfig::default())
            .with_context(|| format!("opening robot link {port}"))?;
        for part in report.parts.iter().filter(|p| p.pickable) {
            let Some(target) = part.pose else { continue };
            let pick = Pick { part_id: part.id, target, approach: part.approach_pose };
            let seq = link.send(&pick).with_context(|| format!("sending part {} to {port}", part.id))?;
            eprintln!("part {} sent as #{seq}, acknowledged", part.id);
        }
    }
    Ok(())
}
