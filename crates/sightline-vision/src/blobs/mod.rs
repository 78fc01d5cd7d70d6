//! Blobs of a 2-D belt camera (seed paper 002): body segmentation, connected components with
//! their moments and equivalent ellipses, the contrast profile along the major axis (Eq. 3.1),
//! and the split of touching objects.
//!
//! The flow for one grey frame is [`threshold::otsu_level`] or
//! [`threshold::adaptive_mean_threshold`] → [`threshold::close_3x3`] →
//! [`components::label_components`] → [`Labelling::filtered`], or in one call
//! [`detect_blobs`] ([`detect_band_blobs`] for the coloured band, through
//! [`crate::preprocess::segment_hsv`]); then per blob [`split::split_touching`] and
//! [`profile::contrast_profile`] on the band image. Moments follow scikit-image's `regionprops`
//! and convert to MATLAB's ([`moments`] documents both).

pub mod components;
pub mod moments;
pub mod profile;
pub mod split;
pub mod threshold;

pub use components::{BlobFilter, Connectivity, Labelling, Run, label_components};
pub use moments::{Blob, MatlabRegionProps};
pub use profile::{ContrastProfile, contrast_profile};
pub use split::{SplitConfig, split_touching, squared_distance_transform};
pub use threshold::{AdaptiveMean, Foreground, adaptive_mean_threshold, close_3x3, otsu_level, threshold};

use crate::VisionError;
use crate::preprocess::{HsvSegmentation, segment_hsv};
use image::{GrayImage, RgbImage};
use serde::{Deserialize, Serialize};

/// How [`detect_blobs`] turns a grey frame into a mask.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "method", rename_all = "snake_case")]
pub enum BodyThreshold {
    /// Otsu's global level, computed per frame.
    Otsu {
        /// Object polarity.
        foreground: Foreground,
    },
    /// A fixed global level: the object is `> level` (brighter) or `≤ level` (darker).
    Fixed {
        /// The level, grey levels.
        level: u8,
        /// Object polarity.
        foreground: Foreground,
    },
    /// The local-mean threshold, for uneven lighting.
    AdaptiveMean(AdaptiveMean),
}

/// The blob stage's settings. [`BlobConfig::default`] is the pipeline of scikit-image's "Label
/// image regions" example, which made `ellipse_blobs.csv`: Otsu, bright objects, a 3×3 closing,
/// 8-connectivity, border blobs dropped, areas of at least 100 px (a generic speck size, not a
/// fact of any cell).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BlobConfig {
    /// How the mask is made.
    pub threshold: BodyThreshold,
    /// Close the mask with a 3×3 square before labelling.
    pub close: bool,
    /// Pixel connectivity of a component.
    pub connectivity: Connectivity,
    /// Which components are kept.
    pub filter: BlobFilter,
}

impl Default for BlobConfig {
    fn default() -> Self {
        Self {
            threshold: BodyThreshold::Otsu { foreground: Foreground::Brighter },
            close: true,
            connectivity: Connectivity::Eight,
            filter: BlobFilter { min_area: 100, drop_border: true },
        }
    }
}

/// The mask of `image` under `config`'s threshold and closing.
pub fn body_mask(image: &GrayImage, config: &BlobConfig) -> Result<GrayImage, VisionError> {
    let mask = match config.threshold {
        BodyThreshold::Otsu { foreground } => threshold(image, otsu_level(image)?, foreground)?,
        BodyThreshold::Fixed { level, foreground } => threshold(image, level, foreground)?,
        BodyThreshold::AdaptiveMean(adaptive) => adaptive_mean_threshold(image, &adaptive)?,
    };
    if config.close { close_3x3(&mask) } else { Ok(mask) }
}

/// Labels `mask` and keeps the blobs that pass `config.filter`.
fn blobs_of_mask(mask: &GrayImage, config: &BlobConfig) -> Result<(Labelling, Vec<Blob>), VisionError> {
    let labelling = label_components(mask, config.connectivity)?;
    let blobs = labelling.filtered(&config.filter);
    Ok((labelling, blobs))
}

/// Segments `image` and labels its components: the [`Labelling`] of the whole mask (for
/// [`split_touching`]) and the blobs that pass `config.filter`.
pub fn detect_blobs(image: &GrayImage, config: &BlobConfig) -> Result<(Labelling, Vec<Blob>), VisionError> {
    blobs_of_mask(&body_mask(image, config)?, config)
}

/// The blobs of a coloured band (the paper's blue band): [`segment_hsv`] with `band`, then
/// `config`'s closing, connectivity and filter (its threshold is not used).
pub fn detect_band_blobs(
    image: &RgbImage,
    band: &HsvSegmentation,
    config: &BlobConfig,
) -> Result<(Labelling, Vec<Blob>), VisionError> {
    let mask = segment_hsv(image, band)?;
    blobs_of_mask(&if config.close { close_3x3(&mask)? } else { mask }, config)
}

#[cfg(test)]
mod render;
#[cfg(test)]
mod tests;
