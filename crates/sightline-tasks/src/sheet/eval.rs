//! `sightline eval sheet`: seed 003 Table 1 on synthetic sheets ([`super::synth`]) — four tilted
//! parts at 1.0 to 1.7 m, three consecutive runs each (each run a fresh median of
//! `frames` frames), mean μ, error |μ − M| against the true tilt M and the sample standard
//! deviation σ (n − 1, as the paper's σ = 0.6 for 19°, 19°, 20°) — printed beside the paper's
//! figures, plus the classification confusion matrix over random sheets (≥ 200 parts).

use super::analysis::{PartState, SheetAnalyzer, SheetConfig};
use super::synth::{SynthSheet, TABLE1_DISTANCES_M};
use super::{analyze_with, temporal_median};
use crate::TaskError;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Seed 003 Table 1 as published: measured tilt, three fits, μ, μ − M, σ.
pub const PAPER_TABLE1: [(f64, [f64; 3], f64, f64, f64); 4] = [
    (20.0, [19.0, 19.0, 20.0], 19.3, 0.7, 0.6),
    (25.0, [25.0, 26.0, 27.0], 26.0, 1.0, 1.0),
    (22.0, [25.0, 27.0, 26.0], 26.0, 4.0, 1.0),
    (21.0, [26.0, 27.0, 23.0], 25.3, 4.3, 2.1),
];

/// What to evaluate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SheetEvalConfig {
    /// Seed of every synthetic sheet and noise stream.
    pub seed: u64,
    /// Runs per Table 1 part (the paper: 3).
    pub runs: usize,
    /// Side of the Table 1 parts, metres.
    pub table_part_size_m: f64,
    /// Random sheets for the confusion matrix (20 parts each).
    pub sheets: usize,
    /// The application's configuration.
    pub sheet: SheetConfig,
}

impl Default for SheetEvalConfig {
    fn default() -> Self {
        Self { seed: 3, runs: 3, table_part_size_m: 0.2, sheets: 11, sheet: SheetConfig::default() }
    }
}

/// One row of Table 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TableRow {
    /// Piece number (1 = closest).
    pub piece: usize,
    /// Camera to part centre, metres.
    pub distance_m: f64,
    /// True tilt M, degrees.
    pub true_tilt_deg: f64,
    /// Tilt of each run, degrees (`NaN` when a run found no plane).
    pub runs_deg: Vec<f64>,
    /// Mean μ, degrees.
    pub mean_deg: f64,
    /// |μ − M|, degrees.
    pub error_deg: f64,
    /// Sample standard deviation σ over the runs, degrees.
    pub sigma_deg: f64,
    /// Mean of the plain SVD fit, degrees (the paper's estimator, for comparison).
    pub svd_mean_deg: f64,
    /// The paper's measured tilt, its three fits, μ, μ − M and σ.
    pub paper: (f64, [f64; 3], f64, f64, f64),
}

/// Counts of true state (rows) against predicted state (columns).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ConfusionMatrix {
    /// State names, the order of rows and columns.
    pub labels: Vec<String>,
    /// `counts[true][predicted]`.
    pub counts: Vec<Vec<usize>>,
}

impl ConfusionMatrix {
    fn new() -> Self {
        let labels: Vec<String> = PartState::ALL.iter().map(|s| s.name().to_string()).collect();
        let n = labels.len();
        Self { labels, counts: vec![vec![0; n]; n] }
    }

    fn index(state: PartState) -> usize {
        PartState::ALL.iter().position(|s| *s == state).unwrap_or(0)
    }

    /// Adds one observation.
    pub fn add(&mut self, truth: PartState, predicted: PartState) {
        self.counts[Self::index(truth)][Self::index(predicted)] += 1;
    }

    /// Observations.
    pub fn total(&self) -> usize {
        self.counts.iter().flatten().sum()
    }

    /// Fraction on the diagonal.
    pub fn accuracy(&self) -> f64 {
        let correct: usize = (0..self.counts.len()).map(|i| self.counts[i][i]).sum();
        correct as f64 / self.total().max(1) as f64
    }
}

/// The result of `sightline eval sheet`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SheetEvaluation {
    /// Table 1 rows.
    pub table: Vec<TableRow>,
    /// Confusion matrix over the random sheets.
    pub confusion: ConfusionMatrix,
    /// Largest |μ − M| over the Table 1 rows, degrees.
    pub max_tilt_error_deg: f64,
    /// Largest σ over the Table 1 rows, degrees.
    pub max_sigma_deg: f64,
    /// Diagonal fraction of the confusion matrix.
    pub classification_accuracy: f64,
    /// Parts in the confusion matrix.
    pub parts: usize,
    /// Fallen or absent parts reported as pickable (must be 0).
    pub unsafe_picks: usize,
    /// Median time of the per-part stage per frame over the random sheets (after the median
    /// filter, all cores), milliseconds.
    pub parts_stage_ms: f64,
    /// Median time of the temporal median per frame group, milliseconds.
    pub median_stage_ms: f64,
}

fn mean_sigma(values: &[f64]) -> (f64, f64) {
    let valid: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if valid.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = valid.len() as f64;
    let mean = valid.iter().sum::<f64>() / n;
    let var = if valid.len() > 1 { valid.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0) } else { 0.0 };
    (mean, var.sqrt())
}

fn median(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// Runs the evaluation (deterministic for a seed).
pub fn evaluate_sheet(config: &SheetEvalConfig) -> Result<SheetEvaluation, TaskError> {
    let cfg = &config.sheet;
    let frames_per_run = cfg.frames.max(1);
    // Table 1.
    let sheet = SynthSheet::table1(config.table_part_size_m)?;
    let layout = sheet.layout()?;
    let analyzer = SheetAnalyzer::new(&sheet.camera, sheet.base_from_camera, &layout, cfg)?;
    let runs = config.runs.max(1);
    let mut tilts = vec![Vec::with_capacity(runs); sheet.parts.len()];
    let mut svd = vec![Vec::with_capacity(runs); sheet.parts.len()];
    for run in 0..runs {
        let frames = sheet.frames(config.seed, run * frames_per_run, frames_per_run)?;
        let report = analyze_with(&analyzer, &frames)?;
        for (i, p) in report.parts.iter().enumerate() {
            tilts[i].push(p.tilt_deg.unwrap_or(f64::NAN));
            svd[i].push(p.tilt_svd_deg.unwrap_or(f64::NAN));
        }
    }
    let table: Vec<TableRow> = sheet
        .parts
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let (mean, sigma) = mean_sigma(&tilts[i]);
            TableRow {
                piece: i + 1,
                distance_m: TABLE1_DISTANCES_M.get(i).copied().unwrap_or_else(|| sheet.distance_m(i)),
                true_tilt_deg: p.tilt_deg,
                runs_deg: tilts[i].clone(),
                mean_deg: mean,
                error_deg: (mean - p.tilt_deg).abs(),
                sigma_deg: sigma,
                svd_mean_deg: mean_sigma(&svd[i]).0,
                paper: PAPER_TABLE1[i.min(3)],
            }
        })
        .collect();
    // Confusion matrix over random sheets.
    let mut confusion = ConfusionMatrix::new();
    let mut unsafe_picks = 0;
    let (mut parts_ms, mut median_ms) = (Vec::new(), Vec::new());
    for s in 0..config.sheets {
        let sheet = SynthSheet::random(config.seed.wrapping_add(1000 + s as u64), 5, 4, 1)?;
        let layout = sheet.layout()?;
        let analyzer = SheetAnalyzer::new(&sheet.camera, sheet.base_from_camera, &layout, cfg)?;
        let frames = sheet.frames(config.seed.wrapping_add(s as u64), 0, frames_per_run)?;
        let start = Instant::now();
        let depths: Vec<_> = frames.iter().filter_map(|f| f.depth.as_ref()).collect();
        let filtered = temporal_median(&depths)?;
        median_ms.push(start.elapsed().as_secs_f64() * 1000.0);
        let cropped = super::crop_to_roi(&filtered, &sheet.camera, &sheet.base_from_camera, analyzer.roi())?;
        let start = Instant::now();
        let results = analyzer.analyze(&cropped)?;
        parts_ms.push(start.elapsed().as_secs_f64() * 1000.0);
        for (truth, result) in sheet.parts.iter().zip(&results) {
            confusion.add(truth.state, result.state);
            if result.pickable && !truth.state.pickable() {
                unsafe_picks += 1;
            }
        }
    }
    let max_tilt_error_deg = table.iter().map(|r| r.error_deg).fold(0.0, f64::max);
    let max_sigma_deg = table.iter().map(|r| r.sigma_deg).fold(0.0, f64::max);
    Ok(SheetEvaluation {
        max_tilt_error_deg,
        max_sigma_deg,
        classification_accuracy: confusion.accuracy(),
        parts: confusion.total(),
        unsafe_picks,
        table,
        confusion,
        parts_stage_ms: median(&mut parts_ms),
        median_stage_ms: median(&mut median_ms),
    })
}

/// The evaluation as text: Table 1 beside the paper's figures, then the confusion matrix.
pub fn format_evaluation(evaluation: &SheetEvaluation) -> String {
    let mut out = String::from("Table 1 — tilt of four parts at increasing distance (ours | paper, seed 003)\n");
    out.push_str(&format!(
        "{:>5} {:>6} {:>6}  {:<20} {:>6} {:>6} {:>5} {:>6}  | {:<14} {:>6} {:>6} {:>4}\n",
        "piece", "dist m", "M°", "runs°", "μ°", "|μ-M|", "σ", "svd μ", "runs°", "μ°", "μ-M", "σ"
    ));
    for r in &evaluation.table {
        let runs = r.runs_deg.iter().map(|v| format!("{v:.2}")).collect::<Vec<_>>().join(" ");
        let (_, paper_runs, paper_mean, paper_err, paper_sigma) = r.paper;
        let paper_runs = paper_runs.iter().map(|v| format!("{v:.0}")).collect::<Vec<_>>().join(" ");
        out.push_str(&format!(
            "{:>5} {:>6.2} {:>6.1}  {:<20} {:>6.2} {:>6.2} {:>5.2} {:>6.2}  | {:<14} {:>6.1} {:>6.1} {:>4.1}\n",
            r.piece,
            r.distance_m,
            r.true_tilt_deg,
            runs,
            r.mean_deg,
            r.error_deg,
            r.sigma_deg,
            r.svd_mean_deg,
            paper_runs,
            paper_mean,
            paper_err,
            paper_sigma
        ));
    }
    out.push_str(&format!(
        "max |μ-M| {:.2}° (target ≤ 1.0°, paper 4.3°), max σ {:.2}° (target ≤ 0.5°, paper 2.1°)\n\n",
        evaluation.max_tilt_error_deg, evaluation.max_sigma_deg
    ));
    let c = &evaluation.confusion;
    out.push_str(&format!("Confusion matrix over {} parts (rows: truth, columns: predicted)\n", c.total()));
    out.push_str(&format!("{:>12}", ""));
    for l in &c.labels {
        out.push_str(&format!(" {l:>11}"));
    }
    out.push('\n');
    for (label, row) in c.labels.iter().zip(&c.counts) {
        out.push_str(&format!("{label:>12}"));
        for n in row {
            out.push_str(&format!(" {n:>11}"));
        }
        out.push('\n');
    }
    out.push_str(&format!(
        "accuracy {:.1} % (target 100 %), fallen/absent reported pickable: {}\nper-part stage {:.2} ms per 20-part frame, median filter {:.2} ms\n",
        100.0 * evaluation.classification_accuracy,
        evaluation.unsafe_picks,
        evaluation.parts_stage_ms,
        evaluation.median_stage_ms
    ));
    out
}
