//! Printed artwork that both the applications and the simulator need, so neither depends on the
//! other: the mark designs of seed 000 and their rasteriser ([`mark_image`], [`mark_linear`]),
//! the lock covers of seed 001 ([`lock_cover_image`], with the keyhole's pixel), the one bitmap
//! [`font`], and the [`srgb`] transfer curve.
//!
//! The labware application teaches its default catalog from [`mark_image`]; the simulator
//! prints [`mark_linear`] on its lids. Both are the same design at any resolution.
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod font;
mod locks;
mod marks;
pub mod srgb;

pub use locks::{KEYHOLE, KeyholeShape, LockCover, LockDesign, keyhole_pixel, lock_cover_image, lock_cover_linear};
pub use marks::{LID_CATALOG_SIZE, MarkKind, MarkSize, mark_image, mark_linear};
pub use srgb::{linear_to_srgb, srgb_to_linear_lut};
