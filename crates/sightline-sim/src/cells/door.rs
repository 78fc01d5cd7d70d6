//! Placeholder.
use super::CellScene;
use crate::SimError;
use serde::{Deserialize, Serialize};

/// Knobs of the door cell.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DoorConfig {
    /// Placeholder.
    pub placeholder: bool,
}

impl DoorConfig {
    /// The defaults with overrides applied.
    pub fn from_overrides(overrides: &[(String, String)]) -> Result<Self, SimError> {
        crate::knobs::apply("door", &Self::default(), overrides)
    }

    pub(crate) fn scene(&self, _seed: u64, _frame_index: usize) -> Result<CellScene, SimError> {
        Err(SimError::InvalidScene("not yet".into()))
    }
}
