//! Scenes on disk and the in-memory [`Frame`] every application consumes.
//!
//! The on-disk layout is BOP-style (`scene_camera.json`, `rgb/NNNNNN.png`, `depth/NNNNNN.png`,
//! `scene_gt.json`) with sightline's extensions for an unregistered depth camera and the
//! camera's pose in the robot base frame; `docs/FORMAT.md` is the reference. A cell file (TOML)
//! names the cameras, their calibration and the robot frames. TUM RGB-D folders are read too
//! ([`Recording`] opens either), and [`source`] plays frames to a live application.
#![deny(missing_docs)]
#![forbid(unsafe_code)]

mod cell;
mod error;
mod frame;
mod gt;
mod recording;
pub mod scene;
pub mod source;
mod tum;

pub use cell::Cell;
pub use error::SceneError;
pub use frame::{CameraRig, Frame};
pub use gt::GtObject;
pub use recording::{Recording, tum_intrinsics};
pub use scene::{FrameCamera, Scene, SceneWriter, read_depth_pgm_le, read_depth_png, read_rgb};
pub use source::{DirectoryWatch, FnSource, FrameSource, SceneReplay, SourceError, SourcePoll, StillFrame};
pub use tum::TumSequence;
