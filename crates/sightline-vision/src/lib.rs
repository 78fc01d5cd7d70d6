//! Image processing for sightline: preprocessing and colour segmentation, ORB keypoints and
//! descriptors, Hamming matching, and RANSAC homographies for planar marks.
//!
//! Conventions (see the workspace DESIGN.md):
//! * pixel centres are at integer coordinates (OpenCV's convention): the top-left pixel covers
//!   `[-0.5, 0.5]²` and keypoint `(0.0, 0.0)` is its centre;
//! * every random choice takes an explicit seed ([`RansacConfig::seed`]);
//! * every failure says why, with the offending values ([`VisionError`]).
//!
//! The flow for a planar mark is
//! [`preprocess`] → [`features::detect_and_compute`] → [`matching::match_descriptors`] →
//! [`homography::estimate_homography`] → [`homography::refine_homography`] →
//! [`homography::Homography::check_rectangle`], or in one call [`match_planar`]; a
//! [`similarity`] stands in for the homography of a target seen straight on, and
//! [`photometric`] checks and refines the alignment on the pixels themselves.
//!
//! Objects on a belt (seed paper 002) go through [`blobs`]: body segmentation, connected
//! components with their moments (scikit-image's and MATLAB's `regionprops` conventions), the
//! contrast profile along the major axis (Eq. 3.1) and the split of touching objects.
//! For a door, [`edges`] gives Canny edges, line segments and the door frame, and the contours
//! with their shape features.
//!
//! # SIMD kernels
//!
//! The Hamming scan, the pyramid resize, FAST, steered BRIEF and the grey remap have
//! hand-written SIMD code, chosen at run time by a [`Kernel`] level (module [`kernel`]):
//! `scalar`, `popcnt`, `avx2`, `avx512bw` (AVX-512F + BW) and `avx512vpopcntdq` (AVX-512F +
//! VPOPCNTDQ). Each stage runs its best code at or below the level asked for that the CPU
//! supports, detected where the code is called; every level gives the same results bit for
//! bit. [`OrbDetector::with_kernel`], [`matching::match_descriptors_with`],
//! [`matching::OrientationIndex::with_kernel`] and [`remap::BilinearMap::remap_luma_with`] take a
//! level; everything else runs [`default_kernel`].
//!
//! The environment variable `SIGHTLINE_KERNEL` sets that default, read once (on first use):
//! `auto` (or unset, or empty) for the best level the CPU supports, or one of the names above
//! (any case) to cap the level, e.g. `SIGHTLINE_KERNEL=scalar` for the portable code only. A
//! level the CPU lacks is never executed: the default becomes the highest supported level
//! below it ([`Kernel::or_below`]; `avx512vpopcntdq` on an AVX2-only CPU runs `avx2`). Any other
//! value is reported once on standard error and treated as `auto`.
//!
//! Unsafe code is confined to the kernel modules (`matching::blocks`, `features::{fast,
//! describe, pyramid}`, [`remap`]); the rest of the crate denies it. A function whose
//! soundness needs a CPU feature is an `unsafe fn` with the feature in its `# Safety`
//! section, called after run-time detection; helpers compiled with `#[target_feature]` and
//! only called from kernels with the same features are safe functions, which the compiler
//! refuses to call without `unsafe` from anywhere else.
//!
//! [`RansacConfig::seed`]: sightline_geometry::ransac::RansacConfig
//! [`OrbDetector::with_kernel`]: features::OrbDetector::with_kernel

#![deny(missing_docs)]
#![deny(unsafe_code)]
#![deny(unsafe_op_in_unsafe_fn)]

pub mod blobs;
pub mod edges;
mod error;
pub mod features;
pub mod homography;
pub mod kernel;
pub mod matching;
pub mod photometric;
mod planar;
pub mod preprocess;
#[allow(unsafe_code)]
pub mod remap;
pub mod similarity;
// Test-scene generator, needs imageproc (a dev-dependency): compiled into the unit tests here
// and into `benches/vision.rs` through `#[path]`, never into the library.
#[cfg(test)]
mod synthetic;

pub use error::VisionError;
pub use kernel::{Kernel, available_kernels, default_kernel};
pub use planar::{PlanarConfig, PlanarMatch, match_planar};
