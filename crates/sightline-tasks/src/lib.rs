//! The applications of sightline, each a pipeline of stages from a window of frames to a
//! [`Report`] behind the [`Locator`] contract: labware and holder marks (seed 000), laser-cut
//! parts on a sheet (seed 003); door parts (seed 001) and belt objects (seed 002) follow the
//! same shape. No stage here knows about sockets or the simulator.
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod annotate;
pub mod labware;
pub mod sheet;

pub use sightline_contract::{
    CellState, Frame, FrameWindow, Locator, Report, Roles, TargetQuery, TargetReport, TaskError, WindowSpec,
};
