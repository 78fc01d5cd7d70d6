//! Synthetic RGB-D robot cells with honest sensors and exact ground truth.
//!
//! We have no Kinect, no robot and no lab: every application is measured on these images, so the
//! sensors must not be kinder than real ones. The crate has three layers:
//!
//! 1. [`desc`] — a scene description (serde, TOML or JSON): primitives with poses, materials,
//!    textured quads for printed marks, lights (ambient, directional, point, rectangular lamp,
//!    sunlight through a window) and cameras.
//! 2. [`CompiledScene`] + [`sensor`] — a rayon-parallel ray caster (BVH over objects and over each
//!    mesh), Lambert + Blinn–Phong shading whose highlights saturate, and the sensor models:
//!    [`sensor::color`] (exposure, blur, shot/read noise, sRGB, 8 bits) and [`sensor::depth`]
//!    (`ideal`, `kinect_v1`, `kinect_v2`; each module doc states its figures and their sources).
//! 3. [`cells`] — four generators, one per seed paper (`labware`, `door`, `belt`, `sheet`), each
//!    with typed knobs settable by name, deterministic for a seed; [`render_cell`] gives one frame
//!    in memory, [`generate`] writes a BOP-style scene folder, [`SimulatedCell`] plays a cell
//!    live as a frame source. A scene that is the same for every frame (the sheet) is ray-cast
//!    once per process; its frames only draw new sensor noise.
//!
//! Frames: the world frame of every cell is the robot base frame (metres, z up unless the cell
//! says otherwise); cameras are x right, y down, z forward; pixel centres sit at integer
//! coordinates. All randomness comes from explicit seeds (ChaCha8 streams per purpose and row), so
//! the same seed gives byte-identical files on any number of threads.
#![deny(missing_docs)]
#![forbid(unsafe_code)]

mod bvh;
pub mod cells;
pub mod desc;
mod error;
mod knobs;
mod noise;
mod render;
pub mod sensor;
mod source;
mod texture;
mod trace;

pub use cells::{
    BeltConfig, CellKind, DoorConfig, GenerateSummary, LabwareConfig, SheetConfig, generate, render_cell, scene_frames,
};
pub use desc::{CameraDesc, Light, Material, MeshSource, ObjectDesc, SceneDesc, Shape, TextureDesc};
pub use error::SimError;
pub use render::CompiledScene;
pub use sensor::color::{ColorSensor, render_color};
pub use sensor::depth::{DepthModel, DepthOutput, KinectV1Params, KinectV2Params, render_depth};
pub use source::SimulatedCell;
