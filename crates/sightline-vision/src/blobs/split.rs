//! Splitting touching objects: the exact Euclidean distance transform of a blob, one marker per
//! distance peak, and a marker-controlled watershed on the negated distance.
//!
//! 1. Distance transform (Felzenszwalb & Huttenlocher, "Distance Transforms of Sampled
//!    Functions", Theory of Computing 8, 2012): the squared distance of every pixel to the
//!    nearest background pixel, exactly, as the lower envelope of parabolas `(q − p)² + f(p)`,
//!    one pass down the columns then one along the rows, O(n).
//! 2. Markers: the components of the pixels whose distance exceeds `marker_ratio` × the blob's
//!    largest distance. Two convex objects that touch over a contact narrower than that fraction
//!    of their inscribed radius keep their cores apart. This method, not a contour-concavity one,
//!    because the cores stay apart for any contact shorter than the objects' widths and it needs
//!    no smooth outline; it fails when one object's inscribed radius is below `marker_ratio` ×
//!    the other's (the small one gets no core: its pixels go to the large one), and for objects
//!    pressed together along a long straight side, whose union is convex.
//! 3. Watershed (Meyer's flooding): from the markers, pixels of the blob are claimed in
//!    decreasing distance (first come, first served on ties), each by the marker whose flood
//!    reaches it first through the 8-neighbourhood. Every pixel goes to one piece (no watershed
//!    lines), so the pieces' areas add up to the blob's.

use super::components::{Connectivity, Labelling, label_components};
use super::moments::{Blob, MomentSums};
use crate::VisionError;
use crate::preprocess::ensure_not_empty;
use image::{GrayImage, ImageBuffer, Luma};
use serde::{Deserialize, Serialize};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// How [`split_touching`] finds the objects of a blob.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplitConfig {
    /// Cores are the pixels farther from the background than this fraction of the blob's
    /// largest distance, in `(0, 1)`. Higher splits at wider contacts but loses objects
    /// smaller than the fraction of the largest one.
    pub marker_ratio: f64,
    /// Smallest core kept, pixels (smaller cores are noise on the distance ridge).
    pub min_marker_area: u64,
}

impl Default for SplitConfig {
    /// Cores beyond 0.6 of the largest distance and of at least 4 pixels: chosen on the test
    /// shapes here (two tangent ellipses, 2:1 to 1:1 axes), not measured on a cell; tune
    /// `marker_ratio` to the objects' size spread.
    fn default() -> Self {
        Self { marker_ratio: 0.6, min_marker_area: 4 }
    }
}

/// Lower envelope of the parabolas `(q − p)² + f[p]` over the finite `f[p]`, written to `out`
/// (`∞` everywhere when no `f` is finite). `sites` and `bounds` are scratch of `f.len()`.
fn distance_1d(f: &[f64], out: &mut [f64], sites: &mut [usize], bounds: &mut [f64]) {
    let mut count = 0;
    for (q, &fq) in f.iter().enumerate() {
        if !fq.is_finite() {
            continue;
        }
        let mut start = f64::NEG_INFINITY;
        while count > 0 {
            let p = sites[count - 1];
            let (qf, pf) = (q as f64, p as f64);
            let s = ((fq + qf * qf) - (f[p] + pf * pf)) / (2.0 * (qf - pf));
            if s <= bounds[count - 1] {
                count -= 1;
            } else {
                start = s;
                break;
            }
        }
        sites[count] = q;
        bounds[count] = start;
        count += 1;
    }
    if count == 0 {
        out.fill(f64::INFINITY);
        return;
    }
    let mut j = 0;
    for (q, o) in out.iter_mut().enumerate() {
        while j + 1 < count && bounds[j + 1] < q as f64 {
            j += 1;
        }
        let d = q as f64 - sites[j] as f64;
        *o = d * d + f[sites[j]];
    }
}

/// Squared Euclidean distance from each pixel to the nearest background (zero) pixel of
/// `mask`: 0 on the background, `∞` everywhere when the mask has no background. Pixels outside
/// the image do not count as background.
pub fn squared_distance_transform(mask: &GrayImage) -> Result<ImageBuffer<Luma<f64>, Vec<f64>>, VisionError> {
    let (width, height) = mask.dimensions();
    ensure_not_empty(width, height)?;
    let (w, h) = (width as usize, height as usize);
    let n = w.max(h);
    let (mut sites, mut bounds) = (vec![0usize; n], vec![0.0f64; n]);
    let (mut column, mut column_out) = (vec![0.0f64; h], vec![0.0f64; h]);
    let mut out = ImageBuffer::new(width, height);
    let src = mask.as_raw();
    let dst: &mut [f64] = &mut out;
    for x in 0..w {
        for (y, c) in column.iter_mut().enumerate() {
            *c = if src[y * w + x] == 0 { 0.0 } else { f64::INFINITY };
        }
        distance_1d(&column, &mut column_out, &mut sites, &mut bounds);
        for (y, &d) in column_out.iter().enumerate() {
            dst[y * w + x] = d;
        }
    }
    let mut row_in = vec![0.0f64; w];
    for row in dst.chunks_exact_mut(w) {
        row_in.copy_from_slice(row);
        distance_1d(&row_in, row, &mut sites, &mut bounds);
    }
    Ok(out)
}

/// Splits one blob of `labelling` into the touching objects it holds (module documentation):
/// the blob itself when it has one core, else one piece per core, each with the blob's label.
///
/// Fails when `blob` is not a component of `labelling` or `config` is out of range.
pub fn split_touching(labelling: &Labelling, blob: &Blob, config: &SplitConfig) -> Result<Vec<Blob>, VisionError> {
    if !(config.marker_ratio > 0.0 && config.marker_ratio < 1.0) {
        return Err(VisionError::InvalidParameter {
            name: "marker_ratio",
            value: config.marker_ratio,
            reason: "must be in (0, 1)",
        });
    }
    if labelling.blobs().get((blob.label as usize).wrapping_sub(1)) != Some(blob) {
        return Err(VisionError::InvalidParameter {
            name: "blob.label",
            value: f64::from(blob.label),
            reason: "is not a component of this labelling",
        });
    }
    // The blob's box with a one-pixel background margin, so that the distance is to the
    // blob's own outline.
    let (x_origin, y_origin) = (i64::from(blob.bbox.x) - 1, i64::from(blob.bbox.y) - 1);
    let (w, h) = (blob.bbox.width + 2, blob.bbox.height + 2);
    let mut local = GrayImage::new(w, h);
    for r in labelling.runs_of(blob.label) {
        let y = (i64::from(r.y) - y_origin) as u32;
        for x in r.x0..r.x1 {
            local.put_pixel((i64::from(x) - x_origin) as u32, y, Luma([255]));
        }
    }
    let distance = squared_distance_transform(&local)?;
    let largest = distance.iter().copied().fold(0.0f64, f64::max);
    let core_level = config.marker_ratio * config.marker_ratio * largest;
    let cores = GrayImage::from_fn(w, h, |x, y| Luma([if distance.get_pixel(x, y)[0] > core_level { 255 } else { 0 }]));
    let core_labels = label_components(&cores, Connectivity::Eight)?;
    let kept: Vec<&Blob> = core_labels.blobs().iter().filter(|c| c.area >= config.min_marker_area).collect();
    if kept.len() < 2 {
        return Ok(vec![*blob]);
    }
    // Flood: piece index + 1 per local pixel, 0 = not yet claimed or background.
    let wu = w as usize;
    let mut owner = vec![0u32; wu * h as usize];
    let mut queue = BinaryHeap::new();
    let mut order = 0u64;
    let key = |i: usize| distance.as_raw()[i] as u64;
    for (piece, core) in kept.iter().enumerate() {
        for r in core_labels.runs_of(core.label) {
            for x in r.x0..r.x1 {
                let i = r.y as usize * wu + x as usize;
                owner[i] = piece as u32 + 1;
                queue.push((key(i), Reverse(order), i));
                order += 1;
            }
        }
    }
    let local_raw = local.as_raw();
    while let Some((_, _, i)) = queue.pop() {
        let (x, y) = ((i % wu) as i64, (i / wu) as i64);
        for (dx, dy) in [(-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)] {
            // The margin is background, so neighbours of blob pixels are inside the box.
            let j = ((y + dy) * i64::from(w) + x + dx) as usize;
            if local_raw[j] != 0 && owner[j] == 0 {
                owner[j] = owner[i];
                queue.push((key(j), Reverse(order), j));
                order += 1;
            }
        }
    }
    let mut sums = vec![MomentSums::default(); kept.len()];
    for (i, &piece) in owner.iter().enumerate() {
        if piece > 0 {
            let x = (i % wu) as i64 + x_origin;
            let y = (i / wu) as i64 + y_origin;
            sums[piece as usize - 1].add_run(y as u32, x as u32, x as u32 + 1);
        }
    }
    Ok(sums.into_iter().filter_map(|s| s.to_blob(blob.label)).collect())
}
