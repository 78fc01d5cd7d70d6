//! ORB keypoints and descriptors in pure Rust (Rublee et al., ICCV 2011; OpenCV `ORB` as the
//! reference implementation), for recognising printed marks (seed paper 000 uses SURF on the
//! Kinect frame; ORB is the patent-free, binary, much faster equivalent).
//!
//! Pipeline, per pyramid level (levels in parallel with rayon):
//! 1. pyramid: level `k` is `round(W / s^k) × round(H / s^k)`, bilinear from level `k − 1`
//!    (`s` = [`OrbConfig::scale_factor`], default 1.2, 8 levels, as OpenCV);
//! 2. FAST-9 at [`OrbConfig::fast_threshold`] with 3x3 non-maximum suppression (module `fast`);
//! 3. spatial spread: the level is cut into a grid of cells sized for about
//!    [`OrbConfig::features_per_cell`] keypoints each; cells with no corner are searched again at
//!    [`OrbConfig::min_fast_threshold`] (ORB-SLAM's scheme), and keypoints are taken
//!    round-robin — every cell's best, then every cell's second best… — first by FAST score to
//!    `2 × quota` candidates, then by Harris response to the level's quota (equal scores in
//!    raster order). OpenCV keeps the globally strongest instead, which starves low-contrast
//!    regions such as marks at the ends of a workbench;
//! 4. intensity-centroid orientation and steered BRIEF (module `describe`).
//!
//! The resize, FAST and BRIEF have AVX2 code beside the portable one, run for
//! [`Kernel::Avx2`] and above on a CPU with AVX2 ([`OrbDetector::with_kernel`], else
//! [`default_kernel`]); both give the same features bit for bit.
//!
//! Departures from OpenCV, on purpose: keypoints keep 19 px from each level's border (OpenCV:
//! 31), the least that keeps the rotated pattern and the orientation disc inside; the BRIEF
//! pattern is a seeded Gaussian one, not the learned table (see module `describe`); coordinates map
//! to full resolution with pixel centres at integers, `x₀ = (x_k + 0.5)·W/W_k − 0.5` (OpenCV
//! multiplies by the nominal scale, a ≤ 0.5·(s^k − 1) px shift at coarse levels).

#[allow(unsafe_code)]
mod describe;
#[allow(unsafe_code)]
mod fast;
#[allow(unsafe_code)]
mod pyramid;

use crate::VisionError;
use crate::kernel::{Kernel, default_kernel};
use crate::preprocess::ensure_not_empty;
use describe::{describe_level, harris_response};
use fast::{Corner, PixelRect};
use image::GrayImage;
use pyramid::ResizeScratch;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// A 256-bit binary descriptor; bit `i` is word `i / 64`, bit `i % 64`.
pub type Descriptor = [u64; 4];

/// Keypoints keep this many pixels from the border of their level.
pub const EDGE: usize = 19;

/// Smallest image side accepted by [`detect_and_compute`], px.
pub const MIN_IMAGE_SIDE: u32 = 2 * EDGE as u32 + 1;

/// One keypoint, in full-resolution pixel coordinates (pixel centres at integers).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KeyPoint {
    /// Column, px.
    pub x: f32,
    /// Row, px.
    pub y: f32,
    /// Orientation, radians, `atan2` in image axes (x right, y down), in `(−π, π]`.
    pub angle: f32,
    /// Harris response used for ranking.
    pub response: f32,
    /// Pyramid level the keypoint was found on (0 = full resolution).
    pub level: u8,
    /// Diameter of the described patch at full resolution, px (31 × level scale).
    pub size: f32,
}

/// Keypoints and their descriptors (same order: level by level, each level in raster order),
/// with the size of the image they came from.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Features {
    /// Keypoints, level by level.
    pub keypoints: Vec<KeyPoint>,
    /// `descriptors[i]` describes `keypoints[i]`.
    pub descriptors: Vec<Descriptor>,
    /// Width of the source image, px.
    pub width: u32,
    /// Height of the source image, px.
    pub height: u32,
}

impl Features {
    /// Number of keypoints.
    pub fn len(&self) -> usize {
        self.keypoints.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.keypoints.is_empty()
    }
}

/// Parameters of [`detect_and_compute`]. Defaults follow OpenCV's `ORB_create()`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct OrbConfig {
    /// Keypoints wanted over all levels.
    pub n_features: usize,
    /// Ratio between consecutive pyramid levels (> 1).
    pub scale_factor: f32,
    /// Pyramid levels (coarse levels smaller than [`MIN_IMAGE_SIDE`] are dropped).
    pub n_levels: usize,
    /// FAST threshold, grey levels (≥ 1).
    pub fast_threshold: u8,
    /// Threshold for grid cells without any corner at `fast_threshold`; 0 disables the retry.
    pub min_fast_threshold: u8,
    /// Average keypoints per grid cell: smaller spreads keypoints more evenly.
    pub features_per_cell: f32,
    /// Harris `k`.
    pub harris_k: f32,
}

impl Default for OrbConfig {
    fn default() -> Self {
        Self {
            n_features: 2000,
            scale_factor: 1.2,
            n_levels: 8,
            fast_threshold: 20,
            min_fast_threshold: 7,
            features_per_cell: 4.0,
            harris_k: 0.04,
        }
    }
}

impl OrbConfig {
    fn validate(&self) -> Result<(), VisionError> {
        let bad = |name, value: f64, reason| Err(VisionError::InvalidParameter { name, value, reason });
        if self.n_features == 0 {
            return bad("n_features", 0.0, "must be at least 1");
        }
        if !(self.scale_factor.is_finite() && self.scale_factor > 1.0) {
            return bad("scale_factor", f64::from(self.scale_factor), "must be finite and > 1");
        }
        if !(1..=32).contains(&self.n_levels) {
            return bad("n_levels", self.n_levels as f64, "must be in 1..=32");
        }
        if self.fast_threshold == 0 {
            return bad("fast_threshold", 0.0, "must be at least 1");
        }
        if !(self.features_per_cell.is_finite() && self.features_per_cell >= 1.0) {
            return bad("features_per_cell", f64::from(self.features_per_cell), "must be finite and >= 1");
        }
        if !self.harris_k.is_finite() {
            return bad("harris_k", f64::from(self.harris_k), "must be finite");
        }
        Ok(())
    }
}

/// A pyramid level: its pixels and its scale to full resolution.
struct Level<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    scale_x: f32,
    scale_y: f32,
    index: u8,
}

/// A candidate keypoint on a level.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    x: u32,
    y: u32,
    cell: u32,
    score: f32,
}

/// Grid of square cells over the interior of a level.
struct Grid {
    rect: PixelRect,
    side: usize,
    cols: usize,
    rows: usize,
    /// Cell column of each interior column and first cell of each interior row, so that
    /// [`Grid::cell_of`] (once per corner) needs no integer division.
    col_of: Vec<u32>,
    row_start: Vec<u32>,
}

impl Grid {
    fn new(rect: PixelRect, quota: usize, per_cell: f32) -> Self {
        let (w, h) = (rect.x1 - rect.x0, rect.y1 - rect.y0);
        let area = (w * h) as f32;
        let side = ((area * per_cell / quota.max(1) as f32).sqrt() as usize).clamp(8, w.max(h).max(8));
        let cols = w.div_ceil(side);
        Self {
            rect,
            side,
            cols,
            rows: h.div_ceil(side),
            col_of: (0..w).map(|x| (x / side) as u32).collect(),
            row_start: (0..h).map(|y| (y / side * cols) as u32).collect(),
        }
    }

    fn cells(&self) -> usize {
        self.cols * self.rows
    }

    fn cell_of(&self, x: u32, y: u32) -> u32 {
        self.row_start[y as usize - self.rect.y0] + self.col_of[x as usize - self.rect.x0]
    }

    fn cell_rect(&self, cell: usize) -> PixelRect {
        let (cx, cy) = (cell % self.cols, cell / self.cols);
        let x0 = self.rect.x0 + cx * self.side;
        let y0 = self.rect.y0 + cy * self.side;
        PixelRect { x0, y0, x1: (x0 + self.side).min(self.rect.x1), y1: (y0 + self.side).min(self.rect.y1) }
    }
}

/// The ranking of candidates: higher score first, ties by raster order (a total order, so the
/// selection does not depend on how a sort breaks ties).
fn rank_order(a: &Candidate, b: &Candidate) -> std::cmp::Ordering {
    b.score.total_cmp(&a.score).then((a.y, a.x).cmp(&(b.y, b.x)))
}

/// Keeps `n` candidates round-robin over cells: all cells' best first, then all second bests…;
/// within one round, better ranked first ([`rank_order`]). Only the ranks the `n` reach are
/// sorted in each cell (a selection, then a sort of that prefix), not whole cells.
fn distribute(cands: Vec<Candidate>, cells: usize, n: usize) -> Vec<Candidate> {
    if cands.len() <= n {
        return cands;
    }
    let mut starts = vec![0usize; cells + 1];
    for c in &cands {
        starts[c.cell as usize + 1] += 1;
    }
    for i in 0..cells {
        starts[i + 1] += starts[i];
    }
    let mut cursor = starts.clone();
    let mut bucketed = cands.clone();
    for c in cands {
        let slot = &mut cursor[c.cell as usize];
        bucketed[*slot] = c;
        *slot += 1;
    }
    // Ranks taken: rank r holds one candidate of every cell with more than r; add ranks
    // until they hold `n` (the last one possibly in part).
    let mut cells_by_len: Vec<usize> = (0..cells).map(|c| starts[c + 1] - starts[c]).collect();
    cells_by_len.sort_unstable();
    let (mut ranks, mut taken, mut shorter) = (0usize, 0usize, 0usize);
    while taken < n {
        while shorter < cells && cells_by_len[shorter] <= ranks {
            shorter += 1;
        }
        taken += cells - shorter;
        ranks += 1;
    }
    // Per cell: its best `ranks`, sorted best first.
    let mut lens = vec![0usize; cells];
    for (cell, len) in lens.iter_mut().enumerate() {
        let bucket = &mut bucketed[starts[cell]..starts[cell + 1]];
        if bucket.len() > ranks {
            bucket.select_nth_unstable_by(ranks, rank_order);
        }
        let keep = bucket.len().min(ranks);
        bucket[..keep].sort_unstable_by(rank_order);
        *len = keep;
    }
    let mut out = Vec::with_capacity(n);
    let mut tier = Vec::new();
    for rank in 0..ranks {
        tier.clear();
        tier.extend((0..cells).filter(|&c| rank < lens[c]).map(|c| bucketed[starts[c] + rank]));
        let room = n - out.len();
        if tier.len() > room {
            tier.sort_unstable_by(rank_order);
            tier.truncate(room);
        }
        out.extend_from_slice(&tier);
    }
    out
}

/// Buffers of one pyramid level, kept by [`OrbDetector`] between calls.
#[derive(Debug, Default)]
struct LevelScratch {
    /// FAST score map of the level (all zero between uses).
    scores: Vec<u8>,
    corners: Vec<Corner>,
    /// The level's keypoints and descriptors.
    out: Vec<(KeyPoint, Descriptor)>,
}

/// Detects and describes keypoints on one level into `scratch.out`, with `kernel`'s code.
fn process_level(level: &Level<'_>, quota: usize, config: &OrbConfig, kernel: Kernel, scratch: &mut LevelScratch) {
    let (w, h) = (level.width, level.height);
    scratch.out.clear();
    let interior = PixelRect { x0: EDGE, y0: EDGE, x1: w - EDGE, y1: h - EDGE };
    let scores = &mut scratch.scores;
    scores.clear();
    scores.resize(w * h, 0);
    let corners = &mut scratch.corners;
    corners.clear();
    fast::detect(level.data, w, interior, config.fast_threshold, scores, corners, kernel);
    let grid = Grid::new(interior, quota, config.features_per_cell);
    if config.min_fast_threshold > 0 && config.min_fast_threshold < config.fast_threshold {
        let mut filled = vec![false; grid.cells()];
        for c in corners.iter() {
            filled[grid.cell_of(c.x, c.y) as usize] = true;
        }
        for (cell, _) in filled.iter().enumerate().filter(|(_, f)| !**f) {
            fast::detect(level.data, w, grid.cell_rect(cell), config.min_fast_threshold, scores, corners, kernel);
        }
    }
    let candidates: Vec<Candidate> = corners
        .iter()
        .map(|c| Candidate { x: c.x, y: c.y, cell: grid.cell_of(c.x, c.y), score: f32::from(c.score) })
        .collect();
    let mut candidates = distribute(candidates, grid.cells(), 2 * quota);
    for c in candidates.iter_mut() {
        c.score = harris_response(level.data, w, c.x as usize, c.y as usize, config.harris_k);
    }
    let mut chosen = distribute(candidates, grid.cells(), quota);
    // Raster order, so that neighbouring keypoints' patches share cache lines.
    chosen.sort_unstable_by_key(|c| (c.y, c.x));
    describe_level(level, &chosen, &mut scratch.out, kernel);
}

/// A reusable ORB detector: the same results as [`detect_and_compute`], but the pyramid,
/// score maps and per-level buffers are kept between calls, which saves their allocation,
/// page faults and zeroing when frames of one size come in a stream.
#[derive(Debug)]
pub struct OrbDetector {
    config: OrbConfig,
    /// The SIMD level of the pyramid, FAST and BRIEF code ([`OrbDetector::with_kernel`]).
    kernel: Kernel,
    planes: Vec<Vec<u8>>,
    resize: ResizeScratch,
    levels: Vec<LevelScratch>,
}

impl OrbDetector {
    /// A detector with `config`.
    ///
    /// Errors: [`VisionError::InvalidParameter`] for a bad config.
    pub fn new(config: OrbConfig) -> Result<Self, VisionError> {
        config.validate()?;
        Ok(Self::unchecked(config))
    }

    fn unchecked(config: OrbConfig) -> Self {
        Self {
            config,
            kernel: default_kernel(),
            planes: Vec::new(),
            resize: ResizeScratch::default(),
            levels: Vec::new(),
        }
    }

    /// Runs the pyramid, FAST and BRIEF with `kernel`'s code (or the highest level below it
    /// that the CPU supports, [`Kernel::or_below`]) instead of [`default_kernel`]'s: the same
    /// features for every kernel.
    pub fn with_kernel(mut self, kernel: Kernel) -> Self {
        self.kernel = kernel;
        self
    }

    /// The configuration.
    pub fn config(&self) -> &OrbConfig {
        &self.config
    }

    /// The kernel asked for.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// [`detect_and_compute`] with this detector's config and buffers.
    ///
    /// Errors: as [`detect_and_compute`].
    pub fn detect_and_compute(&mut self, image: &GrayImage) -> Result<Features, VisionError> {
        let (width, height) = image.dimensions();
        ensure_not_empty(width, height)?;
        self.run(image)
    }

    fn run(&mut self, image: &GrayImage) -> Result<Features, VisionError> {
        let (config, kernel) = (&self.config, self.kernel);
        let (width, height) = image.dimensions();
        if width < MIN_IMAGE_SIDE || height < MIN_IMAGE_SIDE {
            return Err(VisionError::ImageTooSmall {
                width,
                height,
                min_width: MIN_IMAGE_SIDE,
                min_height: MIN_IMAGE_SIDE,
            });
        }
        // Level sizes; stop at the first level too small to hold a keypoint.
        let mut sizes = vec![(width as usize, height as usize)];
        for k in 1..config.n_levels {
            let s = f64::from(config.scale_factor).powi(k as i32);
            let lw = (f64::from(width) / s).round() as usize;
            let lh = (f64::from(height) / s).round() as usize;
            if lw < MIN_IMAGE_SIDE as usize || lh < MIN_IMAGE_SIDE as usize {
                break;
            }
            sizes.push((lw, lh));
        }
        // Quotas in geometric progression, the remainder to the coarsest level (OpenCV).
        let levels = sizes.len();
        let f = 1.0 / f64::from(config.scale_factor);
        let first = config.n_features as f64 * (1.0 - f) / (1.0 - f.powi(levels as i32));
        let mut quotas: Vec<usize> = (0..levels).map(|k| (first * f.powi(k as i32)).round() as usize).collect();
        let assigned: usize = quotas[..levels - 1].iter().sum();
        quotas[levels - 1] = config.n_features.saturating_sub(assigned);

        self.planes.resize_with(levels - 1, Vec::new);
        for k in 1..levels {
            let (pw, ph) = sizes[k - 1];
            let (lw, lh) = sizes[k];
            let (done, rest) = self.planes.split_at_mut(k - 1);
            let prev: &[u8] = if k == 1 { image.as_raw() } else { &done[k - 2] };
            pyramid::downscale_into(prev, pw, ph, lw, lh, &mut rest[0], &mut self.resize, kernel);
        }
        let views: Vec<Level<'_>> = sizes
            .iter()
            .enumerate()
            .map(|(k, &(lw, lh))| Level {
                data: if k == 0 { image.as_raw() } else { &self.planes[k - 1] },
                width: lw,
                height: lh,
                scale_x: width as f32 / lw as f32,
                scale_y: height as f32 / lh as f32,
                index: k as u8,
            })
            .collect();
        self.levels.resize_with(levels, LevelScratch::default);
        views
            .par_iter()
            .zip(quotas.par_iter())
            .zip(self.levels[..levels].par_iter_mut())
            .for_each(|((level, &quota), scratch)| process_level(level, quota, config, kernel, scratch));
        let per_level = &self.levels[..levels];
        let total: usize = per_level.iter().map(|l| l.out.len()).sum();
        if total == 0 {
            return Err(VisionError::NoFeatures { width, height, fast_threshold: config.fast_threshold });
        }
        let mut features =
            Features { keypoints: Vec::with_capacity(total), descriptors: Vec::with_capacity(total), width, height };
        for &(kp, desc) in per_level.iter().flat_map(|l| &l.out) {
            features.keypoints.push(kp);
            features.descriptors.push(desc);
        }
        Ok(features)
    }
}

/// ORB: detects up to [`OrbConfig::n_features`] keypoints on an 8-bit gray image and computes
/// their steered BRIEF descriptors.
///
/// Runs an [`OrbDetector`] kept per thread, so that the buffers of the largest image seen on
/// the thread (about 11 MB for 1920x1080) are reused by the next call instead of being
/// allocated, page-faulted and zeroed again (a sixth of the time at 1080p). The results are
/// those of a fresh detector.
///
/// Errors: [`VisionError::EmptyImage`]; [`VisionError::ImageTooSmall`] below
/// [`MIN_IMAGE_SIDE`] (the 31 px patch plus its margin); [`VisionError::InvalidParameter`] for a
/// bad config; [`VisionError::NoFeatures`] when no corner passes (e.g. a uniform image).
pub fn detect_and_compute(image: &GrayImage, config: &OrbConfig) -> Result<Features, VisionError> {
    thread_local! {
        static DETECTOR: std::cell::RefCell<Option<OrbDetector>> = const { std::cell::RefCell::new(None) };
    }
    let (width, height) = image.dimensions();
    ensure_not_empty(width, height)?;
    config.validate()?;
    DETECTOR.with(|cell| match cell.try_borrow_mut() {
        Ok(mut slot) => {
            let detector = slot.get_or_insert_with(|| OrbDetector::unchecked(*config));
            detector.config = *config;
            detector.run(image)
        }
        // A call made while this thread's detector is busy (a rayon worker that picked up
        // another job while waiting inside `run`) gets its own.
        Err(_) => OrbDetector::unchecked(*config).run(image),
    })
}

#[cfg(test)]
mod tests;
