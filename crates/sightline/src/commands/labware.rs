//! The labware application of seed 000 on the command line: `teach`, `locate` and `demo`.

use crate::dataset::SceneInput;
use anyhow::{Context, Result, bail};
use sightline_marks::MarkKind;
use sightline_sim::CellKind;
use sightline_tasks::labware::{Catalog, LabwareConfig, LabwareLocator, MarkClass, annotate, default_catalog};
use sightline_tasks::{Locator, Report, TargetQuery};
use std::path::{Path, PathBuf};

/// Reads a labware config (TOML), or the defaults.
pub fn load_config(path: Option<&Path>) -> Result<LabwareConfig> {
    crate::commands::read_toml(path)
}

/// The catalog in `dir`, or the project's own marks taught with `config`.
pub fn load_catalog(dir: Option<&Path>, config: &LabwareConfig) -> Result<Catalog> {
    match dir {
        Some(dir) => Ok(Catalog::load(dir)?),
        None => Ok(default_catalog(config, false)?),
    }
}

#[derive(Debug, clap::Args)]
pub struct TeachArgs {
    #[command(subcommand)]
    what: TeachWhat,
}

#[derive(Debug, clap::Subcommand)]
enum TeachWhat {
    /// Teach one mark from its reference image (the paper's offline step).
    Mark {
        /// Mark id.
        #[arg(long)]
        id: u32,
        /// `labware` (lid mark, grasping) or `holder` (placing mark).
        #[arg(long)]
        kind: String,
        /// Reference image of the printed mark, cropped to its border.
        #[arg(long)]
        image: PathBuf,
        /// Printed size, millimetres: `W×H` or `WxH`.
        #[arg(long)]
        size_mm: String,
        /// Catalog folder (created or extended).
        #[arg(long)]
        out: PathBuf,
        /// Labware config (TOML) whose preprocessing the mark is taught with.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Replace the mark if the catalog has it already (refused otherwise).
        #[arg(long)]
        replace: bool,
    },
    /// Teach the project's own mark designs (lids 1–24, holders 1–8) into a catalog folder.
    Defaults {
        /// Catalog folder.
        #[arg(long)]
        out: PathBuf,
        /// Teach the red-white lid variant (Fig. 16) instead of the dark one (Fig. 12).
        #[arg(long)]
        red_white: bool,
        /// Labware config (TOML).
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// Teach a belt part from its CAD (seed 002): stable poses, ranked, with POI heights.
    Object(crate::commands::teach_object::Args),
    /// Write one of the project's mark designs as a PNG, ready to print.
    Render {
        /// `lid`, `lid_red_white`, `holder` or `decoy`.
        #[arg(long)]
        kind: String,
        /// Mark id.
        #[arg(long)]
        id: u32,
        /// Resolution, pixels per millimetre.
        #[arg(long, default_value_t = 10.0)]
        px_per_mm: f64,
        /// Output PNG.
        #[arg(long)]
        out: PathBuf,
    },
}

/// Longest side `teach render` draws, pixels: a print at 1200 dpi of a 340 mm mark.
const MAX_RENDER_SIDE_PX: f64 = 16_384.0;

fn parse_size_mm(text: &str) -> Result<[f64; 2]> {
    let normalized = text.replace(['×', 'X'], "x");
    let (w, h) = normalized.split_once('x').with_context(|| format!("--size-mm {text:?}: expected W×H"))?;
    let parse = |s: &str| {
        s.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v > 0.0)
            .with_context(|| format!("--size-mm {text:?}: {s:?} is not a positive number of millimetres"))
    };
    Ok([parse(w)?, parse(h)?])
}

fn parse_mark_kind(text: &str) -> Result<MarkKind> {
    Ok(match text.to_ascii_lowercase().as_str() {
        "lid" | "labware" => MarkKind::Lid,
        "lid_red_white" | "red_white" => MarkKind::LidRedWhite,
        "holder" => MarkKind::Holder,
        "decoy" => MarkKind::Decoy,
        _ => bail!("--kind {text:?}: expected lid, lid_red_white, holder or decoy"),
    })
}

pub fn teach(args: TeachArgs) -> Result<()> {
    match args.what {
        TeachWhat::Object(args) => crate::commands::teach_object::run(args)?,
        TeachWhat::Mark { id, kind, image, size_mm, out, config, replace } => {
            let config = load_config(config.as_deref())?;
            let class =
                MarkClass::parse(&kind).with_context(|| format!("--kind {kind:?}: expected labware or holder"))?;
            let size_mm = parse_size_mm(&size_mm)?;
            let reference = sightline_scene::read_rgb(&image)?;
            let mut catalog = if out.join("catalog.json").is_file() { Catalog::load(&out)? } else { Catalog::new() };
            if catalog.get(class, id).is_some() && !replace {
                bail!("{}: the catalog has {class} {id} already; give --replace to teach it anew", out.display());
            }
            catalog.teach(class, id, &reference, size_mm, &config.preprocess, &config.teach)?;
            catalog.save(&out)?;
            let mark = catalog.get(class, id).context("taught mark vanished")?;
            println!(
                "taught {} ({:.0}×{:.0} mm) into {}; the catalog holds {} marks",
                mark.label(),
                size_mm[0],
                size_mm[1],
                out.display(),
                catalog.len()
            );
        }
        TeachWhat::Defaults { out, red_white, config } => {
            let config = load_config(config.as_deref())?;
            let catalog = default_catalog(&config, red_white)?;
            catalog.save(&out)?;
            println!("taught {} marks into {}", catalog.len(), out.display());
        }
        TeachWhat::Render { kind, id, px_per_mm, out } => {
            let kind = parse_mark_kind(&kind)?;
            let size = kind.size();
            let longest_px = size.width_m.max(size.height_m) * 1e3 * px_per_mm;
            if !(px_per_mm.is_finite() && px_per_mm > 0.0 && longest_px <= MAX_RENDER_SIDE_PX) {
                bail!(
                    "--px-per-mm {px_per_mm}: needs a positive resolution that keeps the {:.0} mm mark within \
                     {MAX_RENDER_SIDE_PX} px (at most {:.0} px/mm)",
                    size.width_m.max(size.height_m) * 1e3,
                    MAX_RENDER_SIDE_PX / (size.width_m.max(size.height_m) * 1e3)
                );
            }
            let image = sightline_marks::mark_image(kind, id, px_per_mm);
            image.save(&out).with_context(|| format!("writing {}", out.display()))?;
            println!(
                "wrote {} ({}×{} px, print at {:.0}×{:.0} mm)",
                out.display(),
                image.width(),
                image.height(),
                size.width_m * 1e3,
                size.height_m * 1e3
            );
        }
    }
    Ok(())
}

#[derive(Debug, clap::Args)]
pub struct LocateArgs {
    #[command(flatten)]
    input: SceneInput,
    /// Catalog folder (from `sightline teach`); the project's own marks when omitted.
    #[arg(long)]
    catalog: Option<PathBuf>,
    /// `labware:8`, `holder:3`, `labware`, `holder` or `all`.
    #[arg(long, default_value = "all")]
    target: String,
    /// Frame index.
    #[arg(long, default_value_t = 0)]
    frame: usize,
    /// Labware config (TOML).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Annotated picture.
    #[arg(long, default_value = "locate.png")]
    picture: PathBuf,
    /// Also write the detection image after preprocessing (what the feature detector sees).
    #[arg(long)]
    detection_image: Option<PathBuf>,
}

pub fn locate(args: LocateArgs) -> Result<()> {
    let config = load_config(args.config.as_deref())?;
    let query = TargetQuery::parse(&args.target).map_err(|e| anyhow::anyhow!("--target: {e}"))?;
    let catalog = load_catalog(args.catalog.as_deref(), &config)?;
    let locator = LabwareLocator::new(catalog, config)?;
    let dataset = args.input.open()?;
    let frame = dataset.frame(args.frame)?;
    let report = locator.locate_frame(&frame, &query)?;
    annotate(&frame, &report).save(&args.picture).with_context(|| format!("writing {}", args.picture.display()))?;
    if let Some(path) = &args.detection_image {
        locator.preprocessed_view(&frame)?.save(path).with_context(|| format!("writing {}", path.display()))?;
        eprintln!("detection image: {}", path.display());
    }
    println!("{}", serde_json::to_string_pretty(&report)?);
    eprintln!("picture: {}", args.picture.display());
    Ok(())
}

#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Seed of the simulated workstation.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Simulator knobs, e.g. `--set lighting=N_L`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Annotated picture.
    #[arg(long, default_value = "demo.png")]
    picture: PathBuf,
}

/// Prints a report as a table, with the error against ground truth where known.
fn print_table(report: &Report, truth: &[sightline_scene::GtObject]) {
    println!(
        "{:<8} {:>3}  {:<10} {:>5}  {:>8} {:>8} {:>8}  {:>8}  reason",
        "kind", "id", "state", "score", "x mm", "y mm", "z mm", "err mm"
    );
    let class_of = |kind: &str| if kind == "holder" { "holder_mark" } else { "labware_mark" };
    let in_view = |t: &&sightline_tasks::TargetReport| {
        t.pose.is_some() || truth.iter().any(|g| g.class == class_of(&t.kind) && g.obj_id == t.id)
    };
    let shown: Vec<_> = report.targets.iter().filter(in_view).collect();
    for t in &shown {
        let class = class_of(&t.kind);
        let position = t.pose.map(|p| p.translation());
        let error = position.and_then(|p| {
            truth
                .iter()
                .find(|g| g.class == class && g.obj_id == t.id)
                .and_then(|g| g.points_of_interest.get("mark_centre"))
                .map(|c| ((p.x - c[0]).powi(2) + (p.y - c[1]).powi(2) + (p.z - c[2]).powi(2)).sqrt() * 1e3)
        });
        let mm = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{:.1}", v * 1e3));
        println!(
            "{:<8} {:>3}  {:<10} {:>5.2}  {:>8} {:>8} {:>8}  {:>8}  {}",
            t.kind,
            t.id,
            t.state,
            t.score,
            mm(position.map(|p| p.x)),
            mm(position.map(|p| p.y)),
            mm(position.map(|p| p.z)),
            error.map_or("-".to_string(), |e| format!("{e:.2}")),
            t.reason
        );
    }
    let hidden = report.targets.len() - shown.len();
    if hidden > 0 {
        println!("({hidden} other catalog marks are not in this scene and were not found)");
    }
    let timings: Vec<String> = report.timings_ms.iter().map(|(stage, ms)| format!("{stage} {ms:.1} ms")).collect();
    println!("timings: {}", timings.join(", "));
}

pub fn demo(args: DemoArgs) -> Result<()> {
    let overrides = crate::commands::sim::parse_overrides(&args.overrides)?;
    let started = std::time::Instant::now();
    let (frame, truth) = sightline_sim::render_cell(CellKind::Labware, args.seed, 0, &overrides)
        .context("rendering the simulated workstation")?;
    let render_s = started.elapsed().as_secs_f64();
    let config = LabwareConfig::default();
    let started = std::time::Instant::now();
    let locator = LabwareLocator::new(default_catalog(&config, false)?, config)?;
    let teach_s = started.elapsed().as_secs_f64();
    let report = locator.locate_frame(&frame, &TargetQuery::All)?;
    println!(
        "sightline demo: simulated labware workstation (seed {}, rendered in {render_s:.2} s), {} marks taught in {teach_s:.2} s",
        args.seed,
        locator.catalog().len()
    );
    print_table(&report, &truth);
    annotate(&frame, &report).save(&args.picture).with_context(|| format!("writing {}", args.picture.display()))?;
    println!("picture: {}", args.picture.display());
    Ok(())
}
