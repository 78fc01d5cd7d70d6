//! The sheet evaluation's frames from sightline-sim's `sheet` cell: the generator that
//! `sightline eval sheet` and the tests hand to [`super::evaluate_sheet`].

use super::{Layout, SheetScenario, SheetShot};
use crate::TaskError;
use sightline_sim::{CellKind, SimError, render_cell};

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

/// [`sim_shot_with`] without extra overrides: implements `SheetScenes` as a function.
pub fn sim_shot(scenario: &SheetScenario, first: usize, count: usize) -> Result<SheetShot, TaskError> {
    sim_shot_with(scenario, first, count, &[])
}
