//! Preprocessing of a colour frame before detection (seed paper 000, "identification" section and
//! Fig. 16): brightness/contrast correction, histogram equalization, CLAHE, grayscale, HSV
//! colour segmentation of red marks, and region-of-interest cropping (the paper crops the
//! 1920x1080 Kinect frame to a 1920x400 band around the workstation to halve recognition time).
//!
//! Everything is a plain function over `image` buffers, and [`PreprocessChain`] strings them
//! together from a serde config (a TOML or JSON list of steps applied in order).
//!
//! imageproc 0.27 has no HSV conversion, no CLAHE and no polygon ROI, so those are written here;
//! global equalization is written here too so that the grayscale and the colour (value-channel)
//! variants share one look-up-table code path with CLAHE.

mod clahe;
mod hsv;
mod roi;

pub use clahe::{ClaheConfig, clahe};
pub use hsv::{Hsv, HsvSegmentation, HueBand, rgb_to_hsv, segment_hsv};
pub use roi::{Rect, Roi, crop, crop_polygon};

use crate::VisionError;
use image::{GrayImage, ImageBuffer, Pixel, RgbImage};
use serde::{Deserialize, Serialize};

/// Fails with [`VisionError::EmptyImage`] when the image has no pixels.
pub(crate) fn ensure_not_empty(width: u32, height: u32) -> Result<(), VisionError> {
    if width == 0 || height == 0 {
        return Err(VisionError::EmptyImage { width, height });
    }
    Ok(())
}

fn apply_lut<P: Pixel<Subpixel = u8>>(image: &ImageBuffer<P, Vec<u8>>, lut: &[u8; 256]) -> ImageBuffer<P, Vec<u8>> {
    let mut out = image.clone();
    for v in out.iter_mut() {
        *v = lut[usize::from(*v)];
    }
    out
}

/// Brightness and contrast correction `I' = alpha * I + beta`, rounded and saturated to
/// `0..=255`, on every channel (OpenCV's `convertScaleAbs` without the absolute value).
///
/// `alpha` is the contrast gain, `beta` the brightness offset in grey levels; both must be finite.
pub fn brightness_contrast<P: Pixel<Subpixel = u8>>(
    image: &ImageBuffer<P, Vec<u8>>,
    alpha: f32,
    beta: f32,
) -> Result<ImageBuffer<P, Vec<u8>>, VisionError> {
    ensure_not_empty(image.width(), image.height())?;
    for (name, value) in [("alpha", alpha), ("beta", beta)] {
        if !value.is_finite() {
            return Err(VisionError::InvalidParameter { name, value: f64::from(value), reason: "must be finite" });
        }
    }
    let mut lut = [0u8; 256];
    for (i, entry) in lut.iter_mut().enumerate() {
        *entry = (alpha * i as f32 + beta).round().clamp(0.0, 255.0) as u8;
    }
    Ok(apply_lut(image, &lut))
}

/// Look-up table of global histogram equalization (OpenCV `equalizeHist`):
/// `lut[i] = round(255 · (cdf(i) − cdf_min) / (N − cdf_min))`, so the darkest level present maps
/// to 0 and the brightest to 255. A constant image maps to itself.
fn equalize_lut(image: &GrayImage) -> [u8; 256] {
    let mut hist = [0u64; 256];
    for &v in image.iter() {
        hist[usize::from(v)] += 1;
    }
    let total: u64 = hist.iter().sum();
    let cdf_min = hist.iter().copied().find(|&h| h > 0).unwrap_or(0);
    let mut lut = [0u8; 256];
    if total == cdf_min {
        for (i, entry) in lut.iter_mut().enumerate() {
            *entry = i as u8;
        }
        return lut;
    }
    let scale = 255.0 / (total - cdf_min) as f64;
    let mut cdf = 0u64;
    for (entry, &h) in lut.iter_mut().zip(hist.iter()) {
        cdf += h;
        *entry = ((cdf.saturating_sub(cdf_min)) as f64 * scale).round().clamp(0.0, 255.0) as u8;
    }
    lut
}

/// Global histogram equalization of a grayscale image (OpenCV `equalizeHist`).
pub fn equalize(image: &GrayImage) -> Result<GrayImage, VisionError> {
    ensure_not_empty(image.width(), image.height())?;
    Ok(apply_lut(image, &equalize_lut(image)))
}

/// Applies a grayscale operation to the HSV value channel `V = max(R, G, B)` of a colour image
/// and rescales R, G, B by `V'/V`, which keeps each pixel's hue and saturation (so a red mark stays
/// red for [`segment_hsv`]).
pub fn map_value_channel(
    image: &RgbImage,
    op: impl FnOnce(&GrayImage) -> Result<GrayImage, VisionError>,
) -> Result<RgbImage, VisionError> {
    ensure_not_empty(image.width(), image.height())?;
    let value = GrayImage::from_fn(image.width(), image.height(), |x, y| {
        let [r, g, b] = image.get_pixel(x, y).0;
        image::Luma([r.max(g).max(b)])
    });
    let mapped = op(&value)?;
    if mapped.dimensions() != value.dimensions() {
        return Err(VisionError::ImageTooSmall {
            width: mapped.width(),
            height: mapped.height(),
            min_width: value.width(),
            min_height: value.height(),
        });
    }
    let mut out = image.clone();
    for ((px, &v), &v2) in out.pixels_mut().zip(value.iter()).zip(mapped.iter()) {
        if v == 0 {
            // Black stays black whatever the operation did to V (hue is undefined there).
            continue;
        }
        let gain = f32::from(v2) / f32::from(v);
        for c in px.0.iter_mut() {
            *c = (f32::from(*c) * gain).round().clamp(0.0, 255.0) as u8;
        }
    }
    Ok(out)
}

/// Grayscale conversion with `image`'s Rec. 709 luma weights (0.2126 R + 0.7152 G + 0.0722 B).
pub fn grayscale(image: &RgbImage) -> Result<GrayImage, VisionError> {
    ensure_not_empty(image.width(), image.height())?;
    Ok(image::imageops::grayscale(image))
}

/// An image flowing through a [`PreprocessChain`]: colour until a step makes it gray or binary.
#[derive(Debug, Clone, PartialEq)]
pub enum WorkImage {
    /// An 8-bit grayscale (or binary 0/255) image.
    Gray(GrayImage),
    /// An 8-bit RGB image.
    Rgb(RgbImage),
}

impl WorkImage {
    /// Width and height in pixels.
    pub fn dimensions(&self) -> (u32, u32) {
        match self {
            WorkImage::Gray(g) => g.dimensions(),
            WorkImage::Rgb(c) => c.dimensions(),
        }
    }

    /// The pixels of `rect`, of either kind, see [`crop`]; with the rectangle's offset.
    pub fn crop(&self, rect: Rect) -> Result<(WorkImage, (u32, u32)), VisionError> {
        Ok(match self {
            WorkImage::Gray(g) => {
                let roi = crop(g, rect)?;
                (WorkImage::Gray(roi.image), roi.offset)
            }
            WorkImage::Rgb(c) => {
                let roi = crop(c, rect)?;
                (WorkImage::Rgb(roi.image), roi.offset)
            }
        })
    }

    /// The image as grayscale (converted with [`grayscale`] when it is colour).
    pub fn into_gray(self) -> Result<GrayImage, VisionError> {
        match self {
            WorkImage::Gray(g) => Ok(g),
            WorkImage::Rgb(c) => grayscale(&c),
        }
    }
}

/// One preprocessing step of a [`PreprocessChain`]. In TOML/JSON each step is a table with a
/// `step` key naming it, e.g. `{ step = "brightness_contrast", alpha = 1.3, beta = -20 }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "step", rename_all = "snake_case")]
pub enum PreprocessStep {
    /// `alpha * I + beta`, see [`brightness_contrast`].
    BrightnessContrast {
        /// Contrast gain.
        alpha: f32,
        /// Brightness offset, grey levels.
        beta: f32,
    },
    /// Colour to gray, see [`grayscale`]; no-op on a gray image.
    Grayscale,
    /// Global histogram equalization, see [`equalize`]; on colour, of the value channel.
    Equalize,
    /// CLAHE, see [`clahe`]; on colour, of the value channel.
    Clahe(ClaheConfig),
    /// HSV colour segmentation to a binary image, see [`segment_hsv`]; needs colour.
    HsvSegment(HsvSegmentation),
    /// Crop to an axis-aligned rectangle, see [`crop`].
    Crop(Rect),
    /// Crop to a polygon's bounding box and blank the pixels outside it, see [`crop_polygon`].
    /// Vertices are in the coordinates of the chain's *input* frame.
    CropPolygon {
        /// Polygon vertices `[x, y]`, px.
        vertices: Vec<[f64; 2]>,
    },
}

/// Result of a chain: the processed image and where its pixel (0, 0) lies in the input frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Preprocessed {
    /// The processed image.
    pub image: WorkImage,
    /// Offset `(x, y)` of the processed image inside the input frame (sum of the crops' offsets).
    pub offset: (u32, u32),
}

impl Preprocessed {
    /// Maps a point of the processed image back to the input frame.
    pub fn to_full(&self, x: f64, y: f64) -> (f64, f64) {
        (x + f64::from(self.offset.0), y + f64::from(self.offset.1))
    }
}

/// An ordered list of steps, configurable with serde.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PreprocessChain {
    /// Steps, applied first to last.
    pub steps: Vec<PreprocessStep>,
}

impl PreprocessChain {
    /// True when every step maps each pixel on its own (no histogram, no crop): the chain
    /// then gives the same pixels on a whole image as on any of its parts.
    pub fn is_pointwise(&self) -> bool {
        self.steps.iter().all(|s| {
            matches!(
                s,
                PreprocessStep::BrightnessContrast { .. } | PreprocessStep::Grayscale | PreprocessStep::HsvSegment(_)
            )
        })
    }

    /// True when the chain has no step or begins by going grey: it then gives the same output
    /// for a colour image and for its grey conversion.
    pub fn starts_gray(&self) -> bool {
        matches!(self.steps.first(), None | Some(PreprocessStep::Grayscale))
    }

    /// Applies the steps in order.
    pub fn apply(&self, input: WorkImage) -> Result<Preprocessed, VisionError> {
        let (w, h) = input.dimensions();
        ensure_not_empty(w, h)?;
        let mut image = input;
        let mut offset = (0u32, 0u32);
        for step in &self.steps {
            image = match (step, image) {
                (PreprocessStep::BrightnessContrast { alpha, beta }, WorkImage::Gray(g)) => {
                    WorkImage::Gray(brightness_contrast(&g, *alpha, *beta)?)
                }
                (PreprocessStep::BrightnessContrast { alpha, beta }, WorkImage::Rgb(c)) => {
                    WorkImage::Rgb(brightness_contrast(&c, *alpha, *beta)?)
                }
                (PreprocessStep::Grayscale, img) => WorkImage::Gray(img.into_gray()?),
                (PreprocessStep::Equalize, WorkImage::Gray(g)) => WorkImage::Gray(equalize(&g)?),
                (PreprocessStep::Equalize, WorkImage::Rgb(c)) => WorkImage::Rgb(map_value_channel(&c, equalize)?),
                (PreprocessStep::Clahe(cfg), WorkImage::Gray(g)) => WorkImage::Gray(clahe(&g, cfg)?),
                (PreprocessStep::Clahe(cfg), WorkImage::Rgb(c)) => {
                    WorkImage::Rgb(map_value_channel(&c, |v| clahe(v, cfg))?)
                }
                (PreprocessStep::HsvSegment(seg), WorkImage::Rgb(c)) => WorkImage::Gray(segment_hsv(&c, seg)?),
                (PreprocessStep::HsvSegment(_), WorkImage::Gray(_)) => {
                    return Err(VisionError::WrongImageKind { step: "hsv_segment", expected: "rgb" });
                }
                (PreprocessStep::Crop(rect), img) => {
                    let (cropped, off) = img.crop(*rect)?;
                    offset = (offset.0 + off.0, offset.1 + off.1);
                    cropped
                }
                (PreprocessStep::CropPolygon { vertices }, img) => {
                    // Vertices are given in the input frame: shift them into the current crop.
                    let local: Vec<[f64; 2]> =
                        vertices.iter().map(|[x, y]| [x - f64::from(offset.0), y - f64::from(offset.1)]).collect();
                    let (cropped, off) = match img {
                        WorkImage::Gray(g) => {
                            let roi = crop_polygon(&g, &local)?;
                            (WorkImage::Gray(roi.image), roi.offset)
                        }
                        WorkImage::Rgb(c) => {
                            let roi = crop_polygon(&c, &local)?;
                            (WorkImage::Rgb(roi.image), roi.offset)
                        }
                    };
                    offset = (offset.0 + off.0, offset.1 + off.1);
                    cropped
                }
            };
        }
        Ok(Preprocessed { image, offset })
    }
}

#[cfg(test)]
mod tests;
