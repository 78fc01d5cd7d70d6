//! Scenes on disk and the in-memory [`Frame`] every application consumes.
//!
//! The on-disk layout is BOP-style (`scene_camera.json`, `rgb/NNNNNN.png`, `depth/NNNNNN.png`,
//! `scene_gt.json`) with sightline's extensions for an unregistered depth camera and the
//! camera's pose in the robot base frame; `docs/FORMAT.md` is the reference. A cell file (TOML)
//! names the cameras, their calibration and the robot frames. TUM RGB-D folders are read too.
#![deny(missing_docs)]

mod cell;
mod error;
mod frame;
mod gt;
pub mod scene;
mod tum;

pub use cell::Cell;
pub use error::SceneError;
pub use frame::{CameraRig, Frame};
pub use gt::GtObject;
pub use scene::{FrameCamera, Scene, SceneWriter, read_depth_pgm_le, read_depth_png, read_rgb};
pub use tum::TumSequence;
