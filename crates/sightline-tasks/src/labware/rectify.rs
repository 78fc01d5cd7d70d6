//! The detection image: a top view of the bench plane ([`RectifyConfig`]) or the paper's Y band
//! of the colour image, and the mapping of its pixels back to colour pixels.

use super::config::RectifyConfig;
use image::{GrayImage, RgbImage};
use sightline_geometry::{PinholeCamera, Pixel, Point3, RigidTransform};
use sightline_vision::remap::BilinearMap;
use std::sync::Arc;

/// `color` resampled onto the base-frame planes of `config`: the top view the application
/// detects on (and the evaluation teaches a bare rack from).
pub fn top_view_image(
    config: RectifyConfig,
    camera: &PinholeCamera,
    base_from_camera: &RigidTransform,
    color: &RgbImage,
) -> RgbImage {
    TopView::new(config, camera, base_from_camera).warp(color)
}

/// Where each top-view pixel samples the colour image (a look-up table, cached per camera pose).
#[derive(Debug)]
pub(crate) struct TopView {
    pub config: RectifyConfig,
    /// First row of each strip, and one past the last row of the last.
    strip_rows: Vec<u32>,
    camera: PinholeCamera,
    base_from_camera: RigidTransform,
    camera_from_base: RigidTransform,
    /// Where each top-view pixel samples the colour image.
    map: BilinearMap,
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
            strip_rows,
            camera: *camera,
            base_from_camera: *base_from_camera,
            camera_from_base,
            map: BilinearMap::default(),
        };
        let map = BilinearMap::new((width, height), (camera.width, camera.height), |u, v| {
            view.to_color(f64::from(u), f64::from(v)).map(|p| (p.x, p.y))
        });
        view.map = map;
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
        self.map.remap_rgb(color)
    }

    /// The top view in grey: per pixel the luma of [`TopView::warp`]'s colour (the same as
    /// converting that image, in one pass and a third of the memory).
    pub fn warp_gray(&self, color: &RgbImage) -> GrayImage {
        self.map.remap_luma(color)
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
