//! `sightline eval sheet`: seed 003 Table 1 and the classification confusion matrix, measured on
//! frames of sightline-sim's `sheet` cell with its Kinect v1 model: a [`SheetScenario`] names
//! what to render (the sim's knob names in [`SheetScenario::overrides`]), [`sim_shot`] renders
//! it.
//!
//! * **Table 1** ([`table1_scenario`]): four tilted parts (true tilts 20°, 25°, 22°, 21°, the
//!   paper's measurements) in a row seen obliquely, so that they lie ≈ 1.0, 1.2, 1.45 and 1.7 m
//!   from the depth camera; three consecutive runs (the paper's "three consecutive times"), each
//!   on a fresh temporal median of `frames` (3) frames; mean μ, error |μ − M| against the
//!   ground-truth tilt M and the sample standard deviation σ (n − 1, as the paper's σ = 0.6 for
//!   19°, 19°, 20°), printed beside the paper's figures.
//! * **Confusion matrix** ([`confusion_scenarios`]): random sheets of 6 × 4 parts (40 % aligned,
//!   30 % tilted 8–30°, 15 % fallen, 15 % absent) under varied camera poses; truth from the
//!   generator's ground truth (`state` of class `part`), one median of `frames` frames each;
//!   a sheet whose report wants a second look (an empty cut-out, or a tilt near the 5° line:
//!   [`SheetConfig::wants_second_look`]) gets the following frames up to
//!   `second_look_frames` and is analysed again, as a cell would (`second_looks` counts them).
//!   An answer is correct when it is the true state, or when it is `fallen_or_absent` and the
//!   ground truth says the depth camera could not have told: for a part that fell, or one in its
//!   cut-out, less than [`HEDGE_MAX_TOP_SEEN`] of its top measurable (sightline-sim's `seen_top`,
//!   ray cast from the depth camera: in line of sight and within the depth model's grazing
//!   limit; a part in its cut-out tilted away from the camera can show its top only edge-on, and
//!   then to the sensor the cut-out looks empty); for a picked one, less than
//!   [`HEDGE_MAX_LANDING_SEEN`] of its landing zone (`seen_landing_zone`). A hedge where the
//!   camera could see is an error (`needless_hedges`), and so is a hedge on a frame without
//!   those attributes.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sightline_contract::{FrameWindow, TaskError};
use sightline_geometry::median_in_place;
use sightline_scene::{Frame, GtObject};
use sightline_sim::{CellKind, SimError, render_cell};
use sightline_tasks::sheet::{Layout, PartState, SheetAnalyzer, SheetConfig, analyze_with, analyze_with_second_look};

/// A part (fallen, or in its cut-out) of whose top less than this fraction the depth camera can
/// measure may be answered `fallen_or_absent` (the detected fallen parts of the default
/// evaluation show 5 % and more of their top).
pub const HEDGE_MAX_TOP_SEEN: f64 = 0.1;

/// A picked part of whose landing zone less than this fraction is in the depth camera's view
/// may be answered `fallen_or_absent`: a part covers about 40 % of its landing zone (the
/// footprint grown by 30 mm), so with 80 % in view no place hides most of it.
pub const HEDGE_MAX_LANDING_SEEN: f64 = 0.8;

/// Seed 003 Table 1 as published: measured tilt, three fits, μ, μ − M, σ.
pub const PAPER_TABLE1: [(f64, [f64; 3], f64, f64, f64); 4] = [
    (20.0, [19.0, 19.0, 20.0], 19.3, 0.7, 0.6),
    (25.0, [25.0, 26.0, 27.0], 26.0, 1.0, 1.0),
    (22.0, [25.0, 27.0, 26.0], 26.0, 4.0, 1.0),
    (21.0, [26.0, 27.0, 23.0], 25.3, 4.3, 2.1),
];

/// One static sheet to render: the sim's `sheet` cell knobs that the evaluation sets. Every
/// part's state and tilt and the tilt axis are given, so consecutive frames differ only by
/// sensor noise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SheetScenario {
    /// Name, for messages.
    pub name: String,
    /// Seed of the scene and its noise streams.
    pub seed: u64,
    /// Sheet size `[x, y]`, metres.
    pub sheet_size_m: [f64; 2],
    /// Built-in grid `[columns, rows]` (parts numbered row by row from 1; shapes cycle rect,
    /// disc, L).
    pub grid: [u32; 2],
    /// Camera distance to the sheet centre, metres.
    pub distance_m: f64,
    /// Camera elevation above the sheet plane, degrees.
    pub elevation_deg: f64,
    /// Camera azimuth around z, degrees (0 = from −x).
    pub azimuth_deg: f64,
    /// State per part, layout order (`aligned`, `tilted`, `fallen` or `absent`).
    pub states: Vec<PartState>,
    /// Tilt per part, degrees (used for tilted parts).
    pub tilts_deg: Vec<f64>,
    /// Azimuth of every tilt axis in the sheet plane, degrees.
    pub tilt_axis_deg: f64,
}

impl SheetScenario {
    /// The scenario as `key=value` overrides of sightline-sim's `sheet` cell
    /// (`sightline sim sheet --set key=value`, `sightline_sim::render_cell`).
    pub fn overrides(&self) -> Vec<(String, String)> {
        let list = |v: &[f64]| v.iter().map(|t| format!("{t}")).collect::<Vec<_>>().join(",");
        let states = self.states.iter().map(|s| s.name()).collect::<Vec<_>>().join(",");
        vec![
            ("sheet_width_m".into(), format!("{}", self.sheet_size_m[0])),
            ("sheet_height_m".into(), format!("{}", self.sheet_size_m[1])),
            ("grid_cols".into(), self.grid[0].to_string()),
            ("grid_rows".into(), self.grid[1].to_string()),
            ("distance_m".into(), format!("{}", self.distance_m)),
            ("elevation_deg".into(), format!("{}", self.elevation_deg)),
            ("azimuth_deg".into(), format!("{}", self.azimuth_deg)),
            ("states".into(), states),
            ("tilts_deg".into(), list(&self.tilts_deg)),
            ("tilt_axis_deg".into(), format!("{}", self.tilt_axis_deg)),
        ]
    }
}

/// Consecutive frames of one scenario, as a generator renders them.
#[derive(Debug, Clone)]
pub struct SheetShot {
    /// The frames, oldest first (indices `first..first + count`).
    pub frames: Vec<Frame>,
    /// The cutting job's layout (sightline-sim writes it as `layout.csv`).
    pub layout: Layout,
    /// Ground truth of the last frame (class `part`: `state`, `tilt_deg`, `part_centre`).
    pub truth: Vec<GtObject>,
}

/// A simulator error as the tasks crate's error, naming the scenario.
pub fn sim_error(scenario: &SheetScenario, e: SimError) -> TaskError {
    TaskError::BadInput { source_name: format!("sightline-sim sheet cell ({})", scenario.name), message: e.to_string() }
}

/// Frames `first..first + count` of `scenario` from sightline-sim's `sheet` cell, with the
/// layout the cell writes as `layout.csv` and the last frame's ground truth. `extra` overrides
/// are appended to the scenario's (e.g. `depth_model=ideal`).
pub fn sim_shot_with(
    scenario: &SheetScenario,
    first: usize,
    count: usize,
    extra: &[(&str, &str)],
) -> Result<SheetShot, TaskError> {
    let mut overrides = scenario.overrides();
    overrides.extend(extra.iter().map(|(k, v)| (k.to_string(), v.to_string())));
    let mut frames = Vec::with_capacity(count);
    let mut truth = Vec::new();
    for index in first..first + count {
        let (frame, gt) =
            render_cell(CellKind::Sheet, scenario.seed, index, &overrides).map_err(|e| sim_error(scenario, e))?;
        frames.push(frame);
        truth = gt;
    }
    let csv = sightline_sim::SheetConfig::from_overrides(&overrides)
        .and_then(|c| c.layout_csv())
        .map_err(|e| sim_error(scenario, e))?;
    let layout = Layout::from_csv_str(&csv, &format!("{} layout.csv", scenario.name))?;
    Ok(SheetShot { frames, layout, truth })
}

/// [`sim_shot_with`] without extra overrides.
pub fn sim_shot(scenario: &SheetScenario, first: usize, count: usize) -> Result<SheetShot, TaskError> {
    sim_shot_with(scenario, first, count, &[])
}

/// The Table 1 scene: a 1.2 × 0.3 m sheet with a row of four parts (rect, disc, L, rect; about
/// 0.21 m) tilted 20°, 25°, 22° and 21° about an axis at 30°, seen from 1.32 m at 37.3° elevation
/// along the row, which puts the parts at ≈ 1.0, 1.2, 1.45 and 1.7 m from the camera.
pub fn table1_scenario(seed: u64) -> SheetScenario {
    SheetScenario {
        name: "table1".into(),
        seed,
        sheet_size_m: [1.2, 0.3],
        grid: [4, 1],
        distance_m: 1.32,
        elevation_deg: 37.3,
        azimuth_deg: 0.0,
        states: vec![PartState::Tilted; 4],
        tilts_deg: PAPER_TABLE1.iter().map(|r| r.0).collect(),
        tilt_axis_deg: 30.0,
    }
}

/// `count` random 1.0 × 0.7 m sheets of 6 × 4 parts (24 each, 0.1–0.12 m) for the confusion
/// matrix, deterministic for a seed: states 40 % aligned, 30 % tilted (8–30°), 15 % fallen, 15 %
/// absent; camera 1.4–1.6 m from the sheet centre at 50–70° elevation (every third sheet 80–88°),
/// azimuth ±15° (the whole sheet in view, parts 1.1–1.9 m away); tilt axis 0–180°.
pub fn confusion_scenarios(seed: u64, count: usize) -> Vec<SheetScenario> {
    (0..count)
        .map(|k| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EE7_0003 ^ (k as u64).wrapping_mul(0x9E37_79B9));
            let n = 24;
            let mut states = Vec::with_capacity(n);
            let mut tilts = Vec::with_capacity(n);
            for _ in 0..n {
                let draw: f64 = rng.random_range(0.0..1.0);
                let state = if draw < 0.4 {
                    PartState::Aligned
                } else if draw < 0.7 {
                    PartState::Tilted
                } else if draw < 0.85 {
                    PartState::Fallen
                } else {
                    PartState::Absent
                };
                states.push(state);
                tilts.push((rng.random_range(8.0..30.0f64) * 10.0).round() / 10.0);
            }
            let distance_m = (rng.random_range(1.4..1.6f64) * 100.0).round() / 100.0;
            // Every third sheet seen from nearly overhead (80–88°), where more of the floor
            // below a cut-out is in view (still under half of its landing zone: the sheet
            // hides the ring around the cut-out, the slats the rest).
            let oblique = rng.random_range(50.0..70.0f64);
            SheetScenario {
                name: format!("random sheet {k}"),
                seed: seed.wrapping_add(1000 + k as u64),
                sheet_size_m: [1.0, 0.7],
                grid: [6, 4],
                distance_m,
                elevation_deg: if k % 3 == 2 { 80.0 + 0.4 * (oblique - 50.0) } else { oblique }.round(),
                azimuth_deg: rng.random_range(-15.0..15.0f64).round(),
                states,
                tilts_deg: tilts,
                tilt_axis_deg: rng.random_range(0.0..180.0f64).round(),
            }
        })
        .collect()
}

/// What to evaluate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SheetEvalConfig {
    /// Seed of every scenario.
    pub seed: u64,
    /// Runs per Table 1 part (the paper: 3).
    pub runs: usize,
    /// Random sheets for the confusion matrix (24 parts each).
    pub sheets: usize,
    /// The application's configuration.
    pub sheet: SheetConfig,
}

impl Default for SheetEvalConfig {
    fn default() -> Self {
        Self { seed: 3, runs: 3, sheets: 9, sheet: SheetConfig::default() }
    }
}

/// One row of Table 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TableRow {
    /// Piece number (1 = closest).
    pub piece: usize,
    /// Part id in the layout.
    pub part_id: u32,
    /// Depth camera to the part's true centre, metres.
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

    /// Fraction with the right pick decision, the paper's three colours: aligned (pick), tilted
    /// (pick with the tilted tool frame), fallen or absent (leave; red in Fig. 6b), not visible.
    pub fn decision_accuracy(&self) -> f64 {
        let group = |s: PartState| match s {
            PartState::Fallen | PartState::Absent | PartState::FallenOrAbsent => 2,
            PartState::Aligned => 0,
            PartState::Tilted => 1,
            PartState::NotVisible => 3,
        };
        let mut correct = 0;
        for (t, row) in PartState::ALL.iter().zip(&self.counts) {
            for (p, n) in PartState::ALL.iter().zip(row) {
                if group(*t) == group(*p) {
                    correct += n;
                }
            }
        }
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
    /// Fraction of correct answers: the diagonal plus the `fallen_or_absent` answers the ground
    /// truth allows (module doc).
    pub classification_accuracy: f64,
    /// Diagonal fraction of the confusion matrix (no hedge counted).
    pub strict_accuracy: f64,
    /// Fraction with the right pick decision ([`ConfusionMatrix::decision_accuracy`]).
    pub decision_accuracy: f64,
    /// Parts in the confusion matrix.
    pub parts: usize,
    /// Fallen or absent parts reported as pickable (must be 0).
    pub unsafe_picks: usize,
    /// `fallen_or_absent` answers where the camera could not tell (counted correct).
    pub hedges: usize,
    /// Of those, parts that truly fell.
    pub hedged_fallen: usize,
    /// `fallen_or_absent` answers where the camera could have told (counted wrong).
    pub needless_hedges: usize,
    /// Confusion sheets.
    pub sheets: usize,
    /// Of those, the sheets analysed a second time on `second_look_frames` frames.
    pub second_looks: usize,
    /// Median time of the ROI crop and per-part stage per frame over the random sheets (after
    /// the median filter, all cores, in whatever profile the caller built), milliseconds.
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

/// True when `fallen_or_absent` is a right answer for a part whose true state is `truth`: the
/// ground truth's `seen_top` / `seen_landing_zone` say the depth camera could not tell (module
/// doc). `false` without those attributes.
pub fn hedge_allowed(gt: &GtObject, truth: PartState) -> bool {
    let seen = |name: &str| gt.attributes.get(name).and_then(serde_json::Value::as_f64);
    match truth {
        PartState::Fallen | PartState::Aligned | PartState::Tilted => {
            seen("seen_top").is_some_and(|f| f < HEDGE_MAX_TOP_SEEN)
        }
        PartState::Absent => seen("seen_landing_zone").is_some_and(|f| f < HEDGE_MAX_LANDING_SEEN),
        PartState::FallenOrAbsent | PartState::NotVisible => false,
    }
}

fn truth_state(gt: &GtObject) -> Result<PartState, TaskError> {
    gt.state.as_deref().and_then(PartState::parse).ok_or_else(|| TaskError::BadInput {
        source_name: "sheet ground truth".into(),
        message: format!("part {} has state {:?}; expected aligned, tilted, fallen or absent", gt.obj_id, gt.state),
    })
}

fn truth_for(truth: &[GtObject], id: u32) -> Result<&GtObject, TaskError> {
    truth.iter().find(|g| g.class == "part" && g.obj_id == id).ok_or_else(|| TaskError::BadInput {
        source_name: "sheet ground truth".into(),
        message: format!("no ground truth for part {id}"),
    })
}

/// Runs the evaluation on simulated frames (deterministic for the config).
pub fn evaluate_sheet(config: &SheetEvalConfig) -> Result<SheetEvaluation, TaskError> {
    let cfg = &config.sheet;
    let frames_per_run = cfg.frames.max(1);
    // Table 1: runs of consecutive frames of one static scene.
    let scenario = table1_scenario(config.seed);
    let runs = config.runs.max(1);
    let mut analyzer: Option<SheetAnalyzer> = None;
    // (part id, distance, true tilt, tilt per run, SVD tilt per run)
    type Row = (u32, f64, f64, Vec<f64>, Vec<f64>);
    let mut rows: Vec<Row> = Vec::new();
    for run in 0..runs {
        let shot = sim_shot(&scenario, run * frames_per_run, frames_per_run)?;
        let Some(last) = shot.frames.last() else { continue };
        if analyzer.is_none() {
            let camera = last
                .rig
                .depth
                .ok_or_else(|| TaskError::BadFrame { index: last.index, what: "no depth camera in the rig".into() })?;
            let eye = last.base_from_depth_camera().translation();
            for part in &shot.layout.parts {
                let gt = truth_for(&shot.truth, part.id)?;
                let centre = gt.points_of_interest.get("part_centre").copied().unwrap_or([part.x_m, part.y_m, 0.0]);
                let distance = (nalgebra::Vector3::from(centre) - eye).norm();
                rows.push((part.id, distance, gt.tilt_deg.unwrap_or(f64::NAN), Vec::new(), Vec::new()));
            }
            analyzer = Some(SheetAnalyzer::new(&camera, last.base_from_depth_camera(), &shot.layout, cfg)?);
        }
        let Some(analyzer) = analyzer.as_ref() else { continue };
        let report = analyze_with(analyzer, &FrameWindow::from_slice(&shot.frames)?)?;
        for row in rows.iter_mut() {
            let result = report.part(row.0);
            row.3.push(result.and_then(|p| p.tilt_deg).unwrap_or(f64::NAN));
            row.4.push(result.and_then(|p| p.tilt_svd_deg).unwrap_or(f64::NAN));
        }
    }
    rows.sort_by(|a, b| a.1.total_cmp(&b.1));
    let table: Vec<TableRow> = rows
        .into_iter()
        .enumerate()
        .map(|(i, (id, distance_m, truth, tilts, svd))| {
            let (mean, sigma) = mean_sigma(&tilts);
            TableRow {
                piece: i + 1,
                part_id: id,
                distance_m,
                true_tilt_deg: truth,
                runs_deg: tilts,
                mean_deg: mean,
                error_deg: (mean - truth).abs(),
                sigma_deg: sigma,
                svd_mean_deg: mean_sigma(&svd).0,
                paper: PAPER_TABLE1[i.min(3)],
            }
        })
        .collect();
    // Confusion matrix over random sheets.
    let mut confusion = ConfusionMatrix::new();
    let mut unsafe_picks = 0;
    let (mut hedges, mut hedged_fallen, mut needless_hedges) = (0, 0, 0);
    let (mut parts_ms, mut median_ms) = (Vec::new(), Vec::new());
    let mut second_looks = 0;
    for scenario in confusion_scenarios(config.seed, config.sheets) {
        let mut shot = sim_shot(&scenario, 0, frames_per_run)?;
        let Some(last) = shot.frames.last() else { continue };
        let camera = last
            .rig
            .depth
            .ok_or_else(|| TaskError::BadFrame { index: last.index, what: "no depth camera in the rig".into() })?;
        let analyzer = SheetAnalyzer::new(&camera, last.base_from_depth_camera(), &shot.layout, cfg)?;
        let first_extra = shot.frames.len();
        let mut extra_truth = None;
        let looks = analyze_with_second_look(&analyzer, &mut shot.frames, |count| {
            let extra = sim_shot(&scenario, first_extra, count)?;
            extra_truth = Some(extra.truth);
            Ok(extra.frames)
        })?;
        if let Some(truth) = extra_truth {
            shot.truth = truth;
        }
        // The per-frame cost is the first look's; the verdicts are the last look's.
        median_ms.push(looks[0].timing_ms("median"));
        parts_ms.push(looks[0].timing_ms("roi") + looks[0].timing_ms("parts"));
        second_looks += looks.len() - 1;
        let report = &looks[looks.len() - 1];
        for result in &report.parts {
            let gt = truth_for(&shot.truth, result.id)?;
            let truth = truth_state(gt)?;
            confusion.add(truth, result.state);
            if result.pickable && !truth.pickable() {
                unsafe_picks += 1;
            }
            if result.state == PartState::FallenOrAbsent {
                if hedge_allowed(gt, truth) {
                    hedges += 1;
                    hedged_fallen += usize::from(truth == PartState::Fallen);
                } else {
                    needless_hedges += 1;
                }
            }
        }
    }
    let max_tilt_error_deg = table.iter().map(|r| r.error_deg).fold(0.0, f64::max);
    let max_sigma_deg = table.iter().map(|r| r.sigma_deg).fold(0.0, f64::max);
    Ok(SheetEvaluation {
        max_tilt_error_deg,
        max_sigma_deg,
        classification_accuracy: (confusion.accuracy() * confusion.total() as f64 + hedges as f64)
            / confusion.total().max(1) as f64,
        strict_accuracy: confusion.accuracy(),
        decision_accuracy: confusion.decision_accuracy(),
        parts: confusion.total(),
        unsafe_picks,
        hedges,
        hedged_fallen,
        needless_hedges,
        sheets: config.sheets,
        second_looks,
        table,
        confusion,
        parts_stage_ms: median_in_place(&mut parts_ms).unwrap_or(f64::NAN),
        median_stage_ms: median_in_place(&mut median_ms).unwrap_or(f64::NAN),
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
    out.push_str(&format!("{:>16}", ""));
    for l in &c.labels {
        out.push_str(&format!(" {l:>16}"));
    }
    out.push('\n');
    for (label, row) in c.labels.iter().zip(&c.counts) {
        out.push_str(&format!("{label:>16}"));
        for n in row {
            out.push_str(&format!(" {n:>16}"));
        }
        out.push('\n');
    }
    out.push_str(&format!(
        "fallen_or_absent where the depth camera could not tell: {} ({} of them fell); where it could: {}\n\
         sheets given a second look (an empty cut-out or a tilt near the 5° line): {} of {}\n",
        evaluation.hedges,
        evaluation.hedged_fallen,
        evaluation.needless_hedges,
        evaluation.second_looks,
        evaluation.sheets
    ));
    out.push_str(&format!(
        "classification accuracy {:.1} % (target 100 %; {:.1} % counting no hedge as right), pick-decision accuracy {:.1} % (target 100 %), fallen/absent reported pickable: {}\nROI + per-part stage {:.2} ms per 24-part frame, median filter {:.2} ms\n",
        100.0 * evaluation.classification_accuracy,
        100.0 * evaluation.strict_accuracy,
        100.0 * evaluation.decision_accuracy,
        evaluation.unsafe_picks,
        evaluation.parts_stage_ms,
        evaluation.median_stage_ms
    ));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use sightline_geometry::RigidTransform;

    fn part(state: &str, seen: &[(&str, f64)]) -> GtObject {
        let mut gt = GtObject::new(1, "part", RigidTransform::identity());
        gt.state = Some(state.into());
        for (name, f) in seen {
            gt.attributes.insert(name.to_string(), serde_json::json!(f));
        }
        gt
    }

    /// `fallen_or_absent` is a right answer only where the ground truth says the depth camera
    /// could not tell: a top under 10 % measurable (fallen, aligned or tilted), a landing zone
    /// under 80 % in view (picked); never without those attributes.
    #[test]
    fn a_hedge_is_allowed_only_where_the_camera_could_not_tell() {
        use PartState::*;
        for truth in [Fallen, Aligned, Tilted] {
            let name = truth.name();
            assert!(hedge_allowed(&part(name, &[("seen_top", 0.05)]), truth), "{name}");
            assert!(!hedge_allowed(&part(name, &[("seen_top", 0.1)]), truth), "{name}");
            assert!(!hedge_allowed(&part(name, &[("seen_landing_zone", 0.0)]), truth), "{name}");
        }
        assert!(hedge_allowed(&part("absent", &[("seen_landing_zone", 0.79)]), Absent));
        assert!(!hedge_allowed(&part("absent", &[("seen_landing_zone", 0.8), ("seen_top", 0.0)]), Absent));
        assert!(!hedge_allowed(&part("absent", &[]), Absent));
    }
}
