//! The detection image: a top view of the bench plane ([`RectifyConfig`]) or the paper's Y band
//! of the colour image, and the mapping of its pixels back to colour pixels.

use super::config::RectifyConfig;
use image::{GrayImage, ImageBuffer, Pixel as ImagePixel, Rgb, RgbImage};
use sightline_geometry::{PinholeCamera, Pixel, Point3, RigidTransform};
use std::sync::Arc;

/// Where each top-view pixel samples the colour image (a look-up table, cached per camera pose).
#[derive(Debug)]
pub(crate) struct TopView {
    pub config: RectifyConfig,
    pub width: u32,
    pub height: u32,
    /// First row of each strip, and one past the last row of the last.
    strip_rows: Vec<u32>,
    camera: PinholeCamera,
    base_from_camera: RigidTransform,
    camera_from_base: RigidTransform,
    /// Per top-view pixel: index of the top-left colour pixel (u32::MAX = outside) and the
    /// bilinear weights of x and y in 1/256.
    lut: Vec<(u32, u8, u8)>,
}

impl TopView {
    pub fn new(config: RectifyConfig, camera: &PinholeCamera, base_from_camera: &RigidTransform) -> Self {
        let s = config.px_per_mm * 1000.0;
        let width = ((config.y_range_m[1] - config.y_range_m[0]) * s).round().max(1.0) as u32;
        let mut strip_rows = vec![0u32];
        for st in &config.strips {
            let rows = ((st.x_range_m[1] - st.x_range_m[0]) * s).round().max(1.0) as u32;
            let last = strip_rows.last().copied().unwrap_or(0);
            strip_rows.push(last + rows);
        }
        let height = strip_rows.last().copied().unwrap_or(0);
        let camera_from_base = base_from_camera.inverse();
        let mut view = Self {
            config,
            width,
            height,
            strip_rows,
            camera: *camera,
            base_from_camera: *base_from_camera,
            camera_from_base,
            lut: Vec::new(),
        };
        let (cw, ch) = (camera.width, camera.height);
        let mut lut = Vec::with_capacity(width as usize * height as usize);
        for v in 0..height {
            for u in 0..width {
                let entry = view
                    .to_color(f64::from(u), f64::from(v))
                    .filter(|p| p.x >= 0.0 && p.y >= 0.0 && p.x < f64::from(cw - 1) && p.y < f64::from(ch - 1))
                    .map(|p| {
                        let (x0, y0) = (p.x.floor(), p.y.floor());
                        let idx = y0 as u32 * cw + x0 as u32;
                        let fx = ((p.x - x0) * 256.0).round().min(255.0) as u8;
                        let fy = ((p.y - y0) * 256.0).round().min(255.0) as u8;
                        (idx, fx, fy)
                    })
                    .unwrap_or((u32::MAX, 0, 0));
                lut.push(entry);
            }
        }
        view.lut = lut;
        view
    }

    /// Whether this view was built for this configuration, camera and pose.
    pub fn fits(&self, config: &RectifyConfig, camera: &PinholeCamera, base_from_camera: &RigidTransform) -> bool {
        self.config == *config && self.camera == *camera && self.base_from_camera == *base_from_camera
    }

    /// The point at top-view pixel `(u, v)`, base frame, on the plane of the strip holding row
    /// `v` (rows beyond the last strip extend it; above the first, the first).
    pub fn plane_point(&self, u: f64, v: f64) -> Point3 {
        let s = self.config.px_per_mm * 1000.0;
        let n = self.config.strips.len();
        let mut k = 0;
        while k + 1 < n && v >= f64::from(self.strip_rows[k + 1]) - 0.5 {
            k += 1;
        }
        let strip = &self.config.strips[k.min(n.saturating_sub(1))];
        let local_v = v - f64::from(self.strip_rows[k]);
        Point3::new(strip.x_range_m[1] - (local_v + 0.5) / s, self.config.y_range_m[1] - (u + 0.5) / s, strip.plane_z_m)
    }

    /// The colour pixel seeing top-view pixel `(u, v)` (with lens distortion).
    pub fn to_color(&self, u: f64, v: f64) -> Option<Pixel> {
        if self.config.strips.is_empty() {
            return None;
        }
        let p = self.camera_from_base.transform_point(&self.plane_point(u, v));
        self.camera.project(&p)
    }

    /// Resamples the colour image into the top view (bilinear; black outside the image).
    pub fn warp(&self, color: &RgbImage) -> RgbImage {
        self.warp_with(color, |rgb, out| out.copy_from_slice(&rgb))
    }

    /// The top view in grey: per pixel the luma of [`TopView::warp`]'s colour (the same as
    /// converting that image, in one pass and a third of the memory).
    pub fn warp_gray(&self, color: &RgbImage) -> GrayImage {
        self.warp_with(color, |rgb, out| out[0] = Rgb(rgb).to_luma().0[0])
    }

    /// The bilinear resampling, each sampled colour written into its output pixel by `write`.
    fn warp_with<P: ImagePixel<Subpixel = u8>>(
        &self,
        color: &RgbImage,
        write: impl Fn([u8; 3], &mut [u8]),
    ) -> ImageBuffer<P, Vec<u8>> {
        let mut out = ImageBuffer::<P, Vec<u8>>::new(self.width, self.height);
        if color.width() != self.camera.width || color.height() != self.camera.height {
            return out;
        }
        let row = color.width() as usize * 3;
        let src: &[u8] = color.as_raw();
        let dst: &mut [u8] = &mut out;
        for (px, &(idx, fx, fy)) in dst.chunks_exact_mut(usize::from(P::CHANNEL_COUNT)).zip(&self.lut) {
            if idx == u32::MAX {
                continue;
            }
            let i = idx as usize * 3;
            // The LUT keeps the 2×2 neighbourhood inside the image.
            let (top, bottom) = (&src[i..i + 6], &src[i + row..i + row + 6]);
            let (wx, wy) = (u32::from(fx), u32::from(fy));
            // A plain loop: `std::array::from_fn` here was not inlined and cost as much again.
            let mut sample = [0u8; 3];
            for (c, out) in sample.iter_mut().enumerate() {
                let t = u32::from(top[c]) * (256 - wx) + u32::from(top[c + 3]) * wx;
                let b = u32::from(bottom[c]) * (256 - wx) + u32::from(bottom[c + 3]) * wx;
                *out = ((t * (256 - wy) + b * wy + (1 << 15)) >> 16) as u8;
            }
            write(sample, px);
        }
        out
    }
}

/// How detection-image pixels map to colour pixels.
#[derive(Debug, Clone)]
pub(crate) enum DetectionSpace {
    /// A top view of the bench plane.
    TopView(Arc<TopView>),
    /// A crop of the colour image with its offset.
    Crop { offset: (u32, u32) },
}

impl DetectionSpace {
    /// Row ranges `[y0, y1)` of the detection image preprocessed apart: each non-empty strip of
    /// a top view, or the whole crop of `height` rows.
    pub fn row_regions(&self, height: u32) -> Vec<(u32, u32)> {
        match self {
            DetectionSpace::TopView(view) => {
                view.strip_rows.windows(2).map(|w| (w[0], w[1].min(height))).filter(|(a, b)| b > a).collect()
            }
            DetectionSpace::Crop { .. } => vec![(0, height)],
        }
    }

    /// The colour pixel of a detection-image point.
    pub fn to_color(&self, x: f64, y: f64) -> Option<Pixel> {
        match self {
            DetectionSpace::TopView(view) => view.to_color(x, y),
            DetectionSpace::Crop { offset } => Some(Pixel::new(x + f64::from(offset.0), y + f64::from(offset.1))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sightline_sim::{CellKind, render_cell};

    /// The grey top view is the conversion of the colour one, byte for byte.
    #[test]
    fn the_grey_top_view_is_the_colour_one_converted() {
        let (frame, _) = render_cell(CellKind::Labware, 3, 0, &[]).expect("render");
        let view = TopView::new(RectifyConfig::default(), &frame.rig.color, &frame.base_from_camera);
        let colour = view.warp(&frame.color);
        assert!(colour.pixels().filter(|p| p.0 != [0; 3]).count() > colour.len() / 6);
        assert_eq!(view.warp_gray(&frame.color), image::imageops::grayscale(&colour));
    }
}
