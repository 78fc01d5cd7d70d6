//! `sightline eval labware|sheet`: the papers' experiments on simulated cells, printed beside
//! the papers' figures, with `--json` summaries.

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use sightline_eval::labware::{LabwareEvalConfig, format_evaluation, render_bar_chart};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(Debug, clap::Subcommand)]
enum What {
    /// Seed 000's experiment: every mark at P1–P8 under each condition (Tables 2–6, Fig. 14).
    Labware(LabwareArgs),
    /// Seed 003's experiment: Table 1 (tilt at 1.0–1.7 m, three runs) and the confusion matrix.
    Sheet(SheetArgs),
}

#[derive(Debug, clap::Args)]
struct SheetArgs {
    /// Runs per Table 1 part (the paper: 3), each the median of 3 frames.
    #[arg(long, default_value_t = 3)]
    runs: usize,
    /// Random sheets of 24 parts for the confusion matrix.
    #[arg(long, default_value_t = 9)]
    sheets: usize,
    /// Simulator seed.
    #[arg(long, default_value_t = 3)]
    seed: u64,
    /// Print the evaluation as JSON (max_tilt_error_deg, max_sigma_deg, classification_accuracy, parts…).
    #[arg(long)]
    json: bool,
}

#[derive(Debug, clap::Args)]
struct LabwareArgs {
    /// Trials (frames) per position and condition; the paper used 20.
    #[arg(long, default_value_t = 20)]
    trials: usize,
    /// Conditions to run (comma-separated; default all): N, N_L, Br_Co, Br_Co_L, GS_HE, GS_HE_L,
    /// red HSV, lidless rack…
    #[arg(long, value_delimiter = ',')]
    conditions: Vec<String>,
    /// Simulator seed.
    #[arg(long, default_value_t = 2017)]
    seed: u64,
    /// Bar chart like the paper's Fig. 14.
    #[arg(long, default_value = "labware_eval.png")]
    chart: PathBuf,
    /// Print the summary as JSON (trials, success_rate, false_positives, median_ms, position_rmse_mm…).
    #[arg(long)]
    json: bool,
}

fn progress_bar(prefix: &str) -> ProgressBar {
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} {msg} {elapsed_precise} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_prefix(prefix.to_string());
    bar
}

pub fn run(args: Args) -> Result<()> {
    match args.what {
        What::Labware(args) => labware(args),
        What::Sheet(args) => sheet(args),
    }
}

fn labware(args: LabwareArgs) -> Result<()> {
    let config = LabwareEvalConfig {
        trials_per_position: args.trials,
        seed: args.seed,
        conditions: args.conditions.clone(),
        ..LabwareEvalConfig::default()
    };
    let bar = progress_bar("eval labware");
    let evaluation = sightline_eval::labware::evaluate_with_progress(&config, &|done, total, condition| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
        bar.set_message(condition.to_string());
    })?;
    bar.finish_and_clear();
    render_bar_chart(&evaluation).save(&args.chart).with_context(|| format!("writing {}", args.chart.display()))?;
    if args.json {
        let mut value = serde_json::to_value(&evaluation.summary)?;
        if let Some(map) = value.as_object_mut() {
            map.insert("conditions".into(), serde_json::to_value(&evaluation.results)?);
            map.insert("seed".into(), evaluation.seed.into());
        }
        println!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        print!("{}", format_evaluation(&evaluation));
        println!("chart: {}", args.chart.display());
    }
    Ok(())
}

fn sheet(args: SheetArgs) -> Result<()> {
    use sightline_eval::sheet::{SheetEvalConfig, evaluate_sheet, format_evaluation};
    let config =
        SheetEvalConfig { seed: args.seed, runs: args.runs, sheets: args.sheets, ..SheetEvalConfig::default() };
    let evaluation = evaluate_sheet(&config)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&evaluation)?);
    } else {
        print!("{}", format_evaluation(&evaluation));
    }
    Ok(())
}
