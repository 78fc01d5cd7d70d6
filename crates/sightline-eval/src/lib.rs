//! The papers' experiments, run on sightline-sim's cells and scored against their exact ground
//! truth: scenarios (what to render, with which knobs and seeds), the simulator shots, scoring,
//! and the papers' tables printed beside ours.
//!
//! - [`labware`]: seed 000's Tables 2–6 and Fig. 14 over the lighting and preprocessing
//!   conditions;
//! - [`sheet`]: seed 003's Table 1 and the classification confusion matrix over random sheets.
//!
//! Nothing a robot cell runs depends on this crate: the applications in sightline-tasks do not
//! know the simulator, and this crate is the only one that drives both.
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod labware;
pub mod sheet;
