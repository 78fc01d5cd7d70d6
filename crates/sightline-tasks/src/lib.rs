//! The applications of sightline. Each is a pipeline of stages from a [`Frame`] to a
//! [`Report`]: labware and holder marks (seed 000), laser-cut parts on a sheet (seed 003);
//! door parts (seed 001) and belt objects (seed 002) follow the same shape.
//!
//! Transports (TCP, serial, Zenoh, web) talk to any application through [`Locator`]; no stage
//! here knows about sockets.
#![deny(missing_docs)]

pub mod annotate;
mod error;
pub mod labware;
pub mod report;
pub mod sheet;

pub use error::TaskError;
pub use report::{Report, TargetQuery, TargetReport};
pub use sightline_scene::Frame;

/// An application that answers "where is target N, and can I grasp it?" for one frame.
pub trait Locator: Send + Sync {
    /// Short name of the application (`labware`, `sheet`…).
    fn name(&self) -> &str;
    /// Locates the queried targets in `frame`. A target that is not found is a
    /// [`TargetReport`] with its reason, not an error; errors are for unusable input (an
    /// unknown target kind or id, a frame the application cannot read).
    fn locate(&self, frame: &Frame, query: &TargetQuery) -> Result<Report, TaskError>;
}
