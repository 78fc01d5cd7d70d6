//! Frames made in memory for the tests of the frame sources and of the service (which includes
//! this file by path).
#![allow(dead_code)]

use sightline_geometry::{DepthImage, PinholeCamera, RigidTransform};
use sightline_scene::{CameraRig, Frame};

/// Width of [`tiny_frame`], pixels.
pub const WIDTH: u32 = 16;
/// Height of [`tiny_frame`], pixels.
pub const HEIGHT: u32 = 12;

/// A 16 × 12 frame whose colour encodes its index; depth 0.5 m everywhere when `with_depth`.
pub fn tiny_frame(index: usize, with_depth: bool) -> Frame {
    let color =
        image::RgbImage::from_fn(WIDTH, HEIGHT, |x, y| image::Rgb([(x * 15) as u8, (y * 20) as u8, index as u8]));
    let camera = PinholeCamera::new(WIDTH, HEIGHT, 20.0, 20.0, 7.5, 5.5);
    let depth =
        with_depth.then(|| DepthImage::new(WIDTH, HEIGHT, vec![0.5; (WIDTH * HEIGHT) as usize]).expect("size matches"));
    Frame {
        index,
        timestamp_s: index as f64 * 0.01,
        color,
        depth,
        rig: CameraRig::registered(camera),
        base_from_camera: RigidTransform::identity(),
    }
}
