//! Synthetic textured scenes for tests and benchmarks: random filled rectangles and discs on a
//! smooth ramp, lightly blurred — feature-rich, deterministic for a seed, no data files needed.
//!
//! Not part of the library: imageproc is a dev-dependency. The unit tests compile this file as
//! `#[cfg(test)] mod synthetic` (lib.rs) and the bench as `#[path = "../src/synthetic.rs"] mod
//! synthetic`, so it must use nothing from the crate itself.

use image::{GrayImage, Luma};
use imageproc::drawing::{draw_filled_circle_mut, draw_filled_rect_mut};
use imageproc::rect::Rect;

/// A cluttered `width` × `height` grey scene; the same seed gives the same pixels.
pub fn textured_scene(width: u32, height: u32, seed: u64) -> GrayImage {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = move |n: u32| {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s % u64::from(n)) as u32
    };
    let mut img = GrayImage::from_fn(width, height, |x, y| Luma([(96 + (x / 7 + y / 5) % 64) as u8]));
    for _ in 0..(width * height / 900) {
        let (x, y, v) = (next(width) as i32, next(height) as i32, next(256) as u8);
        if next(2) == 0 {
            draw_filled_rect_mut(&mut img, Rect::at(x, y).of_size(4 + next(40), 4 + next(40)), Luma([v]));
        } else {
            draw_filled_circle_mut(&mut img, (x, y), 3 + next(20) as i32, Luma([v]));
        }
    }
    imageproc::filter::gaussian_blur_f32(&img, 0.8)
}
