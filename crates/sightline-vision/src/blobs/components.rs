//! Connected components of a binary mask, run-based: one pass finds the horizontal runs of
//! foreground pixels of each row and joins, with union–find, each run to the runs of the row
//! above that it touches (overlapping columns for 4-connectivity, overlapping or diagonal for
//! 8-connectivity); a second pass over the runs (not the pixels) gives each component its label,
//! in raster order of its first pixel as scikit-image's `label`, and sums its moments, a run at a
//! time in closed form ([`super::moments`]). The work grows with the number of runs, not of
//! pixels, after the row scan.

use super::moments::{Blob, MomentSums};
use crate::VisionError;
use crate::preprocess::ensure_not_empty;
use image::{GrayImage, ImageBuffer, Luma};
use serde::{Deserialize, Serialize};

/// Largest width or height [`label_components`] accepts, px (keeps the exact moment sums in
/// 128-bit integers).
pub const MAX_SIDE: u32 = 1 << 20;

/// Which neighbours join two foreground pixels into one component.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Connectivity {
    /// Edge neighbours only (scikit-image `connectivity=1`, OpenCV 4).
    Four,
    /// Edge and corner neighbours (scikit-image `connectivity=2`, the default of both
    /// scikit-image's `label` for 2-D images and OpenCV).
    #[default]
    Eight,
}

/// A horizontal run of foreground pixels: columns `x0..x1` of row `y`, in component `label`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Run {
    /// Row.
    pub y: u32,
    /// First column.
    pub x0: u32,
    /// One past the last column.
    pub x1: u32,
    /// Component label, from 1.
    pub label: u32,
}

/// Which components [`Labelling::filtered`] keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlobFilter {
    /// Smallest area kept, pixels.
    pub min_area: u64,
    /// Drop components that touch the image border (scikit-image `clear_border`): their
    /// moments describe a cut object.
    pub drop_border: bool,
}

/// The components of a mask: its runs, labelled, and per label the [`Blob`].
#[derive(Debug, Clone, PartialEq)]
pub struct Labelling {
    width: u32,
    height: u32,
    runs: Vec<Run>,
    blobs: Vec<Blob>,
}

impl Labelling {
    /// Width and height of the labelled mask, px.
    pub fn dimensions(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Every run, in raster order.
    pub fn runs(&self) -> &[Run] {
        &self.runs
    }

    /// Every component; `blobs()[l − 1]` has label `l`.
    pub fn blobs(&self) -> &[Blob] {
        &self.blobs
    }

    /// The runs of component `label`, in raster order.
    pub fn runs_of(&self, label: u32) -> impl Iterator<Item = &Run> {
        self.runs.iter().filter(move |r| r.label == label)
    }

    /// Whether a blob's bounding box touches the border of the labelled image.
    pub fn touches_border(&self, blob: &Blob) -> bool {
        let b = blob.bbox;
        b.x == 0 || b.y == 0 || b.x + b.width == self.width || b.y + b.height == self.height
    }

    /// The components that pass `filter`, in label order.
    pub fn filtered(&self, filter: &BlobFilter) -> Vec<Blob> {
        self.blobs
            .iter()
            .filter(|b| b.area >= filter.min_area && !(filter.drop_border && self.touches_border(b)))
            .copied()
            .collect()
    }

    /// The label image: 0 for background, the component's label elsewhere.
    pub fn label_image(&self) -> ImageBuffer<Luma<u32>, Vec<u32>> {
        let mut out = ImageBuffer::new(self.width, self.height);
        for r in &self.runs {
            for x in r.x0..r.x1 {
                out.put_pixel(x, r.y, Luma([r.label]));
            }
        }
        out
    }
}

/// Column of the first byte of `row` at or after `from` for which `stop` holds, skipping
/// eight bytes at a time while none of them does (long background and object runs).
fn scan(row: &[u8], from: usize, stop: impl Fn(u8) -> bool + Copy) -> Option<usize> {
    let skipped = row[from..].chunks_exact(8).take_while(|c| !c.iter().any(|&v| stop(v))).count() * 8;
    let start = from + skipped;
    row[start..].iter().position(|&v| stop(v)).map(|i| i + start)
}

/// Column of the first non-zero byte of `row` at or after `from`.
fn next_set(row: &[u8], from: usize) -> Option<usize> {
    scan(row, from, |v| v != 0)
}

/// Column of the first zero byte of `row` at or after `from` (`row.len()` when none).
fn next_clear(row: &[u8], from: usize) -> usize {
    scan(row, from, |v| v == 0).unwrap_or(row.len())
}

/// Root of `i`, halving the path on the way.
fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let grand = parent[parent[i as usize] as usize];
        parent[i as usize] = grand;
        i = grand;
    }
    i
}

/// Joins the sets of `a` and `b`; the smaller index stays the root, so every root is the
/// first run (in raster order) of its component.
fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra < rb {
        parent[rb as usize] = ra;
    } else if rb < ra {
        parent[ra as usize] = rb;
    }
}

/// Labels the connected components of `mask` (non-zero = foreground) and measures each.
///
/// Fails on an empty mask or one wider or taller than [`MAX_SIDE`].
pub fn label_components(mask: &GrayImage, connectivity: Connectivity) -> Result<Labelling, VisionError> {
    let (width, height) = mask.dimensions();
    ensure_not_empty(width, height)?;
    for (name, side) in [("mask width", width), ("mask height", height)] {
        if side > MAX_SIDE {
            return Err(VisionError::InvalidParameter {
                name,
                value: f64::from(side),
                reason: "must be at most 2^20 px for exact moments",
            });
        }
    }
    // Diagonal neighbours join runs that end one column apart.
    let reach = match connectivity {
        Connectivity::Four => 0,
        Connectivity::Eight => 1,
    };
    let w = width as usize;
    let mut runs: Vec<Run> = Vec::new();
    let mut parent: Vec<u32> = Vec::new();
    let mut previous = 0..0;
    for (y, row) in mask.as_raw().chunks_exact(w).enumerate() {
        let start = runs.len();
        let mut above = previous.start;
        let mut x = 0;
        while let Some(x0) = next_set(row, x) {
            let x1 = next_clear(row, x0);
            let id = runs.len() as u32;
            let (x0, x1) = (x0 as u32, x1 as u32);
            runs.push(Run { y: y as u32, x0, x1, label: 0 });
            parent.push(id);
            // Skip the runs above that end left of this one; those touching it are joined, the
            // last of them may touch the next run of this row too.
            while above < previous.end && runs[above].x1 + reach <= x0 {
                above += 1;
            }
            let mut touching = above;
            while touching < previous.end && runs[touching].x0 < x1 + reach {
                union(&mut parent, touching as u32, id);
                touching += 1;
            }
            x = x1 as usize;
        }
        previous = start..runs.len();
    }
    let mut label_of_root = vec![0u32; runs.len()];
    let mut sums: Vec<MomentSums> = Vec::new();
    for i in 0..runs.len() {
        let root = find(&mut parent, i as u32) as usize;
        if root == i {
            sums.push(MomentSums::default());
            label_of_root[i] = sums.len() as u32;
        }
        let label = label_of_root[root];
        let run = &mut runs[i];
        run.label = label;
        sums[label as usize - 1].add_run(run.y, run.x0, run.x1);
    }
    let blobs = sums.into_iter().zip(1..).filter_map(|(s, label)| s.to_blob(label)).collect();
    Ok(Labelling { width, height, runs, blobs })
}
