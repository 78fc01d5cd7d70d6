//! Sensor models: what a camera or depth sensor reports for a rendered scene.

pub mod color;
pub mod depth;
