//! Region-of-interest cropping. Seed paper 000 (Fig. 8) crops the 1920x1080 frame to the
//! 1920x400 band where the workstation can be, halving recognition time; a polygon mask does
//! the same for a slanted workstation edge. Every crop returns its offset so that coordinates
//! found in the crop map back to the full frame ([`Roi::to_full`]).

use super::ensure_not_empty;
use crate::VisionError;
use image::{ImageBuffer, Pixel};
use serde::{Deserialize, Serialize};

/// An axis-aligned rectangle of pixels: columns `x..x + width`, rows `y..y + height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rect {
    /// Left column.
    pub x: u32,
    /// Top row.
    pub y: u32,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
}

impl Rect {
    /// The horizontal band of rows `y..y + height` across a frame `image_width` wide
    /// (the paper's Y-only crop).
    pub fn band_y(y: u32, height: u32, image_width: u32) -> Self {
        Self { x: 0, y, width: image_width, height }
    }
}

/// A cropped image and the position of its pixel (0, 0) in the frame it was cut from.
#[derive(Debug, Clone, PartialEq)]
pub struct Roi<I> {
    /// The cropped image.
    pub image: I,
    /// `(x, y)` of the crop's top-left pixel in the full frame.
    pub offset: (u32, u32),
}

impl<I> Roi<I> {
    /// Maps a point of the crop (pixel centres at integers) to the full frame.
    pub fn to_full(&self, x: f64, y: f64) -> (f64, f64) {
        (x + f64::from(self.offset.0), y + f64::from(self.offset.1))
    }
}

/// Crops `rect`, which must lie inside the image and be non-empty.
pub fn crop<P: Pixel<Subpixel = u8> + 'static>(
    image: &ImageBuffer<P, Vec<u8>>,
    rect: Rect,
) -> Result<Roi<ImageBuffer<P, Vec<u8>>>, VisionError> {
    let (iw, ih) = image.dimensions();
    ensure_not_empty(iw, ih)?;
    let inside = rect.width > 0
        && rect.height > 0
        && u64::from(rect.x) + u64::from(rect.width) <= u64::from(iw)
        && u64::from(rect.y) + u64::from(rect.height) <= u64::from(ih);
    if !inside {
        return Err(VisionError::RoiOutOfBounds {
            x: rect.x,
            y: rect.y,
            width: rect.width,
            height: rect.height,
            image_width: iw,
            image_height: ih,
        });
    }
    let image = image::imageops::crop_imm(image, rect.x, rect.y, rect.width, rect.height).to_image();
    Ok(Roi { image, offset: (rect.x, rect.y) })
}

/// Crops the polygon's bounding box (clipped to the image) and sets every pixel whose centre
/// lies outside the polygon (even-odd rule) to 0. Vertices are `[x, y]` in image pixels.
pub fn crop_polygon<P: Pixel<Subpixel = u8> + 'static>(
    image: &ImageBuffer<P, Vec<u8>>,
    vertices: &[[f64; 2]],
) -> Result<Roi<ImageBuffer<P, Vec<u8>>>, VisionError> {
    let (iw, ih) = image.dimensions();
    ensure_not_empty(iw, ih)?;
    let empty = VisionError::EmptyPolygon { vertices: vertices.len(), image_width: iw, image_height: ih };
    if vertices.len() < 3 || vertices.iter().any(|v| !v[0].is_finite() || !v[1].is_finite()) {
        return Err(empty);
    }
    let (mut min_x, mut min_y, mut max_x, mut max_y) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for &[x, y] in vertices {
        min_x = min_x.min(x);
        min_y = min_y.min(y);
        max_x = max_x.max(x);
        max_y = max_y.max(y);
    }
    // Pixels whose centre can be inside: ceil(min)..=floor(max), clipped to the image.
    let x0 = min_x.ceil().max(0.0);
    let y0 = min_y.ceil().max(0.0);
    let x1 = max_x.floor().min(f64::from(iw) - 1.0);
    let y1 = max_y.floor().min(f64::from(ih) - 1.0);
    if x1 < x0 || y1 < y0 {
        return Err(empty);
    }
    let rect = Rect { x: x0 as u32, y: y0 as u32, width: (x1 - x0) as u32 + 1, height: (y1 - y0) as u32 + 1 };
    let mut roi = crop(image, rect)?;
    let channels = usize::from(P::CHANNEL_COUNT);
    let row_len = rect.width as usize * channels;
    let mut crossings = Vec::with_capacity(vertices.len());
    let mut any_inside = false;
    let buf: &mut [u8] = &mut roi.image;
    for (row, pixels) in buf.chunks_exact_mut(row_len).enumerate() {
        let yc = f64::from(rect.y) + row as f64;
        crossings.clear();
        for (k, a) in vertices.iter().enumerate() {
            let b = &vertices[(k + 1) % vertices.len()];
            if (a[1] > yc) != (b[1] > yc) {
                crossings.push(a[0] + (yc - a[1]) * (b[0] - a[0]) / (b[1] - a[1]));
            }
        }
        crossings.sort_by(f64::total_cmp);
        // Columns (crop-local) whose centre lies in [crossing 2k, crossing 2k+1).
        let mut keep_from = 0usize;
        for pair in crossings.chunks_exact(2) {
            let start = ((pair[0] - f64::from(rect.x)).ceil().max(0.0) as usize).min(rect.width as usize);
            let end = ((pair[1] - f64::from(rect.x)).ceil().max(0.0) as usize).min(rect.width as usize);
            pixels[keep_from * channels..start.max(keep_from) * channels].fill(0);
            if end > start {
                any_inside = true;
            }
            keep_from = end.max(keep_from);
        }
        pixels[keep_from * channels..].fill(0);
    }
    if !any_inside {
        return Err(empty);
    }
    Ok(roi)
}
