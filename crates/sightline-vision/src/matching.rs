//! Brute-force Hamming matching of binary descriptors (OpenCV `BFMatcher(NORM_HAMMING)` with
//! `knnMatch(k = 2)`), with Lowe's ratio test (Lowe, IJCV 2004, §7.1) and an optional
//! cross-check (mutual nearest neighbours, OpenCV's `crossCheck`). Queries run in parallel with
//! rayon. Distances use `u64::count_ones`; on x86-64 the scan is compiled a second time with the
//! `popcnt` instruction enabled and chosen at run time: the default x86-64 target has no
//! `popcnt`, and its software fallback took 2.1x as long for 2000x2000 descriptors in a
//! standalone check on this machine (45 vs 21 ms; enabling AVX-512 `vpopcntq` as well gained
//! nothing), see BENCH_NOTES.md.

use crate::VisionError;
use crate::features::Descriptor;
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
    /// Hamming distance to the second nearest (257 when there is only one train descriptor).
    pub second_distance: u32,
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

/// Nearest and second-nearest neighbour of `q` in `train`: `(index, best, second)`.
#[inline(always)]
fn best_two_generic(q: &Descriptor, train: &[Descriptor]) -> (usize, u32, u32) {
    let (mut best_i, mut best, mut second) = (0usize, u32::MAX, u32::MAX);
    for (i, t) in train.iter().enumerate() {
        let d = hamming(q, t);
        if d < best {
            second = best;
            best = d;
            best_i = i;
        } else if d < second {
            second = d;
        }
    }
    (best_i, best, second)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "popcnt")]
fn best_two_popcnt(q: &Descriptor, train: &[Descriptor]) -> (usize, u32, u32) {
    best_two_generic(q, train)
}

/// Nearest and second-nearest neighbour, with hardware popcount where the CPU has it.
fn best_two(q: &Descriptor, train: &[Descriptor]) -> (usize, u32, u32) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("popcnt") {
            // SAFETY: the CPU supports `popcnt`, checked on the line above, which is the only
            // requirement `#[target_feature(enable = "popcnt")]` puts on the caller.
            return unsafe { best_two_popcnt(q, train) };
        }
    }
    best_two_generic(q, train)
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
    if query.is_empty() {
        return Err(VisionError::EmptyFeatureSet { which: "query" });
    }
    if train.is_empty() {
        return Err(VisionError::EmptyFeatureSet { which: "train" });
    }
    if let Some(r) = config.ratio
        && !(r > 0.0 && r <= 1.0)
    {
        return Err(VisionError::InvalidParameter { name: "ratio", value: f64::from(r), reason: "must be in (0, 1]" });
    }
    let reverse: Option<Vec<usize>> =
        config.cross_check.then(|| train.par_iter().map(|t| best_two(t, query).0).collect());
    let matches = query
        .par_iter()
        .enumerate()
        .filter_map(|(qi, q)| {
            let (ti, best, second) = best_two(q, train);
            let second = second.min(257);
            if best > config.max_distance {
                return None;
            }
            if let Some(r) = config.ratio
                && (best as f32) >= r * second as f32
            {
                return None;
            }
            if let Some(rev) = &reverse
                && rev[ti] != qi
            {
                return None;
            }
            Some(Match { query: qi, train: ti, distance: best, second_distance: second })
        })
        .collect();
    Ok(matches)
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
        let query: Vec<Descriptor> = (0..100)
            .map(|k| {
                let mut d = train[3 * k];
                for bit in 0..10 {
                    d[bit % 4] ^= 1 << (bit * 7 % 64);
                }
                d
            })
            .collect();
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
