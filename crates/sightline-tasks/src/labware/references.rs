//! Every taught reference descriptor in one pool for matching (the shared print of
//! [`super::detect`]): the copies of a feature printed at one place on several marks grouped, so
//! that the ratio test looks past them.

use super::catalog::TaughtMark;
use rayon::prelude::*;
use sightline_vision::VisionError;
use sightline_vision::features::{Descriptor, Features, KeyPoint};
use sightline_vision::matching::{
    KeypointBound, Match, MatchConfig, OrientationIndex, hamming, match_by_orientation, match_descriptors,
};
use std::collections::HashMap;

/// Reference keypoints of one size, level and place (within [`PLACE_PX`]) whose descriptors
/// are this close (Hamming bits) are one printed feature shared by several marks (module
/// `detect`).
/// Unrelated patches lie about 128 bits apart.
const SHARED_DISTANCE: u32 = 64;

/// Largest group of shared copies ([`shared_features`]).
const MAX_COPIES: usize = 12;

/// Keypoints this close in the reference (pixels, each axis) are at one place.
const PLACE_PX: f32 = 1.5;

/// Every taught reference descriptor in one list, built once per locator: `owner[i]` is the
/// mark (catalog index) of descriptor `i`, `offsets[m]` where mark `m`'s descriptors start,
/// and, under a rotation bound, an orientation index over them that knows the shared features:
/// marks print their name, type and number digits at the same places, so that a feature there
/// has near copies in several marks, and a plain ratio test over copies rejects every scene
/// feature on the print (a washed-out lid keeps little else). The index's groups join the
/// copies, its ratio test looks past them, and a match then counts for every mark of the
/// group that passes, as evidence not its own ([`Hit::own_inliers`](super::hit::Hit::own_inliers)).
///
/// Under a rotation bound each mark also has an index of its own, which tells cheaply which
/// scene features could match a mark at all ([`ReferencePool::could_match`]).
#[derive(Debug)]
pub(crate) struct ReferencePool {
    descriptors: Vec<Descriptor>,
    pub(super) owner: Vec<usize>,
    pub(super) offsets: Vec<usize>,
    by_orientation: Option<OrientationIndex>,
    by_mark: Vec<OrientationIndex>,
    /// The longest side of any taught reference, px.
    pub(super) largest_side_px: f64,
}

impl ReferencePool {
    pub fn new(marks: &[TaughtMark], bound: Option<KeypointBound>) -> Result<Self, VisionError> {
        let (mut descriptors, mut owner, mut offsets, mut keypoints) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (m, mark) in marks.iter().enumerate() {
            offsets.push(descriptors.len());
            descriptors.extend_from_slice(&mark.descriptors);
            owner.extend(std::iter::repeat_n(m, mark.descriptors.len()));
            keypoints.extend_from_slice(&mark.keypoints);
        }
        let (by_orientation, by_mark) = match bound {
            Some(b) => {
                let size = |i: usize| marks[owner[i]].size_px;
                let groups = shared_features(&descriptors, &keypoints, size);
                let by_mark = marks
                    .iter()
                    .zip(&offsets)
                    .map(|(m, &start)| {
                        let own_groups = groups[start..start + m.descriptors.len()].to_vec();
                        OrientationIndex::new(&m.descriptors, &m.keypoints, b)?.with_groups(own_groups)
                    })
                    .collect::<Result<_, _>>()?;
                (Some(OrientationIndex::new(&descriptors, &keypoints, b)?.with_groups(groups)?), by_mark)
            }
            None => (None, Vec::new()),
        };
        let largest_side_px = marks.iter().map(|m| f64::from(m.size_px[0].max(m.size_px[1]))).fold(0.0, f64::max);
        Ok(Self { descriptors, owner, offsets, by_orientation, by_mark, largest_side_px })
    }

    /// The scene features (indices, ascending) that could match a mark with `wanted[m]`
    /// ([`OrientationIndex::could_match`] on the mark's own index): every match such a mark
    /// gets from the whole pool is on one of them. `None` without per-mark indices (no
    /// rotation bound): then any feature could.
    pub(super) fn could_match(&self, scene: &Features, wanted: &[bool], config: &MatchConfig) -> Option<Vec<usize>> {
        if self.by_mark.is_empty() {
            return None;
        }
        let indexes: Vec<&OrientationIndex> =
            self.by_mark.iter().zip(wanted).filter(|(_, w)| **w).map(|(index, _)| index).collect();
        Some(
            (0..scene.len())
                .into_par_iter()
                .filter(|&q| {
                    let (d, k) = (&scene.descriptors[q], &scene.keypoints[q]);
                    indexes.iter().any(|index| index.could_match(d, k, config))
                })
                .collect(),
        )
    }

    /// Matches of the scene features `queries` (all when `None`) against the whole pool, in
    /// query order: each feature's matches are the same whichever others are matched with it.
    /// None when either side is empty.
    pub(super) fn matches(
        &self,
        scene: &Features,
        queries: Option<&[usize]>,
        config: &MatchConfig,
    ) -> Result<Vec<Match>, VisionError> {
        if scene.is_empty() || self.descriptors.is_empty() {
            return Ok(Vec::new());
        }
        let Some(queries) = queries else {
            return match &self.by_orientation {
                Some(index) => match_by_orientation(&scene.descriptors, &scene.keypoints, index, config),
                None => match_descriptors(&scene.descriptors, &self.descriptors, config),
            };
        };
        if queries.is_empty() {
            return Ok(Vec::new());
        }
        let descriptors: Vec<Descriptor> = queries.iter().map(|&q| scene.descriptors[q]).collect();
        let mut matches = match &self.by_orientation {
            Some(index) => {
                let keypoints: Vec<KeyPoint> = queries.iter().map(|&q| scene.keypoints[q]).collect();
                match_by_orientation(&descriptors, &keypoints, index, config)?
            }
            None => match_descriptors(&descriptors, &self.descriptors, config)?,
        };
        for m in &mut matches {
            m.query = queries[m.query];
        }
        Ok(matches)
    }
}

/// The group of each reference descriptor: descriptors of references of one size (`size(i)`)
/// at one level and place with descriptors within [`SHARED_DISTANCE`] share a group (joined
/// transitively, union–find); a descriptor without copies is a group of its own.
fn shared_features(descriptors: &[Descriptor], keypoints: &[KeyPoint], size: impl Fn(usize) -> [u32; 2]) -> Vec<u32> {
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let mut parent: Vec<usize> = (0..descriptors.len()).collect();
    // Buckets of PLACE_PX cells: copies lie in a cell or its neighbours.
    let cell = |i: usize| {
        let k = keypoints[i];
        (size(i), k.level, (k.x / PLACE_PX).floor() as i64, (k.y / PLACE_PX).floor() as i64)
    };
    let mut buckets: HashMap<([u32; 2], u8, i64, i64), Vec<usize>> = HashMap::new();
    for i in 0..descriptors.len() {
        buckets.entry(cell(i)).or_default().push(i);
    }
    for i in 0..descriptors.len() {
        let (sz, level, cx, cy) = cell(i);
        for (dx, dy) in (-1..=1).flat_map(|dx| (-1..=1).map(move |dy| (dx, dy))) {
            let Some(bucket) = buckets.get(&(sz, level, cx + dx, cy + dy)) else { continue };
            for &j in bucket.iter().filter(|&&j| j > i) {
                let (a, b) = (keypoints[i], keypoints[j]);
                if (a.x - b.x).abs() <= PLACE_PX
                    && (a.y - b.y).abs() <= PLACE_PX
                    && hamming(&descriptors[i], &descriptors[j]) <= SHARED_DISTANCE
                {
                    let (ri, rj) = (root(&mut parent, i), root(&mut parent, j));
                    parent[ri.max(rj)] = ri.min(rj);
                }
            }
        }
    }
    let roots: Vec<usize> = (0..descriptors.len()).map(|i| root(&mut parent, i)).collect();
    let mut size = vec![0usize; descriptors.len()];
    for &r in &roots {
        size[r] += 1;
    }
    // A feature copied more widely (the light frame every lid has) says nothing of which mark
    // it is on, and crediting it to every mark would only feed each mark's RANSAC: such
    // descriptors stay groups of their own.
    roots.iter().enumerate().map(|(i, &r)| if size[r] > MAX_COPIES { i } else { r } as u32).collect()
}
