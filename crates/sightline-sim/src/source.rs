//! A simulated cell live: frames 0, 1, 2… of one cell and seed rendered one per period, as a
//! [`FrameSource`] for the service (`sightline serve --sim CELL`).

use crate::{BeltConfig, CellKind, DoorConfig, LabwareConfig, SheetConfig, render_cell};
use sightline_scene::{FrameSource, SourceError, SourcePoll};
use std::time::Duration;

/// Frames of a simulated cell, one per poll.
#[derive(Debug, Clone)]
pub struct SimulatedCell {
    cell: CellKind,
    seed: u64,
    overrides: Vec<(String, String)>,
    period: Duration,
    next: usize,
}

impl SimulatedCell {
    /// Frames of `cell` at `seed` with the knob `overrides`, one every `period`. The knobs are
    /// checked here, so a bad one is an error now rather than at every poll.
    pub fn new(
        cell: CellKind,
        seed: u64,
        overrides: Vec<(String, String)>,
        period: Duration,
    ) -> Result<Self, crate::SimError> {
        match cell {
            CellKind::Labware => LabwareConfig::from_overrides(&overrides).map(drop),
            CellKind::Door => DoorConfig::from_overrides(&overrides).map(drop),
            CellKind::Belt => BeltConfig::from_overrides(&overrides).map(drop),
            CellKind::Sheet => SheetConfig::from_overrides(&overrides).map(drop),
        }?;
        Ok(Self { cell, seed, overrides, period, next: 0 })
    }
}

impl FrameSource for SimulatedCell {
    fn describe(&self) -> String {
        format!("simulated {} cell (seed {}, every {} ms)", self.cell, self.seed, self.period.as_millis())
    }

    fn period(&self) -> Duration {
        self.period
    }

    fn poll_frame(&mut self) -> Result<SourcePoll, SourceError> {
        let index = self.next;
        self.next += 1;
        render_cell(self.cell, self.seed, index, &self.overrides)
            .map(|(frame, _)| SourcePoll::Frame(Box::new(frame)))
            .map_err(|e| SourceError { source_name: self.describe(), message: e.to_string() })
    }
}
