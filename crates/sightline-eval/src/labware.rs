//! The paper's experiment on simulated cells (seed 000 §4.1, Tables 2–6, Fig. 11 and 14): marks
//! at P1–P8, `trials_per_position` frames per condition, each frame a fresh random draw of the
//! simulator (robot–bench distance ±3 cm, placement and yaw jitter, sensor noise, a random mark
//! at each position), under the lighting and preprocessing conditions of the paper:
//!
//! | condition | lighting | chain | paper |
//! | --- | --- | --- | --- |
//! | `N`, `N_L` | room / + glossy ceiling lamp | none | Table 3 |
//! | `Br_Co`, `Br_Co_L` | as above | brightness + contrast | Table 3 |
//! | `GS_HE`, `GS_HE_L` | as above | grayscale + equalization | Table 3 |
//! | `GS_CLAHE`, `GS_CLAHE_L` | as above | grayscale + CLAHE (4 × 1 tiles per strip, clip 2) | (ours) |
//! | `N_F`, `N_L_F` | as above, with "filters" (exposure × 0.6: the intensity filter; the sim has no polarizer) | none | Table 4 |
//! | `red_F` | red-white marks, lamp, filters | brightness + equalize + HSV red → binary | Table 5 |
//! | `decoys` | room, 3 look-alike decoy marks per frame | none | (false positives) |
//! | `no_lid` | bare 6-tube racks, reference taught from P4 | none | Table 2 |
//!
//! A trial (one position of one frame) succeeds when a detection of the right kind and id lies
//! within [`LabwareEvalConfig::tolerance_mm`] of the ground-truth mark centre (3D; in the image,
//! 25 px, for a 2D-only answer). Every other detection is a false positive. Each frame is also a
//! trial of the eight holder marks. Time is the wall time of `locate` (query `all`) on one
//! thread.

use image::{Rgb, RgbImage};
use serde::{Deserialize, Serialize};
use sightline_contract::{Locator, Report, TargetQuery, TaskError};
use sightline_geometry::{Point3, median_in_place};
use sightline_scene::GtObject;
use sightline_sim::{CellKind, render_cell};
use sightline_tasks::annotate::{self as draw, BLACK, BLUE, WHITE};
use sightline_tasks::labware::{
    Catalog, LabwareConfig, LabwareLocator, MarkClass, RectifyConfig, TopViewStrip, default_catalog, paper_chain,
    top_view_image,
};
use std::fmt::Write as _;
use std::time::Instant;

/// What to run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LabwareEvalConfig {
    /// Frames per condition (= trials per position).
    pub trials_per_position: usize,
    /// Seed of the simulator.
    pub seed: u64,
    /// Conditions to run, by name (see the module doc); empty = all.
    pub conditions: Vec<String>,
    /// Success radius around the ground-truth centre, millimetres.
    pub tolerance_mm: f64,
    /// Base configuration (each condition replaces its preprocessing chain).
    pub config: LabwareConfig,
}

impl Default for LabwareEvalConfig {
    fn default() -> Self {
        Self {
            trials_per_position: 20,
            seed: 2017,
            conditions: Vec::new(),
            tolerance_mm: 20.0,
            config: LabwareConfig::default(),
        }
    }
}

/// The paper's figures for a row (success per position, overall, false positives, time).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PaperRow {
    /// Which table.
    pub table: String,
    /// Success rate per position P1–P8 (the paper groups some positions; a group's value is
    /// repeated), 0–1.
    pub success_per_position: [f64; 8],
    /// Overall success rate, 0–1.
    pub success_rate: f64,
    /// False-positive rate, 0–1, where given.
    pub false_positive_rate: Option<f64>,
    /// Time per frame, ms, where given.
    pub time_ms: Option<f64>,
}

/// Results of one condition for one kind of target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConditionResult {
    /// Condition name.
    pub condition: String,
    /// `labware`, `holder` or `rack`.
    pub target: String,
    /// Trials per position.
    pub trials_per_position: [usize; 8],
    /// Successes per position.
    pub found_per_position: [usize; 8],
    /// Success rate per position, 0–1.
    pub success_per_position: [f64; 8],
    /// Trials (all positions).
    pub trials: usize,
    /// Overall success rate, 0–1.
    pub success_rate: f64,
    /// Detections that match no ground truth (wrong id or wrong place).
    pub false_positives: usize,
    /// `false_positives / trials`.
    pub false_positive_rate: f64,
    /// Median time of `locate` per frame, ms (one thread).
    pub median_ms: f64,
    /// RMS 3D error of the mark centre (this pipeline), mm, over successes with a pose.
    pub position_rmse_mm: f64,
    /// RMS 3D error of the paper's estimate (corner centroid), mm.
    pub centroid_rmse_mm: f64,
    /// RMS 3D error of the paper's single depth lookup (window median at the centre), mm.
    pub median_lookup_rmse_mm: f64,
    /// Successes with a pose.
    pub localized: usize,
    /// The paper's row, where there is one.
    pub paper: Option<PaperRow>,
}

/// The summary asked for on the command line (`--json`): over every mark condition (lid and
/// holder marks; the lidless racks are reported apart).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalSummary {
    /// Trials.
    pub trials: usize,
    /// Success rate, 0–1.
    pub success_rate: f64,
    /// False positives.
    pub false_positives: usize,
    /// Median time per frame, ms.
    pub median_ms: f64,
    /// RMS centre error, mm.
    pub position_rmse_mm: f64,
}

/// The whole evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LabwareEvaluation {
    /// Summary over the mark conditions.
    pub summary: EvalSummary,
    /// Per condition and target.
    pub results: Vec<ConditionResult>,
    /// Frames per condition.
    pub trials_per_position: usize,
    /// Seed.
    pub seed: u64,
}

/// One condition of the experiment.
#[derive(Debug, Clone)]
struct Condition {
    name: &'static str,
    lighting: &'static str,
    chain: &'static str,
    mark_style: &'static str,
    exposure_factor: f64,
    decoys: u32,
    lids: bool,
}

impl Condition {
    /// Dark lid marks at the default exposure, no decoys, under `lighting` through `chain`.
    const fn lids(name: &'static str, lighting: &'static str, chain: &'static str) -> Self {
        Self { name, lighting, chain, mark_style: "dark", exposure_factor: 1.0, decoys: 0, lids: true }
    }

    /// With the "filters": exposure × 0.6 (the intensity filter; the sim has no polarizer).
    const fn filtered(self) -> Self {
        Self { exposure_factor: 0.6, ..self }
    }
}

const CONDITIONS: [Condition; 13] = [
    Condition::lids("N", "N", "N"),
    Condition::lids("N_L", "N_L", "N"),
    Condition::lids("Br_Co", "N", "Br_Co"),
    Condition::lids("Br_Co_L", "N_L", "Br_Co"),
    Condition::lids("GS_HE", "N", "GS_HE"),
    Condition::lids("GS_HE_L", "N_L", "GS_HE"),
    Condition::lids("GS_CLAHE", "N", "GS_CLAHE"),
    Condition::lids("GS_CLAHE_L", "N_L", "GS_CLAHE"),
    Condition::lids("N_F", "N", "N").filtered(),
    Condition::lids("N_L_F", "N_L", "N").filtered(),
    Condition { mark_style: "red_white", ..Condition::lids("red_F", "N_L", "red").filtered() },
    Condition { decoys: 3, ..Condition::lids("decoys", "N", "N") },
    Condition { lids: false, ..Condition::lids("no_lid", "N", "N") },
];

/// Names of the conditions, in the order they run.
pub fn condition_names() -> Vec<&'static str> {
    CONDITIONS.iter().map(|c| c.name).collect()
}

fn expand(groups: &[(usize, f64)]) -> [f64; 8] {
    let mut out = [0.0; 8];
    let mut p = 0;
    for &(n, v) in groups {
        for slot in out.iter_mut().skip(p).take(n) {
            *slot = v;
        }
        p += n;
    }
    out
}

/// The paper's figures for a condition's lid (or rack) row.
fn paper_row(condition: &str) -> Option<PaperRow> {
    let t3 = |g: &[(usize, f64)], overall: f64| PaperRow {
        table: "Table 3".into(),
        success_per_position: expand(g),
        success_rate: overall,
        false_positive_rate: Some(0.0),
        time_ms: Some(1300.0),
    };
    Some(match condition {
        "N" => t3(&[(6, 1.0), (2, 0.90)], 0.97),
        "N_L" => t3(&[(6, 1.0), (2, 0.80)], 0.97),
        "Br_Co" => t3(&[(6, 1.0), (2, 0.95)], 0.98),
        "Br_Co_L" => t3(&[(6, 1.0), (2, 0.90)], 0.97),
        "GS_HE" => t3(&[(2, 0.50), (4, 1.0), (2, 0.32)], 0.70),
        "GS_HE_L" => t3(&[(2, 0.67), (2, 1.0), (2, 0.80), (2, 0.42)], 0.72),
        "N_F" => PaperRow {
            table: "Table 4".into(),
            success_per_position: expand(&[(1, 0.95), (7, 1.0)]),
            success_rate: 0.99,
            false_positive_rate: Some(0.0),
            time_ms: Some(1100.0),
        },
        "N_L_F" => PaperRow {
            table: "Table 4".into(),
            success_per_position: [1.0; 8],
            success_rate: 1.0,
            false_positive_rate: Some(0.0),
            time_ms: Some(1100.0),
        },
        "red_F" => PaperRow {
            table: "Table 5".into(),
            success_per_position: expand(&[(1, 0.90), (5, 1.0), (1, 0.90), (1, 0.85)]),
            success_rate: 0.96,
            false_positive_rate: Some(0.0),
            time_ms: Some(500.0),
        },
        "no_lid" => PaperRow {
            table: "Table 2".into(),
            success_per_position: expand(&[(2, 0.0), (1, 0.65), (1, 1.0), (4, 0.0)]),
            success_rate: 0.20,
            false_positive_rate: Some(0.14),
            time_ms: Some(1400.0),
        },
        _ => return None,
    })
}

/// Running tallies of one condition and target.
#[derive(Debug, Default, Clone)]
struct Tally {
    trials: [usize; 8],
    found: [usize; 8],
    false_positives: usize,
    sq: f64,
    sq_centroid: f64,
    sq_median: f64,
    localized: usize,
    median_count: usize,
}

fn gt_point(g: &GtObject, name: &str) -> Option<Point3> {
    g.points_of_interest.get(name).map(|p| Point3::new(p[0], p[1], p[2]))
}

fn position_index(g: &GtObject) -> Option<usize> {
    let p = g.attributes.get("position")?.as_str()?;
    let n: usize = p.trim_start_matches('P').parse().ok()?;
    (1..=8).contains(&n).then_some(n - 1)
}

fn detail_point(details: &std::collections::BTreeMap<String, f64>, prefix: &str) -> Option<Point3> {
    Some(Point3::new(
        *details.get(&format!("{prefix}_x_m"))?,
        *details.get(&format!("{prefix}_y_m"))?,
        *details.get(&format!("{prefix}_z_m"))?,
    ))
}

/// Scores one report against the ground truth for one target kind.
fn score(
    report: &Report,
    gt: &[GtObject],
    kind: &str,
    gt_class: &str,
    point: &str,
    tolerance_m: f64,
    tally: &mut Tally,
) {
    let mut used = vec![false; report.targets.len()];
    for g in gt.iter().filter(|g| g.class == gt_class) {
        let Some(pos) = position_index(g) else { continue };
        let visible = g.attributes.get("visible").and_then(|v| v.as_bool()).unwrap_or(true);
        if !visible {
            continue;
        }
        tally.trials[pos] += 1;
        let Some(truth) = gt_point(g, point) else { continue };
        let truth_px = g.pixels_of_interest.get(point).copied();
        let mut best: Option<(usize, f64)> = None;
        for (i, t) in report.targets.iter().enumerate() {
            if used[i] || t.kind != kind || (kind != "rack" && t.id != g.obj_id) || t.centre_px.is_none() {
                continue;
            }
            let err = match (&t.pose, truth_px, t.centre_px) {
                (Some(pose), _, _) => (Point3::from(pose.translation()) - truth).norm(),
                (None, Some(tp), Some(c)) => {
                    // 2D answer: accept within 25 px, scaled into the tolerance.
                    let d = ((c[0] - tp[0]).powi(2) + (c[1] - tp[1]).powi(2)).sqrt();
                    if d <= 25.0 { 0.0 } else { f64::INFINITY }
                }
                _ => f64::INFINITY,
            };
            if err <= tolerance_m && best.is_none_or(|(_, e)| err < e) {
                best = Some((i, err));
            }
        }
        if let Some((i, err)) = best {
            used[i] = true;
            tally.found[pos] += 1;
            let t = &report.targets[i];
            if t.pose.is_some() {
                tally.localized += 1;
                tally.sq += err * err;
                if let Some(c) = detail_point(&t.details, "centroid") {
                    tally.sq_centroid += (c - truth).norm_squared();
                }
                if let Some(m) = detail_point(&t.details, "median") {
                    tally.sq_median += (m - truth).norm_squared();
                    tally.median_count += 1;
                }
            }
        }
    }
    for (i, t) in report.targets.iter().enumerate() {
        let detected = t.centre_px.is_some();
        if detected && !used[i] && t.kind == kind {
            tally.false_positives += 1;
        }
    }
}

fn finish(condition: &str, target: &str, tally: &Tally, times: &mut [f64], with_paper: bool) -> ConditionResult {
    let trials: usize = tally.trials.iter().sum();
    let found: usize = tally.found.iter().sum();
    let rate = |f: usize, t: usize| if t == 0 { 0.0 } else { f as f64 / t as f64 };
    let rms = |sq: f64, n: usize| if n == 0 { f64::NAN } else { (sq / n as f64).sqrt() * 1000.0 };
    ConditionResult {
        condition: condition.to_string(),
        target: target.to_string(),
        trials_per_position: tally.trials,
        found_per_position: tally.found,
        success_per_position: std::array::from_fn(|p| rate(tally.found[p], tally.trials[p])),
        trials,
        success_rate: rate(found, trials),
        false_positives: tally.false_positives,
        false_positive_rate: rate(tally.false_positives, trials),
        median_ms: median_in_place(times).unwrap_or(f64::NAN),
        position_rmse_mm: rms(tally.sq, tally.localized),
        centroid_rmse_mm: rms(tally.sq_centroid, tally.localized),
        median_lookup_rmse_mm: rms(tally.sq_median, tally.median_count),
        localized: tally.localized,
        paper: if with_paper { paper_row(condition) } else { None },
    }
}

fn sim_err(e: sightline_sim::SimError) -> TaskError {
    TaskError::BadInput { source_name: "simulator".into(), message: e.to_string() }
}

/// Teaches the bare tube rack from a frame with one rack at P4: the top view of the rack's
/// footprint (127.8 × 85.5 mm) at the height of its top.
fn rack_catalog(config: &LabwareConfig, seed: u64) -> Result<Catalog, TaskError> {
    let overrides = vec![
        ("lids".to_string(), "false".to_string()),
        ("positions".to_string(), "4".to_string()),
        ("distance_error_m".to_string(), "0".to_string()),
        ("yaw_jitter_deg".to_string(), "0".to_string()),
        ("placement_jitter_m".to_string(), "0".to_string()),
    ];
    let (frame, gt) = render_cell(CellKind::Labware, seed ^ 0xACC, 0, &overrides).map_err(sim_err)?;
    let rack = gt.iter().find(|g| g.class == "rack").ok_or_else(|| TaskError::BadInput {
        source_name: "simulator".into(),
        message: "no rack in the teach frame".into(),
    })?;
    let top = gt_point(rack, "rack_centre").unwrap_or(Point3::new(0.75, 0.075, 0.85));
    // A top view of exactly the rack's footprint at the height of its top is the reference.
    let (half_x, half_y) = (0.0855 / 2.0, 0.1278 / 2.0);
    let view_config = RectifyConfig {
        strips: vec![TopViewStrip { plane_z_m: top.z, x_range_m: [top.x - half_x, top.x + half_x] }],
        y_range_m: [top.y - half_y, top.y + half_y],
        px_per_mm: config.teach.px_per_mm,
    };
    let crop = top_view_image(view_config, &frame.rig.color, &frame.base_from_camera, &frame.color);
    let mut catalog = Catalog::new();
    catalog.teach(MarkClass::Labware, 1, &crop, [127.8, 85.5], &config.preprocess, &config.teach)?;
    Ok(catalog)
}

/// Runs the evaluation; `progress(done, total, condition)` after each frame.
pub fn evaluate_with_progress(
    eval: &LabwareEvalConfig,
    progress: &dyn Fn(usize, usize, &str),
) -> Result<LabwareEvaluation, TaskError> {
    let selected: Vec<&Condition> = CONDITIONS
        .iter()
        .filter(|c| eval.conditions.is_empty() || eval.conditions.iter().any(|n| n == c.name))
        .collect();
    if let Some(unknown) = eval.conditions.iter().find(|n| !CONDITIONS.iter().any(|c| c.name == n.as_str())) {
        return Err(TaskError::BadInput {
            source_name: "labware eval".into(),
            message: format!("unknown condition {unknown:?} (known: {})", condition_names().join(", ")),
        });
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| TaskError::BadInput { source_name: "thread pool".into(), message: e.to_string() })?;
    let total = selected.len() * eval.trials_per_position;
    let mut done = 0;
    let mut results = Vec::new();
    let base_exposure = sightline_sim::LabwareConfig::default().exposure;
    for condition in selected {
        let mut config = eval.config.clone();
        config.preprocess = paper_chain(condition.chain).unwrap_or_default();
        let catalog = if condition.lids {
            default_catalog(&config, condition.mark_style == "red_white")?
        } else {
            config.max_instances = 8;
            rack_catalog(&config, eval.seed)?
        };
        let locator = LabwareLocator::new(catalog, config)?;
        let mut overrides = vec![
            ("lighting".to_string(), condition.lighting.to_string()),
            ("mark_style".to_string(), condition.mark_style.to_string()),
            ("exposure".to_string(), format!("{}", base_exposure * condition.exposure_factor)),
            ("decoys".to_string(), condition.decoys.to_string()),
        ];
        if !condition.lids {
            overrides.push(("lids".to_string(), "false".to_string()));
        }
        let (mut lid, mut holder) = (Tally::default(), Tally::default());
        let mut times = Vec::with_capacity(eval.trials_per_position);
        let tolerance_m = eval.tolerance_mm / 1000.0;
        for trial in 0..eval.trials_per_position {
            let (frame, gt) = render_cell(CellKind::Labware, eval.seed, trial, &overrides).map_err(sim_err)?;
            let (report, ms) = pool.install(|| {
                let t = Instant::now();
                let r = locator.locate_frame(&frame, &TargetQuery::All);
                (r, t.elapsed().as_secs_f64() * 1000.0)
            });
            let report = report?;
            times.push(ms);
            if condition.lids {
                score(&report, &gt, "labware", "labware_mark", "mark_centre", tolerance_m, &mut lid);
            } else {
                let mut renamed = report.clone();
                for t in &mut renamed.targets {
                    t.kind = "rack".into();
                }
                score(&renamed, &gt, "rack", "rack", "rack_centre", tolerance_m, &mut lid);
            }
            score(&report, &gt, "holder", "holder_mark", "mark_centre", tolerance_m, &mut holder);
            done += 1;
            progress(done, total, condition.name);
        }
        let lid_target = if condition.lids { "labware" } else { "rack" };
        results.push(finish(condition.name, lid_target, &lid, &mut times.clone(), true));
        if !locator.catalog().ids(MarkClass::Holder).is_empty() {
            results.push(finish(condition.name, "holder", &holder, &mut times, false));
        }
    }
    let marks: Vec<&ConditionResult> = results.iter().filter(|r| r.target != "rack").collect();
    let trials: usize = marks.iter().map(|r| r.trials).sum();
    let found: usize = marks.iter().map(|r| r.found_per_position.iter().sum::<usize>()).sum();
    let localized: usize = marks.iter().map(|r| r.localized).sum();
    let sq: f64 = marks
        .iter()
        .filter(|r| r.localized > 0)
        .map(|r| (r.position_rmse_mm / 1000.0).powi(2) * r.localized as f64)
        .sum();
    let mut medians: Vec<f64> = results.iter().filter(|r| r.target != "holder").map(|r| r.median_ms).collect();
    let summary = EvalSummary {
        trials,
        success_rate: if trials == 0 { 0.0 } else { found as f64 / trials as f64 },
        false_positives: marks.iter().map(|r| r.false_positives).sum(),
        median_ms: median_in_place(&mut medians).unwrap_or(f64::NAN),
        position_rmse_mm: if localized == 0 { f64::NAN } else { (sq / localized as f64).sqrt() * 1000.0 },
    };
    Ok(LabwareEvaluation { summary, results, trials_per_position: eval.trials_per_position, seed: eval.seed })
}

/// Runs the evaluation without progress output.
pub fn evaluate(eval: &LabwareEvalConfig) -> Result<LabwareEvaluation, TaskError> {
    evaluate_with_progress(eval, &|_, _, _| {})
}

fn pct(v: f64) -> String {
    if v.is_nan() { "  -".to_string() } else { format!("{:3.0}", 100.0 * v) }
}

/// The tables side by side with the paper's figures: per position `ours/paper` success in %,
/// then overall, false positives, median ms and centre error.
pub fn format_evaluation(e: &LabwareEvaluation) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "labware evaluation: {} frames per condition (trials per position), seed {}; cells are ours/paper, %",
        e.trials_per_position, e.seed
    );
    let header = |s: &mut String, title: &str| {
        let _ = writeln!(s, "\n{title}");
        let _ = write!(s, "{:<9}", "test");
        for p in 1..=8 {
            let _ = write!(s, " {:>7}", format!("P{p}"));
        }
        let _ = writeln!(
            s,
            " {:>9} {:>9} {:>14} {:>9} {:>9} {:>9}",
            "O.S.R.T", "FP", "ms (paper)", "rmse mm", "centroid", "lookup"
        );
    };
    let row = |s: &mut String, r: &ConditionResult| {
        let _ = write!(s, "{:<9}", r.condition);
        for p in 0..8 {
            let paper = r.paper.as_ref().map(|x| pct(x.success_per_position[p])).unwrap_or_else(|| "  -".into());
            let _ = write!(s, " {:>7}", format!("{}/{}", pct(r.success_per_position[p]).trim(), paper.trim()));
        }
        let paper_overall = r.paper.as_ref().map(|x| pct(x.success_rate)).unwrap_or_else(|| "  -".into());
        let paper_fp = r.paper.as_ref().and_then(|x| x.false_positive_rate).map(pct).unwrap_or_else(|| "  -".into());
        let paper_ms =
            r.paper.as_ref().and_then(|x| x.time_ms).map(|v| format!("{v:.0}")).unwrap_or_else(|| "-".into());
        let _ = writeln!(
            s,
            " {:>9} {:>9} {:>14} {:>9.2} {:>9.2} {:>9.2}",
            format!("{}/{}", pct(r.success_rate).trim(), paper_overall.trim()),
            format!("{}/{}", r.false_positives, paper_fp.trim()),
            format!("{:.1} ({paper_ms})", r.median_ms),
            r.position_rmse_mm,
            r.centroid_rmse_mm,
            r.median_lookup_rmse_mm
        );
    };
    let groups: [(&str, &[&str], &str); 5] = [
        ("Table 2 - 6-tube rack without lid (Fig. 11); FP column: ours count / paper %", &["no_lid"], "rack"),
        (
            "Table 3 - lid mark 8 and others (Fig. 14); GS_CLAHE rows are ours",
            &["N", "N_L", "Br_Co", "Br_Co_L", "GS_HE", "GS_HE_L", "GS_CLAHE", "GS_CLAHE_L"],
            "labware",
        ),
        ("Table 4 - lid marks with filters", &["N_F", "N_L_F"], "labware"),
        ("Table 5 - red-white marks, HSV red filter", &["red_F"], "labware"),
        ("False positives - look-alike decoys (not in the paper)", &["decoys"], "labware"),
    ];
    for (title, names, target) in groups {
        let rows: Vec<&ConditionResult> =
            e.results.iter().filter(|r| r.target == target && names.contains(&r.condition.as_str())).collect();
        if rows.is_empty() {
            continue;
        }
        header(&mut s, title);
        for r in rows {
            row(&mut s, r);
        }
    }
    let holders: Vec<&ConditionResult> = e.results.iter().filter(|r| r.target == "holder").collect();
    if !holders.is_empty() {
        header(&mut s, "Holder placing marks (Fig. 18), every condition; no paper figures");
        for r in holders {
            row(&mut s, r);
        }
    }
    let m = &e.summary;
    let _ = writeln!(
        s,
        "\nTable 6 - summary over all mark trials: {} trials, success {:.1} %, {} false positives, median {:.1} ms/frame, centre RMSE {:.2} mm",
        m.trials,
        100.0 * m.success_rate,
        m.false_positives,
        m.median_ms,
        m.position_rmse_mm
    );
    let _ = writeln!(
        s,
        "paper (Table 6): lid mark ~97 % / 0 % FP / 1300 ms; with filters 100 % / 0 % / 1100 ms; red mark ~96 % / 0 % / 500 ms; no lid ~22 % / 14 % / 1400 ms"
    );
    s
}

/// A bar chart like Fig. 14: per condition a group of eight bars (P1–P8, success rate of the lid
/// marks or racks), the paper's value as a black tick on each bar.
pub fn render_bar_chart(e: &LabwareEvaluation) -> RgbImage {
    let rows: Vec<&ConditionResult> = e.results.iter().filter(|r| r.target != "holder").collect();
    let (bar_w, gap, margin_l, margin_b, top, plot_h) = (9i64, 18i64, 60i64, 60i64, 40i64, 300i64);
    let group_w = 8 * bar_w + gap;
    let width = (margin_l + group_w * rows.len().max(1) as i64 + 20) as u32;
    let height = (top + plot_h + margin_b) as u32;
    let mut img = RgbImage::from_pixel(width, height, WHITE);
    let grey = Rgb([200, 200, 200]);
    draw::draw_text(&mut img, margin_l, 10, "success rate per position P1-P8 (bars: ours, ticks: paper)", 2, BLACK);
    for k in 0..=4 {
        let y = top + plot_h - plot_h * k / 4;
        draw::draw_line(&mut img, [margin_l as f64, y as f64], [(width - 10) as f64, y as f64], grey);
        draw::draw_text(&mut img, 10, y - 7, &format!("{}%", 25 * k), 1, BLACK);
    }
    let palette = [
        Rgb([31, 119, 180]),
        Rgb([255, 127, 14]),
        Rgb([44, 160, 44]),
        Rgb([214, 39, 40]),
        Rgb([148, 103, 189]),
        Rgb([140, 86, 75]),
        Rgb([227, 119, 194]),
        Rgb([127, 127, 127]),
    ];
    for (g, r) in rows.iter().enumerate() {
        let x0 = margin_l + gap / 2 + g as i64 * group_w;
        for (p, colour) in palette.iter().enumerate() {
            let v = r.success_per_position[p].clamp(0.0, 1.0);
            let h = (v * plot_h as f64).round() as i64;
            let x = x0 + p as i64 * bar_w;
            draw::fill_rect(&mut img, x, top + plot_h - h, (bar_w - 1) as u32, h.max(0) as u32, *colour);
            if let Some(paper) = &r.paper {
                let y = top + plot_h - (paper.success_per_position[p].clamp(0.0, 1.0) * plot_h as f64).round() as i64;
                draw::fill_rect(&mut img, x - 1, y - 1, (bar_w + 1) as u32, 3, BLACK);
            }
        }
        draw::draw_text(&mut img, x0, top + plot_h + 8, &r.condition, 1, BLACK);
        draw::draw_text(&mut img, x0, top + plot_h + 20, &format!("{:.0}%", 100.0 * r.success_rate), 1, BLUE);
    }
    for (p, colour) in palette.iter().enumerate() {
        let x = margin_l + p as i64 * 50;
        draw::fill_rect(&mut img, x, height as i64 - 18, 10, 10, *colour);
        draw::draw_text(&mut img, x + 13, height as i64 - 17, &format!("P{}", p + 1), 1, BLACK);
    }
    img
}
