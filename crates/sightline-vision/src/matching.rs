//! Brute-force Hamming matching of binary descriptors (OpenCV `BFMatcher(NORM_HAMMING)` with
//! `knnMatch(k = 2)`), with Lowe's ratio test (Lowe, IJCV 2004, §7.1) and an optional
//! cross-check (mutual nearest neighbours, OpenCV's `crossCheck`). Queries run in parallel with
//! rayon. The nearest-two scan is module `blocks`: eight train descriptors per AVX-512 `vpopcntq`
//! step where the CPU has it, else AVX-512BW or AVX2 nibble counts, else scalar hardware
//! `popcnt` (the default x86-64 target has no `popcnt`; its software fallback took 2.1x as
//! long, BENCH_NOTES.md). Which runs is a [`Kernel`]: [`default_kernel`] unless given
//! ([`match_descriptors_with`], [`OrientationIndex::with_kernel`]); all give the same matches.
//!
//! Against an [`OrientationIndex`] with groups (copies of one feature in several references,
//! such as text printed at the same place on several marks), the ratio test also compares the
//! nearest with the nearest of another group, where the plain test fails on a copy; a match
//! that passes only so is flagged `shared`. Not in OpenCV: its ratio test has no notion of
//! copies, and rejects every feature printed on two references.

#[allow(unsafe_code)]
mod blocks;

use crate::VisionError;
use crate::features::{Descriptor, KeyPoint};
use crate::kernel::{Kernel, default_kernel};
use blocks::DescriptorBlocks;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Hamming distance between two descriptors, in bits (0..=256).
#[inline]
pub fn hamming(a: &Descriptor, b: &Descriptor) -> u32 {
    (a[0] ^ b[0]).count_ones() + (a[1] ^ b[1]).count_ones() + (a[2] ^ b[2]).count_ones() + (a[3] ^ b[3]).count_ones()
}

/// A tentative correspondence between `query[query]` and `train[train]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Match {
    /// Index into the query descriptors.
    pub query: usize,
    /// Index into the train descriptors.
    pub train: usize,
    /// Hamming distance to the nearest train descriptor.
    pub distance: u32,
    /// Hamming distance to the second nearest (257 when there is only one train descriptor);
    /// for a `shared` match, to the nearest of another group.
    pub second_distance: u32,
    /// Passed only the grouped ratio test ([`OrientationIndex::with_groups`]): the train
    /// descriptor is one of a feature's copies, and the plain test rejected the query.
    pub shared: bool,
}

/// Parameters of [`match_descriptors`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MatchConfig {
    /// Lowe ratio: keep a match when `distance < ratio · second_distance`; `None` keeps all.
    pub ratio: Option<f32>,
    /// Keep only mutual nearest neighbours.
    pub cross_check: bool,
    /// Reject matches farther than this many bits.
    pub max_distance: u32,
}

impl Default for MatchConfig {
    fn default() -> Self {
        Self { ratio: Some(0.75), cross_check: false, max_distance: 256 }
    }
}

/// Matches every query descriptor to its nearest train descriptor and filters by the ratio
/// test, the distance limit and (optionally) the cross-check. Output is sorted by query index.
///
/// Errors: [`VisionError::EmptyFeatureSet`] when either side is empty;
/// [`VisionError::InvalidParameter`] for a ratio outside `(0, 1]`.
pub fn match_descriptors(
    query: &[Descriptor],
    train: &[Descriptor],
    config: &MatchConfig,
) -> Result<Vec<Match>, VisionError> {
    match_descriptors_with(query, train, config, default_kernel())
}

/// [`match_descriptors`] scanning with `kernel` (or the highest level below it that the CPU
/// supports, [`Kernel::or_below`]): the same matches for every kernel.
///
/// Errors: as [`match_descriptors`].
pub fn match_descriptors_with(
    query: &[Descriptor],
    train: &[Descriptor],
    config: &MatchConfig,
    kernel: Kernel,
) -> Result<Vec<Match>, VisionError> {
    if query.is_empty() {
        return Err(VisionError::EmptyFeatureSet { which: "query" });
    }
    if train.is_empty() {
        return Err(VisionError::EmptyFeatureSet { which: "train" });
    }
    check_ratio(config)?;
    let reverse: Option<Vec<usize>> = config.cross_check.then(|| {
        let query = DescriptorBlocks::new(query);
        train.par_iter().map(|t| query.best_two(t, kernel).0).collect()
    });
    let train = DescriptorBlocks::new(train);
    let matches = query
        .par_iter()
        .enumerate()
        .filter_map(|(qi, q)| {
            let (ti, best, second) = train.best_two(q, kernel);
            if let Some(rev) = &reverse
                && rev[ti] != qi
            {
                return None;
            }
            accept(config, qi, ti, best, second)
        })
        .collect();
    Ok(matches)
}

/// Which train descriptors a query may meet in [`match_by_orientation`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KeypointBound {
    /// Largest rotation between the images, radians.
    pub max_rotation_rad: f32,
    /// Only keypoints of the same pyramid level meet (the images have the same scale).
    pub same_level: bool,
}

/// Train descriptors grouped by keypoint orientation (and pyramid level), so that a query is
/// compared only with those whose orientation lies within a bound of its own. Under a known
/// bound on the rotation between the two images (marks seen upright in a top view, at the
/// scale they were taught) this skips most of the scan, and the ratio test runs among the
/// candidates that could be the same point.
#[derive(Debug, Clone)]
pub struct OrientationIndex {
    bound: KeypointBound,
    /// Angle bins per level.
    angle_bins: usize,
    /// Bin width, radians (at least the rotation bound).
    bin_width: f32,
    /// Train indices, bin by bin.
    order: Vec<usize>,
    /// Bin `b` holds `descriptors[order[i]]` for `i` in `starts[b]..starts[b + 1]`; bins are
    /// level-major.
    starts: Vec<usize>,
    /// Each bin's descriptors, for the scan.
    bins: Vec<DescriptorBlocks>,
    /// The train descriptors in bin order (`descriptors[order[i]]`), for the grouped rescan.
    by_bin: Vec<Descriptor>,
    /// With [`OrientationIndex::with_groups`]: the copies of each.
    groups: Option<Groups>,
    /// The scan kernel ([`OrientationIndex::with_kernel`]).
    kernel: Kernel,
}

impl OrientationIndex {
    /// Indexes `descriptors` by their `keypoints`' orientation (and level) for `bound`.
    ///
    /// Errors: [`VisionError::InvalidParameter`] for a rotation bound that is not positive and
    /// finite or a length mismatch.
    pub fn new(descriptors: &[Descriptor], keypoints: &[KeyPoint], bound: KeypointBound) -> Result<Self, VisionError> {
        let max_rotation_rad = bound.max_rotation_rad;
        if !(max_rotation_rad.is_finite() && max_rotation_rad > 0.0) {
            return Err(VisionError::InvalidParameter {
                name: "max_rotation_rad",
                value: f64::from(max_rotation_rad),
                reason: "must be positive and finite",
            });
        }
        if descriptors.len() != keypoints.len() {
            return Err(VisionError::InvalidParameter {
                name: "keypoints",
                value: keypoints.len() as f64,
                reason: "need one keypoint per descriptor",
            });
        }
        // Fewer than three bins cannot exclude anything: one bin holding everything.
        let tau = std::f32::consts::TAU;
        let angle_bins = ((tau / max_rotation_rad).floor() as usize).max(1);
        let angle_bins = if angle_bins < 3 { 1 } else { angle_bins };
        let levels =
            if bound.same_level { keypoints.iter().map(|k| usize::from(k.level) + 1).max().unwrap_or(1) } else { 1 };
        let mut index = Self {
            bound,
            angle_bins,
            bin_width: tau / angle_bins as f32,
            order: (0..descriptors.len()).collect(),
            starts: vec![0usize; levels * angle_bins + 1],
            bins: Vec::new(),
            by_bin: Vec::new(),
            groups: None,
            kernel: default_kernel(),
        };
        let bins: Vec<usize> = keypoints.iter().map(|k| index.bin_of(k)).collect();
        index.order.sort_by_key(|&i| bins[i]);
        for &b in &bins {
            index.starts[b + 1] += 1;
        }
        for b in 0..levels * angle_bins {
            index.starts[b + 1] += index.starts[b];
        }
        let sorted: Vec<Descriptor> = index.order.iter().map(|&i| descriptors[i]).collect();
        index.bins = index.starts.windows(2).map(|r| DescriptorBlocks::new(&sorted[r[0]..r[1]])).collect();
        index.by_bin = sorted;
        Ok(index)
    }

    /// Gives each train descriptor a group (`groups[i]` for train `i`): copies of one feature
    /// in several references. The ratio test then compares the nearest with the nearest of
    /// another group, and a query that passes only so is matched to every descriptor of the
    /// nearest's group that passes ([`match_by_orientation`]).
    ///
    /// Errors: [`VisionError::InvalidParameter`] for a length mismatch.
    pub fn with_groups(mut self, groups: Vec<u32>) -> Result<Self, VisionError> {
        if groups.len() != self.order.len() {
            return Err(VisionError::InvalidParameter {
                name: "groups",
                value: groups.len() as f64,
                reason: "need one group per train descriptor",
            });
        }
        let of: Vec<u32> = self.order.iter().map(|&i| groups[i]).collect();
        let mut members: Vec<usize> = (0..of.len()).collect();
        members.sort_by_key(|&i| (of[i], i));
        let mut range = vec![(0u32, 0u32); of.len()];
        let mut start = 0;
        while start < members.len() {
            let group = of[members[start]];
            let end = start + members[start..].iter().take_while(|&&i| of[i] == group).count();
            for &i in &members[start..end] {
                range[i] = (start as u32, end as u32);
            }
            start = end;
        }
        for (bin, r) in self.bins.iter_mut().zip(self.starts.windows(2)) {
            bin.set_groups(&of[r[0]..r[1]]);
        }
        self.groups = Some(Groups { of, members, range });
        Ok(self)
    }

    /// Scans with `kernel` (or the highest level below it that the CPU supports) instead of
    /// [`default_kernel`]: the same matches for every kernel.
    pub fn with_kernel(mut self, kernel: Kernel) -> Self {
        self.kernel = kernel;
        self
    }

    /// The scan kernel asked for.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    fn angle_bin(&self, angle: f32) -> usize {
        ((angle.rem_euclid(std::f32::consts::TAU) / self.bin_width) as usize).min(self.angle_bins - 1)
    }

    fn level_base(&self, level: u8) -> Option<usize> {
        if !self.bound.same_level {
            return Some(0);
        }
        let base = usize::from(level) * self.angle_bins;
        (base < self.starts.len() - 1).then_some(base)
    }

    fn bin_of(&self, k: &KeyPoint) -> usize {
        self.level_base(k.level).unwrap_or(0) + self.angle_bin(k.angle)
    }

    /// The bins a query at keypoint `k` meets: its own and its two neighbours (one bin when
    /// there is only one), none when its level has no bins. No allocation: this runs once per
    /// scene keypoint.
    fn bins_near(&self, k: &KeyPoint) -> impl Iterator<Item = usize> {
        let base = self.level_base(k.level);
        let (n, own) = (self.angle_bins, self.angle_bin(k.angle));
        let neighbours = [(own + n - 1) % n, own, (own + 1) % n];
        let count = if base.is_none() {
            0
        } else if n == 1 {
            1
        } else {
            3
        };
        neighbours.into_iter().take(count).map(move |a| base.unwrap_or(0) + a)
    }

    /// Whether query `q` at keypoint `k` could be matched (by [`match_by_orientation`] with
    /// `config`) to one of these descriptors when they are part of a larger index, with the same
    /// bound and the same groups: the larger index's nearest two can only be nearer. A
    /// necessary test, cheap on a small index: within the limit, and the nearest passes the
    /// ratio test against the nearest here of another group.
    pub fn could_match(&self, q: &Descriptor, k: &KeyPoint, config: &MatchConfig) -> bool {
        let (nearest, best, second) = self.best_two(q, k);
        if best > config.max_distance {
            return false;
        }
        let Some(ratio) = config.ratio else { return true };
        let passes = |second: u32| (best as f32) < ratio * second.min(257) as f32;
        passes(second)
            || (self.copy_may_be_second((q, k), nearest, second) && passes(self.nearest_of_other_group(q, k, nearest)))
    }

    /// Nearest and second-nearest train descriptor among those near keypoint `k`:
    /// `(bin-order index, best, second)`; `best` is `u32::MAX` when there is none.
    fn best_two(&self, q: &Descriptor, k: &KeyPoint) -> (usize, u32, u32) {
        let (mut best_i, mut best, mut second) = (0usize, u32::MAX, u32::MAX);
        for b in self.bins_near(k) {
            if self.bins[b].len() == 0 {
                continue;
            }
            let (i, d1, d2) = self.bins[b].best_two(q, self.kernel);
            if d1 < best {
                second = best.min(d2);
                best = d1;
                best_i = self.starts[b] + i;
            } else {
                second = second.min(d1);
            }
        }
        (best_i, best, second)
    }

    /// The bin-order ranges a query at keypoint `k` meets (empty ones where it meets fewer).
    fn near_ranges(&self, k: &KeyPoint) -> [std::ops::Range<usize>; 3] {
        let mut ranges = [0..0, 0..0, 0..0];
        for (r, b) in ranges.iter_mut().zip(self.bins_near(k)) {
            *r = self.starts[b]..self.starts[b + 1];
        }
        ranges
    }

    /// Whether a copy of bin-order index `nearest` (another descriptor of its group) near
    /// keypoint `k` is at most `second` from `q`: only then may the second nearest be a copy.
    fn copy_may_be_second(&self, (q, k): (&Descriptor, &KeyPoint), nearest: usize, second: u32) -> bool {
        let Some(groups) = &self.groups else { return false };
        let ranges = self.near_ranges(k);
        groups
            .copies_of(nearest)
            .iter()
            .any(|&i| i != nearest && ranges.iter().any(|r| r.contains(&i)) && hamming(q, &self.by_bin[i]) <= second)
    }

    /// Distance from `q` at keypoint `k` to the nearest descriptor near `k` outside the group of
    /// bin-order index `nearest`; `u32::MAX` when none (or without groups).
    fn nearest_of_other_group(&self, q: &Descriptor, k: &KeyPoint, nearest: usize) -> u32 {
        let Some(groups) = &self.groups else { return u32::MAX };
        let group = groups.of[nearest];
        self.bins_near(k).map(|b| self.bins[b].nearest_outside(q, group, self.kernel)).min().unwrap_or(u32::MAX)
    }

    /// The grouped ratio test for query `query` (descriptor `q` at keypoint `k`) whose plain
    /// one failed on `second`: when a copy of the nearest (bin-order index `nearest`) may be
    /// that second, the matches to the copies near `k` that are nearer than `ratio` times the
    /// nearest descriptor of any other group. Rare: most queries' second is no copy, and those
    /// cost a look at the copies alone.
    fn group_passing(
        &self,
        (query, q, k): (usize, &Descriptor, &KeyPoint),
        nearest: usize,
        second: u32,
        config: &MatchConfig,
    ) -> Vec<Match> {
        let (Some(groups), Some(ratio)) = (&self.groups, config.ratio) else { return Vec::new() };
        if !self.copy_may_be_second((q, k), nearest, second) {
            return Vec::new();
        }
        let second = self.nearest_of_other_group(q, k, nearest).min(257);
        let ranges = self.near_ranges(k);
        groups
            .copies_of(nearest)
            .iter()
            .filter(|&&i| ranges.iter().any(|r| r.contains(&i)))
            .filter_map(|&i| {
                let distance = hamming(q, &self.by_bin[i]);
                (distance <= config.max_distance && (distance as f32) < ratio * second as f32).then(|| Match {
                    query,
                    train: self.order[i],
                    distance,
                    second_distance: second,
                    shared: true,
                })
            })
            .collect()
    }
}

/// The groups of an [`OrientationIndex`], in bin-order indices: `members[range[i].0..range[i].1]`
/// is the group of `i` (itself included), `of[i]` its id.
#[derive(Debug, Clone)]
struct Groups {
    of: Vec<u32>,
    members: Vec<usize>,
    range: Vec<(u32, u32)>,
}

impl Groups {
    fn copies_of(&self, i: usize) -> &[usize] {
        let (a, b) = self.range[i];
        &self.members[a as usize..b as usize]
    }
}

/// [`match_descriptors`] against an [`OrientationIndex`]: each query (with its keypoint in
/// `query_keypoints`) meets only train descriptors within the index's bound.
/// Cross-check is not offered here.
///
/// Errors: as [`match_descriptors`]; [`VisionError::InvalidParameter`] for `cross_check` or a
/// length mismatch.
pub fn match_by_orientation(
    query: &[Descriptor],
    query_keypoints: &[KeyPoint],
    index: &OrientationIndex,
    config: &MatchConfig,
) -> Result<Vec<Match>, VisionError> {
    if query.is_empty() {
        return Err(VisionError::EmptyFeatureSet { which: "query" });
    }
    if index.order.is_empty() {
        return Err(VisionError::EmptyFeatureSet { which: "train" });
    }
    if query.len() != query_keypoints.len() {
        return Err(VisionError::InvalidParameter {
            name: "query_keypoints",
            value: query_keypoints.len() as f64,
            reason: "need one keypoint per query descriptor",
        });
    }
    if config.cross_check {
        return Err(VisionError::InvalidParameter {
            name: "cross_check",
            value: 1.0,
            reason: "not offered with an orientation index",
        });
    }
    check_ratio(config)?;
    Ok(query
        .par_iter()
        .zip(query_keypoints.par_iter())
        .enumerate()
        .flat_map_iter(|(qi, (q, k))| {
            let (i, best, second) = index.best_two(q, k);
            let plain = accept(config, qi, index.order.get(i).copied().unwrap_or(0), best, second);
            // Only where the plain test fails can the grouped one add (its second is farther).
            let grouped = if plain.is_none() && best <= config.max_distance {
                index.group_passing((qi, q, k), i, second, config)
            } else {
                Vec::new()
            };
            plain.into_iter().chain(grouped)
        })
        .collect())
}

/// Fails for a ratio outside `(0, 1]`.
fn check_ratio(config: &MatchConfig) -> Result<(), VisionError> {
    if let Some(r) = config.ratio
        && !(r > 0.0 && r <= 1.0)
    {
        return Err(VisionError::InvalidParameter { name: "ratio", value: f64::from(r), reason: "must be in (0, 1]" });
    }
    Ok(())
}

/// The distance limit and the ratio test on one query's nearest two.
fn accept(config: &MatchConfig, query: usize, train: usize, best: u32, second: u32) -> Option<Match> {
    let second = second.min(257);
    if best > config.max_distance {
        return None;
    }
    if let Some(r) = config.ratio
        && (best as f32) >= r * second as f32
    {
        return None;
    }
    Some(Match { query, train, distance: best, second_distance: second, shared: false })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn desc(seed: u64) -> Descriptor {
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        std::array::from_fn(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        })
    }

    /// 100 queries: `train[stride · k]` with `bits` bits flipped (bit `b` at position
    /// `b · step mod 64` of word `b mod 4`), so each lies exactly `bits` from its source.
    fn perturbed_copies(train: &[Descriptor], stride: usize, bits: usize, step: usize) -> Vec<Descriptor> {
        (0..100)
            .map(|k| {
                let mut d = train[stride * k];
                for bit in 0..bits {
                    d[bit % 4] ^= 1 << (bit * step % 64);
                }
                d
            })
            .collect()
    }

    #[test]
    fn orientation_index_agrees_with_brute_force_within_the_bound() {
        let train: Vec<Descriptor> = (0..400).map(desc).collect();
        let keypoint = |angle: f32, level: u8| KeyPoint { x: 0.0, y: 0.0, angle, response: 1.0, level, size: 31.0 };
        let train_keypoints: Vec<KeyPoint> =
            (0..400).map(|i| keypoint((i as f32 * 0.61).rem_euclid(6.2) - 3.1, (i % 3) as u8)).collect();
        let bound = KeypointBound { max_rotation_rad: 30f32.to_radians(), same_level: true };
        let index = OrientationIndex::new(&train, &train_keypoints, bound).expect("index");
        // Queries: copies of train[k] with 12 bits flipped, seen rotated by up to ±25°.
        let query = perturbed_copies(&train, 4, 12, 5);
        let rotated = |k: usize, extra: f32| {
            let t = train_keypoints[4 * k];
            keypoint(t.angle + ((k as f32 / 99.0) * 50.0 - 25.0).to_radians() + extra, t.level)
        };
        let query_keypoints: Vec<KeyPoint> = (0..100).map(|k| rotated(k, 0.0)).collect();
        let config = MatchConfig::default();
        let by_orientation = match_by_orientation(&query, &query_keypoints, &index, &config).expect("match");
        let brute = match_descriptors(&query, &train, &config).expect("match");
        assert_eq!(by_orientation.len(), 100);
        for (a, b) in by_orientation.iter().zip(&brute) {
            assert_eq!((a.query, a.train, a.distance), (b.query, b.train, b.distance));
            assert_eq!(a.train, 4 * a.query);
        }
        // Rotated by 180°, or on another pyramid level, a query finds nothing of its own.
        let flipped: Vec<KeyPoint> = (0..100).map(|k| rotated(k, std::f32::consts::PI)).collect();
        let far = match_by_orientation(&query, &flipped, &index, &config).expect("match");
        assert!(far.iter().all(|m| m.train != 4 * m.query));
        let other_level: Vec<KeyPoint> =
            query_keypoints.iter().map(|k| KeyPoint { level: (k.level + 1) % 3, ..*k }).collect();
        let off = match_by_orientation(&query, &other_level, &index, &config).expect("match");
        assert!(off.iter().all(|m| m.train != 4 * m.query));
        let zero = KeypointBound { max_rotation_rad: 0.0, same_level: false };
        assert!(OrientationIndex::new(&train, &train_keypoints, zero).is_err());
        assert!(match_by_orientation(&query, &query_keypoints[..3], &index, &config).is_err());
    }

    /// Train descriptors 0..300 random, 300..350 exact copies of `3k` (k < 50) in the same
    /// group as their original: the plain ratio test rejects a query near a copied descriptor
    /// (nearest and second at one distance), the grouped one matches it to both, and adds
    /// nothing elsewhere.
    #[test]
    fn grouped_ratio_test_looks_past_copies() {
        let mut train: Vec<Descriptor> = (0..300).map(desc).collect();
        let copies: Vec<Descriptor> = (0..50).map(|k| train[3 * k]).collect();
        train.extend(copies);
        let groups: Vec<u32> = (0..350).map(|i| if i < 300 { i } else { 3 * (i - 300) } as u32).collect();
        let keypoint = KeyPoint { x: 0.0, y: 0.0, angle: 0.5, response: 1.0, level: 0, size: 31.0 };
        let keypoints = vec![keypoint; 350];
        let bound = KeypointBound { max_rotation_rad: 30f32.to_radians(), same_level: true };
        let plain = OrientationIndex::new(&train, &keypoints, bound).expect("index");
        let grouped = plain.clone().with_groups(groups).expect("groups");
        let query = perturbed_copies(&train, 3, 10, 7);
        let config = MatchConfig::default();
        let plain = match_by_orientation(&query, &keypoints[..100], &plain, &config).expect("match");
        let grouped = match_by_orientation(&query, &keypoints[..100], &grouped, &config).expect("match");
        assert_eq!(plain.len(), 50);
        assert!(plain.iter().all(|m| m.query >= 50 && m.train == 3 * m.query));
        assert!(plain.iter().all(|m| grouped.contains(m)), "the grouped test drops nothing");
        for k in 0..50 {
            let of_k: Vec<(usize, u32)> =
                grouped.iter().filter(|m| m.query == k).map(|m| (m.train, m.distance)).collect();
            assert_eq!(of_k, vec![(3 * k, 10), (300 + k, 10)], "query {k}");
        }
        assert_eq!(grouped.len(), 150);
        let short = OrientationIndex::new(&train, &keypoints, bound).expect("index").with_groups(vec![0; 3]);
        assert!(short.is_err());
    }

    /// `could_match` on one reference's own index is a necessary test: every match the whole
    /// index gives (plain or shared) to a reference's descriptor passes it on that reference's
    /// index. Four references of 60 descriptors, the last three copying (a few bits flipped)
    /// a third of the first's, in its groups, and the first copying a third of its own (so
    /// that a reference's second nearest may be a copy); queries are the descriptors with 0–39 bits
    /// flipped, at orientations up to 40° off (past the bound) and any level.
    #[test]
    fn could_match_on_a_reference_is_implied_by_every_match_to_it() {
        let (mut shared, mut plain) = (0, 0);
        for seed in 0..20u64 {
            let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
            let mut next = move || {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                s
            };
            let flip = |d: &mut Descriptor, bits: u64, next: &mut dyn FnMut() -> u64| {
                for _ in 0..bits {
                    let b = next() % 256;
                    d[(b / 64) as usize] ^= 1 << (b % 64);
                }
            };
            let (mut train, mut keypoints, mut groups) = (Vec::new(), Vec::new(), Vec::new());
            for mark in 0..4usize {
                for i in 0..60usize {
                    let (d, g) = if mark > 0 && i % 3 == 0 {
                        let mut d: Descriptor = train[i];
                        flip(&mut d, next() % 12, &mut next);
                        (d, i as u32)
                    } else if mark == 0 && i % 3 == 1 {
                        // A copy within the reference itself, as union–find can join.
                        let mut d: Descriptor = train[i - 1];
                        flip(&mut d, next() % 12, &mut next);
                        (d, (i - 1) as u32)
                    } else {
                        (desc(next()), (mark * 60 + i) as u32)
                    };
                    let angle = (next() % 628) as f32 / 100.0;
                    train.push(d);
                    groups.push(g);
                    keypoints.push(KeyPoint {
                        x: 0.0,
                        y: 0.0,
                        angle,
                        response: 1.0,
                        level: (next() % 3) as u8,
                        size: 31.0,
                    });
                }
            }
            let bound = KeypointBound { max_rotation_rad: 30f32.to_radians(), same_level: true };
            let whole = OrientationIndex::new(&train, &keypoints, bound).unwrap().with_groups(groups.clone()).unwrap();
            let own: Vec<OrientationIndex> = (0..4)
                .map(|m| {
                    let r = m * 60..(m + 1) * 60;
                    OrientationIndex::new(&train[r.clone()], &keypoints[r.clone()], bound)
                        .unwrap()
                        .with_groups(groups[r].to_vec())
                        .unwrap()
                })
                .collect();
            let (mut queries, mut query_keypoints) = (Vec::new(), Vec::new());
            for _ in 0..400 {
                let t = (next() % 240) as usize;
                let mut d = train[t];
                flip(&mut d, next() % 40, &mut next);
                let turn = ((next() % 81) as f32 - 40.0).to_radians();
                queries.push(d);
                query_keypoints.push(KeyPoint {
                    angle: keypoints[t].angle + turn,
                    level: (next() % 3) as u8,
                    ..keypoints[t]
                });
            }
            let config = MatchConfig { ratio: Some(0.8), cross_check: false, max_distance: 80 };
            for m in match_by_orientation(&queries, &query_keypoints, &whole, &config).unwrap() {
                let mark = m.train / 60;
                assert!(
                    own[mark].could_match(&queries[m.query], &query_keypoints[m.query], &config),
                    "seed {seed}: {m:?} not foreseen by reference {mark}'s index"
                );
                if m.shared { shared += 1 } else { plain += 1 }
            }
        }
        assert!(shared > 20 && plain > 200, "{shared} shared, {plain} plain matches: the test must see both");
    }

    /// Brute-force (with cross-check) and orientation-index matching (with groups) give the
    /// same matches with every kernel this CPU supports as with the scalar one.
    #[test]
    fn every_kernel_gives_the_scalar_matches() {
        let mut train: Vec<Descriptor> = (0..300).map(desc).collect();
        let copies: Vec<Descriptor> = (0..50).map(|k| train[3 * k]).collect();
        train.extend(copies);
        let groups: Vec<u32> = (0..350).map(|i| if i < 300 { i } else { 3 * (i - 300) } as u32).collect();
        let keypoints: Vec<KeyPoint> = (0..350)
            .map(|i| KeyPoint {
                x: 0.0,
                y: 0.0,
                angle: (i % 300) as f32 * 0.37 % 6.2 - 3.1,
                response: 1.0,
                level: (i % 2) as u8,
                size: 31.0,
            })
            .collect();
        let query = perturbed_copies(&train, 3, 10, 7);
        let query_keypoints: Vec<KeyPoint> = (0..100).map(|k| keypoints[3 * k]).collect();
        let bound = KeypointBound { max_rotation_rad: 30f32.to_radians(), same_level: true };
        let index = OrientationIndex::new(&train, &keypoints, bound).unwrap().with_groups(groups).unwrap();
        let (brute_config, config) =
            (MatchConfig { cross_check: true, ..MatchConfig::default() }, MatchConfig::default());
        let brute = match_descriptors_with(&query, &train, &brute_config, Kernel::Scalar).unwrap();
        let by_orientation =
            match_by_orientation(&query, &query_keypoints, &index.clone().with_kernel(Kernel::Scalar), &config)
                .unwrap();
        assert!(brute.len() >= 40 && by_orientation.iter().any(|m| m.shared), "the test must see matches");
        assert_eq!(match_descriptors(&query, &train, &brute_config).unwrap(), brute);
        for kernel in crate::kernel::available_kernels() {
            assert_eq!(match_descriptors_with(&query, &train, &brute_config, kernel).unwrap(), brute, "{kernel}");
            let index = index.clone().with_kernel(kernel);
            assert_eq!(index.kernel(), kernel);
            assert_eq!(
                match_by_orientation(&query, &query_keypoints, &index, &config).unwrap(),
                by_orientation,
                "{kernel}"
            );
        }
    }

    #[test]
    fn hamming_counts_bits() {
        let a = [0u64; 4];
        let b = [u64::MAX, 1, 0, 1 << 63];
        assert_eq!(hamming(&a, &b), 66);
        assert_eq!(hamming(&b, &b), 0);
    }

    #[test]
    fn finds_perturbed_copies_and_rejects_ambiguous() {
        let train: Vec<Descriptor> = (0..300).map(desc).collect();
        // Queries: copies of train[3k] with 10 bits flipped.
        let query = perturbed_copies(&train, 3, 10, 7);
        let m = match_descriptors(&query, &train, &MatchConfig { cross_check: true, ..MatchConfig::default() })
            .expect("match");
        assert_eq!(m.len(), 100);
        assert!(m.iter().all(|m| m.train == 3 * m.query && m.distance == 10));
        // Two identical train descriptors: the ratio test must reject (distance == second).
        let twins = vec![train[0], train[0]];
        let m = match_descriptors(&query[..1], &twins, &MatchConfig::default()).expect("match");
        assert!(m.is_empty());
        assert_eq!(
            match_descriptors(&[], &train, &MatchConfig::default()),
            Err(VisionError::EmptyFeatureSet { which: "query" })
        );
    }
}
