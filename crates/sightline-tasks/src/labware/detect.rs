//! Recognition: scene keypoints matched against the references of every taught mark (one
//! ratio test over all of them), a seeded RANSAC homography per mark, then the acceptance
//! gates. Several instances of a mark are found by removing an accepted instance's matches and
//! searching again.
//!
//! **Shared print.** The marks of a catalog print their name, type and number digits at the
//! same places ("PLATE" on marks 2, 10 and 18, a "1" on marks 10–19), so a scene feature there
//! has near copies in several references, and the plain ratio test (nearest against second)
//! rejects it. A lid washed out by the lamp keeps little else: mark 16 at P1 of seed 2017's
//! frame 14 under GS_HE_L kept 10 matches and 4 inliers. The copies are grouped
//! ([`ReferencePool`]) and the ratio test also looks past the nearest's group; such a shared
//! match counts for every mark of the group that passes it. A mark is searched first on its
//! plain matches alone, as if nothing were shared; only a mark not found so is searched again
//! with the shared matches, and its hits are then weak. Shared matches are no mark's own
//! evidence: a hit needs `min_own_inliers` inliers matched to that mark alone, and a
//! consensus of shared features alone is set aside as a look-alike's while the search goes on.
//!
//! **One mark asked** (the paper's use). The answer must be the all-marks answer for it, but
//! matching every scene feature against the whole catalog cost most of the frame. A feature can
//! only be matched to a mark if, against that mark's references alone, it is within the
//! distance limit and passes the ratio test (the catalog's second nearest can only be nearer);
//! about one feature in eight does. Those are matched against the whole catalog, which gives
//! the mark asked exactly its matches of a full pass; then every feature around its hits is
//! matched, and every other mark searched there, so that a look-alike still takes its place by
//! overlap ([`search`]).
//!
//! **Weak hits.** In a top view a mark lies parallel to the view, so it is a similarity of its
//! reference (4 degrees of freedom, 2 points a sample) where the homography has 8 (4 points).
//! When no homography gathers `min_inliers` (9), a similarity is tried with
//! `min_similarity_inliers` (5), and its inliers need to span only half the `min_inlier_extent`
//! (a 4-parameter model extrapolates from a compact cluster far better than an 8-parameter one):
//! random matches line up with a 2-point model far less often than with a 4-point one. Under
//! the paper's global equalization a washed-out lid keeps 5–8 homography inliers (seed 2017,
//! GS_HE_L at P1: 11 of 20 lost). A weak hit is not trusted on its inliers: the appearance
//! comparison must then agree over at least half of the mark's cells and allow only half the
//! contradicting cells (`LabwareLocator::localize`). Every hit of that search is weak, however
//! many inliers it has: at seed 7 a look-alike lid gave a 14-inlier similarity where no
//! homography passed, and the normal allowance (6 of 24 cells contradicting) let it through. A
//! similarity from the homography's own fallback (a partly hidden mark) is weak when it passes
//! only on the lower bars. Why 5 inliers: BENCHMARKS.md.

use super::catalog::TaughtMark;
use super::config::{GateConfig, LabwareConfig};
use nalgebra::Point2;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sightline_geometry::{Estimator, RansacConfig, RansacError, RansacFit, ransac};
use sightline_vision::VisionError;
use sightline_vision::features::{Descriptor, Features, KeyPoint};
use sightline_vision::homography::{Correspondence, Homography, QuadCheck, estimate_homography, rectangle_corners};
use sightline_vision::matching::{
    KeypointBound, Match, MatchConfig, OrientationIndex, hamming, match_by_orientation, match_descriptors,
};
use std::collections::HashMap;
use std::fmt;

/// Why a candidate is not a detection. Every variant carries the numbers that decided.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "gate", rename_all = "snake_case")]
pub enum Rejection {
    /// The detection image gave no keypoints.
    NoSceneFeatures {
        /// What the feature stage said.
        message: String,
    },
    /// Too few descriptor matches to try a homography.
    TooFewMatches {
        /// Matches found.
        found: usize,
        /// Matches needed.
        needed: usize,
    },
    /// No homography gathered enough inliers.
    TooFewInliers {
        /// Best consensus found (0 when RANSAC found no model at all).
        found: usize,
        /// Inliers needed.
        needed: usize,
    },
    /// A weak hit (a similarity that passed on lower bars than a homography's) whose
    /// appearance agrees over too few cells.
    TooFewAgreeing {
        /// Cells that agree.
        agreeing: usize,
        /// Cells that must.
        needed: usize,
    },
    /// Too few inliers are features matched to this mark alone: the rest are shared with its
    /// look-alikes (the same name or digits printed at the same place), so the consensus is as
    /// much theirs.
    SharedPrint {
        /// Inliers on this mark's own features.
        own: usize,
        /// Own inliers needed.
        needed: usize,
    },
    /// The projected mark is not a convex quadrilateral (or maps to infinity).
    NotConvex,
    /// The projected mark is mirrored.
    Mirrored,
    /// The projected mark's area is implausible for its size.
    Area {
        /// Projected area over the reference's area.
        ratio: f64,
        /// Smallest accepted.
        min: f64,
        /// Largest accepted.
        max: f64,
    },
    /// The projected mark's aspect ratio differs from the reference's.
    Aspect {
        /// Projected aspect.
        found: f64,
        /// Reference aspect.
        expected: f64,
        /// Largest relative error accepted.
        tolerance: f64,
    },
    /// A corner angle of the projected mark is too far from 90°.
    Skew {
        /// Largest deviation, degrees.
        deg: f64,
        /// Largest accepted, degrees.
        max: f64,
    },
    /// The inliers cover too little of the mark.
    InlierExtent {
        /// Fraction of the width covered.
        width: f64,
        /// Fraction of the height covered.
        height: f64,
        /// Smallest accepted.
        min: f64,
    },
    /// At its measured depth the mark has the wrong physical size.
    PhysicalSize {
        /// Measured width, mm.
        width_mm: f64,
        /// Measured height, mm.
        height_mm: f64,
        /// Catalog width, mm.
        expected_width_mm: f64,
        /// Catalog height, mm.
        expected_height_mm: f64,
        /// Largest relative error accepted.
        tolerance: f64,
    },
    /// Where the mark is seen, it does not look like its reference (module `verify`).
    Appearance {
        /// Cells that correlate with the reference.
        agreeing: usize,
        /// Textured cells that do not, and are not hidden.
        contradicting: usize,
        /// Contradicting cells excused: something nearer than the mark stands there.
        hidden: usize,
        /// Largest fraction of contradicting cells accepted.
        max_fraction: f64,
    },
    /// Another detection with more inliers covers the same place.
    Overlap {
        /// The stronger detection, `kind:id`.
        stronger: String,
        /// Its inliers.
        stronger_inliers: usize,
    },
}

impl fmt::Display for Rejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Rejection::NoSceneFeatures { message } => write!(f, "no keypoints in the detection image ({message})"),
            Rejection::TooFewMatches { found, needed } => {
                write!(f, "{found} descriptor matches, at least {needed} needed")
            }
            Rejection::TooFewInliers { found, needed } => {
                write!(f, "{found} homography inliers, at least {needed} needed")
            }
            Rejection::SharedPrint { own, needed } => write!(
                f,
                "{own} inliers on the mark's own features, at least {needed} needed (the rest are shared with look-alike marks)"
            ),
            Rejection::NotConvex => write!(f, "projected mark is not a convex quadrilateral"),
            Rejection::Mirrored => write!(f, "projected mark is mirrored"),
            Rejection::Area { ratio, min, max } => {
                write!(f, "projected area ratio {ratio:.2} outside [{min:.2}, {max:.2}]")
            }
            Rejection::Aspect { found, expected, tolerance } => write!(
                f,
                "projected aspect {found:.2} vs reference {expected:.2} (error {:.0} % > {:.0} %)",
                100.0 * (found / expected - 1.0).abs(),
                100.0 * tolerance
            ),
            Rejection::Skew { deg, max } => write!(f, "corner skew {deg:.1} deg > {max:.1} deg"),
            Rejection::InlierExtent { width, height, min } => write!(
                f,
                "inliers cover {:.0} % x {:.0} % of the mark, at least {:.0} % needed",
                100.0 * width,
                100.0 * height,
                100.0 * min
            ),
            Rejection::PhysicalSize { width_mm, height_mm, expected_width_mm, expected_height_mm, tolerance } => {
                write!(
                    f,
                    "measured size {width_mm:.1} x {height_mm:.1} mm vs {expected_width_mm:.1} x {expected_height_mm:.1} mm (tolerance {:.0} %)",
                    100.0 * tolerance
                )
            }
            Rejection::TooFewAgreeing { agreeing, needed } => write!(
                f,
                "a weak hit (a similarity on lower bars than a homography's), so at least {needed} cells must agree; {agreeing} do"
            ),
            Rejection::Appearance { agreeing, contradicting, hidden, max_fraction } => write!(
                f,
                "looks unlike its reference: {contradicting} cells contradict, {agreeing} agree ({hidden} hidden excused), at most {:.0} % may contradict",
                100.0 * max_fraction
            ),
            Rejection::Overlap { stronger, stronger_inliers } => {
                write!(f, "overlaps {stronger} with {stronger_inliers} inliers")
            }
        }
    }
}

/// A homography that passed the 2D gates.
#[derive(Debug, Clone)]
pub(crate) struct Hit {
    /// Index of the mark in the catalog.
    pub mark: usize,
    /// Instance number of this mark in the frame (0 first).
    pub instance: usize,
    /// Mark coordinates → detection-image pixels.
    pub homography: Homography,
    pub tentative: usize,
    pub inliers: usize,
    /// Inliers on features matched to this mark alone ([`ReferencePool`]): a consensus of
    /// shared features is as much a look-alike's.
    pub own_inliers: usize,
    pub iterations: usize,
    pub quad: QuadCheck,
    pub extent: [f64; 2],
    /// The model is the similarity fallback, not the full homography.
    pub similarity: bool,
    /// A weak hit (module doc): its appearance must speak for it.
    pub weak: bool,
    /// For a homography hit, the least-squares similarity over its inliers: in a top view a
    /// second start for the realignment when the homography extrapolates from a cluster.
    pub inlier_similarity: Option<Homography>,
}

/// The outcome of the search for one mark: its hits and, when none, the best rejection.
#[derive(Debug, Clone)]
pub(crate) struct MarkSearch {
    pub hits: Vec<Hit>,
    pub rejection: Option<(Rejection, usize)>,
}

/// Reference keypoints of one size, level and place (within [`PLACE_PX`]) whose descriptors
/// are this close (Hamming bits) are one printed feature shared by several marks (module doc).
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
/// group that passes, as evidence not its own ([`Hit::own_inliers`]).
///
/// Under a rotation bound each mark also has an index of its own, which tells cheaply which
/// scene features could match a mark at all ([`ReferencePool::could_match`]).
#[derive(Debug)]
pub(crate) struct ReferencePool {
    descriptors: Vec<Descriptor>,
    owner: Vec<usize>,
    offsets: Vec<usize>,
    by_orientation: Option<OrientationIndex>,
    by_mark: Vec<OrientationIndex>,
    /// The longest side of any taught reference, px.
    largest_side_px: f64,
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
    fn could_match(&self, scene: &Features, wanted: &[bool], config: &MatchConfig) -> Option<Vec<usize>> {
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
    fn matches(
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

/// Matches scene features against every mark of `pool` (the whole catalog) and runs RANSAC +
/// gates for the marks `asked` and every mark that could take an asked mark's place; the
/// result is in `pool`'s order (empty for a mark not searched).
///
/// The ratio test runs over the whole catalog whatever is asked: a scene feature that
/// resembles another taught mark better is evidence for that mark, not for the one asked
/// (without it, mark 3 asked alone was found on the "3" of mark 23). And a look-alike's
/// stronger hit at the same place takes it by overlap (mark 10 asked alone was found on mark
/// 19, which prints a "1" at the same place). When not every mark is asked, only the scene
/// features that could match an asked mark are matched at first ([`ReferencePool::could_match`]),
/// which gives the asked marks exactly the matches of a full pass; then, around each asked hit
/// (grown by the largest reference, so that anything overlapping it lies inside), every
/// feature is matched and every other mark searched on the features there.
pub(crate) fn search(
    pool: &[TaughtMark],
    references: &ReferencePool,
    scene: &Features,
    config: &LabwareConfig,
    similarity_fallback: bool,
    asked: &[bool],
) -> Vec<MarkSearch> {
    let mut out: Vec<MarkSearch> = pool.iter().map(|_| MarkSearch { hits: Vec::new(), rejection: None }).collect();
    let matching = &config.matching;
    let focus = if asked.iter().all(|&a| a) { None } else { references.could_match(scene, asked, matching) };
    let everything = vec![true; pool.len()];
    let first_marks = if focus.is_some() { asked } else { &everything };
    let result = references.matches(scene, focus.as_deref(), matching).and_then(|first| {
        let per_mark = correspondences(pool, references, scene, &first);
        search_marks(&mut out, pool, per_mark, first_marks, config, similarity_fallback);
        let Some(focus) = &focus else { return Ok(()) };
        let around = regions_around(pool, references, out.iter().flat_map(|s| &s.hits));
        if around.is_empty() {
            return Ok(());
        }
        let inside = |q: usize| {
            let k = scene.keypoints[q];
            around
                .iter()
                .any(|[x0, y0, x1, y1]| (*x0..=*x1).contains(&f64::from(k.x)) && (*y0..=*y1).contains(&f64::from(k.y)))
        };
        let mut matched = vec![false; scene.len()];
        for &q in focus {
            matched[q] = true;
        }
        let rest: Vec<usize> = (0..scene.len()).filter(|&q| !matched[q] && inside(q)).collect();
        let mut local = references.matches(scene, Some(&rest), matching)?;
        local.extend(first.iter().filter(|m| inside(m.query)));
        // Query order, as a full pass gives them (a stable sort keeps each feature's own order).
        local.sort_by_key(|m| m.query);
        let others: Vec<bool> = asked.iter().map(|a| !a).collect();
        search_marks(
            &mut out,
            pool,
            correspondences(pool, references, scene, &local),
            &others,
            config,
            similarity_fallback,
        );
        Ok(())
    });
    if let Err(e) = result {
        for s in &mut out {
            *s = MarkSearch {
                hits: Vec::new(),
                rejection: Some((Rejection::NoSceneFeatures { message: e.to_string() }, 0)),
            };
        }
    }
    out
}

/// Boxes `[x0, y0, x1, y1]` (detection pixels) around `hits`, each grown on every side by the
/// longest reference of the pool at the hit's scale: a hit that overlaps one lies inside.
fn regions_around<'a>(
    pool: &[TaughtMark],
    references: &ReferencePool,
    hits: impl Iterator<Item = &'a Hit>,
) -> Vec<[f64; 4]> {
    hits.map(|hit| {
        let corners = hit.quad.corners;
        let (xs, ys) = (corners.map(|p| p.x), corners.map(|p| p.y));
        let (x0, x1) =
            (xs.iter().copied().fold(f64::INFINITY, f64::min), xs.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        let (y0, y1) =
            (ys.iter().copied().fold(f64::INFINITY, f64::min), ys.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        let [w, h] = pool[hit.mark].size_px.map(f64::from);
        let scale = ((x1 - x0) / w).max((y1 - y0) / h);
        let margin = references.largest_side_px * scale;
        [x0 - margin, y0 - margin, x1 + margin, y1 + margin]
    })
    .collect()
}

/// Each mark's correspondences from `matches`: whether each is the mark's own evidence (its
/// feature matched no other mark) and whether it passed the plain ratio test.
fn correspondences(
    pool: &[TaughtMark],
    references: &ReferencePool,
    scene: &Features,
    matches: &[Match],
) -> Vec<Vec<(Correspondence, bool, bool)>> {
    let (owner, offsets) = (&references.owner, &references.offsets);
    let mut per_mark: Vec<Vec<(Correspondence, bool, bool)>> = pool.iter().map(|_| Vec::new()).collect();
    // A query credited to several marks (a shared feature) is no mark's own evidence.
    let mut credited = vec![None; scene.len()];
    let mut several = vec![false; scene.len()];
    for m in matches {
        let mi = owner[m.train];
        several[m.query] |= credited[m.query].is_some_and(|c| c != mi);
        credited[m.query] = Some(mi);
    }
    for m in matches {
        let mi = owner[m.train];
        let r = pool[mi].keypoints[m.train - offsets[mi]];
        let s = scene.keypoints[m.query];
        let c = Correspondence {
            src: Point2::new(f64::from(r.x), f64::from(r.y)),
            dst: Point2::new(f64::from(s.x), f64::from(s.y)),
        };
        per_mark[mi].push((c, !several[m.query], !m.shared));
    }
    per_mark
}

/// Searches the marks `which[k]` of `pool` on their correspondences `per_mark` into `out`.
fn search_marks(
    out: &mut [MarkSearch],
    pool: &[TaughtMark],
    per_mark: Vec<Vec<(Correspondence, bool, bool)>>,
    which: &[bool],
    config: &LabwareConfig,
    similarity_fallback: bool,
) {
    for (k, (mark, matched)) in pool.iter().zip(per_mark).enumerate().filter(|(k, _)| which[*k]) {
        // First the plain matches alone, as if nothing were shared; then, for a mark not found
        // so, with the shared features too, every hit weak: it must look like its reference
        // twice as clearly (`LabwareLocator::localize`). At seed 5 a decoy printing "123" gave
        // mark 23 a 32-inlier hit on its "23" with 6 of 24 cells contradicting, the normal limit.
        let plain: Vec<&(Correspondence, bool, bool)> = matched.iter().filter(|m| m.2).collect();
        let first = search_mark(mark, k, plain.iter().map(|m| (m.0, m.1)).unzip(), config, similarity_fallback);
        out[k] = if first.hits.is_empty() && plain.len() < matched.len() {
            let mut second =
                search_mark(mark, k, matched.iter().map(|m| (m.0, m.1)).unzip(), config, similarity_fallback);
            for hit in &mut second.hits {
                hit.weak = true;
            }
            if second.hits.is_empty() { first } else { second }
        } else {
            first
        };
    }
}

/// RANSAC and the gates for catalog mark `k` over its correspondences `corr` (`own[i]`:
/// `corr[i]` is this mark's own evidence): up to `max_instances` hits, or the best rejection.
fn search_mark(
    mark: &TaughtMark,
    k: usize,
    (mut corr, mut own): (Vec<Correspondence>, Vec<bool>),
    config: &LabwareConfig,
    similarity_fallback: bool,
) -> MarkSearch {
    let needed = config.gates.min_inliers;
    let mut result = MarkSearch { hits: Vec::new(), rejection: None };
    // A consensus on shared features alone is a look-alike's instance (or this mark's, hidden under
    // it): its matches are set aside and the search goes on, at most `max_instances` times.
    let (mut instance, mut attempt) = (0, 0);
    while instance < config.max_instances && attempt < (2 * config.max_instances).min(254) {
        let stream = attempt as u64;
        attempt += 1;
        if corr.len() < needed {
            if result.hits.is_empty() && result.rejection.is_none() {
                result.rejection = Some((Rejection::TooFewMatches { found: corr.len(), needed }, 0));
            }
            break;
        }
        // No consensus could hold enough of the mark's own features.
        let own_left = own.iter().filter(|&&o| o).count();
        if own_left < config.gates.min_own_inliers {
            if result.hits.is_empty() && result.rejection.is_none() {
                let rejection = Rejection::SharedPrint { own: own_left, needed: config.gates.min_own_inliers };
                result.rejection = Some((rejection, 0));
            }
            break;
        }
        let ransac_config = RansacConfig { seed: ransac_seed(config, mark, stream), ..config.ransac };
        let fit = match estimate_homography(&corr, &ransac_config, needed) {
            Ok(fit) => fit,
            Err(e) => {
                if result.hits.is_empty() && result.rejection.is_none() {
                    let found = match e {
                        VisionError::Ransac(RansacError::TooFewInliers { found, .. }) => found,
                        _ => 0,
                    };
                    result.rejection = Some((Rejection::TooFewInliers { found, needed }, found));
                }
                break;
            }
        };
        let mut hit = Hit::new(mark, [k, instance], &corr, &own, &fit, false);
        let mut inliers = fit.inliers;
        let geometric = matches!(
            gate_2d(&hit, &config.gates),
            Err(Rejection::NotConvex | Rejection::Mirrored | Rejection::Aspect { .. } | Rejection::Skew { .. })
        );
        if geometric && similarity_fallback {
            // Top view: the mark is a similarity of its reference; a partly hidden mark's
            // homography can be ill-conditioned where the similarity is not.
            if let Ok(sim) = ransac(&SimilarityEstimator, &corr, &ransac_config, needed) {
                let mut candidate = Hit::new(mark, [k, instance], &corr, &own, &sim, true);
                candidate.weak = candidate.on_lower_bars(&config.gates);
                if gate_2d(&candidate, &config.gates).is_ok() {
                    hit = candidate;
                    inliers = sim.inliers;
                }
            }
        }
        let quad = hit.quad;
        let verdict = gate_2d(&hit, &config.gates);
        let shared = matches!(verdict, Err(Rejection::SharedPrint { .. }));
        if let Err(rejection) = verdict.clone()
            && !shared
        {
            if result.hits.is_empty() {
                result.rejection = Some((rejection, hit.inliers));
            }
            break;
        }
        // Remove this consensus's matches: its inliers and, for an instance found, anything
        // inside it.
        let polygon = verdict.is_ok().then(|| quad.corners.map(|p| [p.x, p.y]));
        let mut keep = vec![true; corr.len()];
        for &i in &inliers {
            keep[i] = false;
        }
        for (i, c) in corr.iter().enumerate() {
            if polygon.as_ref().is_some_and(|polygon| point_in_polygon([c.dst.x, c.dst.y], polygon)) {
                keep[i] = false;
            }
        }
        let mut kept = keep.iter();
        corr.retain(|_| *kept.next().unwrap_or(&false));
        let mut kept = keep.iter();
        own.retain(|_| *kept.next().unwrap_or(&false));
        match verdict {
            Ok(()) => {
                result.hits.push(hit);
                instance += 1;
            }
            Err(rejection) => {
                if result.hits.is_empty() && result.rejection.is_none() {
                    result.rejection = Some((rejection, hit.inliers));
                }
            }
        }
    }
    // Top view, nothing found: a weak hit, a similarity from fewer inliers (module doc).
    let weak = config.gates.min_similarity_inliers;
    if result.hits.is_empty() && similarity_fallback && weak < needed && corr.len() >= weak {
        // A stream of its own, apart from the instances' (at most 255 of them).
        let ransac_config = RansacConfig { seed: ransac_seed(config, mark, 0xFF), ..config.ransac };
        if let Ok(sim) = ransac(&SimilarityEstimator, &corr, &ransac_config, weak) {
            // Weak whatever its inliers: the homography found none that passed.
            let candidate = Hit { weak: true, ..Hit::new(mark, [k, 0], &corr, &own, &sim, true) };
            if gate_2d(&candidate, &config.gates).is_ok() {
                result.hits.push(candidate);
            }
        }
    }
    result
}

/// The RANSAC seed of a mark's search `stream` (its instance), from the configured one.
fn ransac_seed(config: &LabwareConfig, mark: &TaughtMark, stream: u64) -> u64 {
    config.ransac.seed ^ (u64::from(mark.id) << 8) ^ ((mark.kind as u64) << 40) ^ stream
}

impl Hit {
    /// A similarity that passes [`gate_2d`] only on the similarity's lower bars: fewer inliers,
    /// or inliers spread over less of the mark, than a homography needs.
    fn on_lower_bars(&self, gates: &GateConfig) -> bool {
        let narrow = self.extent[0].min(self.extent[1]) < gates.min_inlier_extent;
        self.similarity && (self.inliers < gates.min_inliers || narrow)
    }

    /// The hit of `fit` (a homography, or a similarity when `similarity`) over the
    /// correspondences `corr` of `mark` (`own[i]`: `corr[i]` is matched to this mark alone),
    /// the `[catalog index, instance]` given by `slot`.
    fn new(
        mark: &TaughtMark,
        slot: [usize; 2],
        corr: &[Correspondence],
        own: &[bool],
        fit: &RansacFit<Homography>,
        similarity: bool,
    ) -> Self {
        let (w, h) = mark.size_px_f64();
        Hit {
            mark: slot[0],
            instance: slot[1],
            homography: fit.model,
            tentative: corr.len(),
            inliers: fit.inliers.len(),
            own_inliers: fit.inliers.iter().filter(|&&i| own[i]).count(),
            iterations: fit.iterations,
            quad: fit.model.check_rectangle(w, h),
            extent: inlier_extent(corr, &fit.inliers, w, h),
            similarity,
            weak: false,
            inlier_similarity: (!similarity)
                .then(|| SimilarityEstimator::fit(&fit.inliers.iter().map(|&i| &corr[i]).collect::<Vec<_>>()))
                .flatten(),
        }
    }
}

/// A similarity (rotation, uniform scale, translation) as a homography, estimated from point
/// correspondences: the model of a mark in the top view, where it lies parallel to the view's
/// plane. Used when the full homography of a partly hidden mark is ill-conditioned.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct SimilarityEstimator;

impl SimilarityEstimator {
    /// The similarity nearest `homography` over the corners of a `size` (w, h) mark: where a
    /// top-view mark must lie (module doc of `verify`).
    pub(crate) fn nearest(homography: &Homography, size: (f64, f64)) -> Option<Homography> {
        let pairs: Vec<Correspondence> = rectangle_corners(size.0, size.1)
            .iter()
            .map(|&src| Some(Correspondence { src, dst: homography.project(src)? }))
            .collect::<Option<_>>()?;
        Self::fit(&pairs.iter().collect::<Vec<_>>())
    }

    /// Least squares (Umeyama in the complex plane): `q = s·p + t`, s complex.
    fn fit(points: &[&Correspondence]) -> Option<Homography> {
        let n = points.len() as f64;
        if points.len() < 2 {
            return None;
        }
        let (mut ps, mut qs) = ((0.0, 0.0), (0.0, 0.0));
        for c in points {
            ps = (ps.0 + c.src.x, ps.1 + c.src.y);
            qs = (qs.0 + c.dst.x, qs.1 + c.dst.y);
        }
        let (pm, qm) = ((ps.0 / n, ps.1 / n), (qs.0 / n, qs.1 / n));
        let (mut re, mut im, mut norm) = (0.0, 0.0, 0.0);
        for c in points {
            let (px, py) = (c.src.x - pm.0, c.src.y - pm.1);
            let (qx, qy) = (c.dst.x - qm.0, c.dst.y - qm.1);
            // conj(p) · q
            re += px * qx + py * qy;
            im += px * qy - py * qx;
            norm += px * px + py * py;
        }
        if norm <= 1e-12 {
            return None;
        }
        let (a, b) = (re / norm, im / norm);
        let tx = qm.0 - (a * pm.0 - b * pm.1);
        let ty = qm.1 - (b * pm.0 + a * pm.1);
        Homography::from_matrix(nalgebra::Matrix3::new(a, -b, tx, b, a, ty, 0.0, 0.0, 1.0))
    }
}

impl Estimator for SimilarityEstimator {
    type Datum = Correspondence;
    type Model = Homography;
    const MIN_SAMPLES: usize = 2;

    fn fit_minimal(&self, sample: &[&Correspondence]) -> Option<Homography> {
        if (sample[0].src - sample[1].src).norm() < 1.0 {
            return None;
        }
        Self::fit(sample)
    }

    fn fit_least_squares(&self, inliers: &[&Correspondence]) -> Option<Homography> {
        Self::fit(inliers)
    }

    fn residual(&self, model: &Homography, datum: &Correspondence) -> f64 {
        model.project(datum.src).map_or(f64::INFINITY, |p| (p - datum.dst).norm())
    }
}

/// Fraction of the mark's width and height spanned by the inliers' reference points.
fn inlier_extent(corr: &[Correspondence], inliers: &[usize], w: f64, h: f64) -> [f64; 2] {
    let (mut x0, mut y0, mut x1, mut y1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    for &i in inliers {
        let p = corr[i].src;
        x0 = x0.min(p.x);
        y0 = y0.min(p.y);
        x1 = x1.max(p.x);
        y1 = y1.max(p.y);
    }
    if inliers.is_empty() { [0.0, 0.0] } else { [((x1 - x0) / w).clamp(0.0, 1.0), ((y1 - y0) / h).clamp(0.0, 1.0)] }
}

/// The gates that need no depth.
pub(crate) fn gate_2d(hit: &Hit, gates: &GateConfig) -> Result<(), Rejection> {
    let q = &hit.quad;
    // A similarity may pass on lower bars than a homography (module doc: weak hits).
    let needed = if hit.similarity { gates.min_inliers.min(gates.min_similarity_inliers) } else { gates.min_inliers };
    if hit.inliers < needed {
        return Err(Rejection::TooFewInliers { found: hit.inliers, needed });
    }
    if hit.own_inliers < gates.min_own_inliers {
        return Err(Rejection::SharedPrint { own: hit.own_inliers, needed: gates.min_own_inliers });
    }
    if !q.finite || !q.convex {
        return Err(Rejection::NotConvex);
    }
    if !q.orientation_preserved {
        return Err(Rejection::Mirrored);
    }
    let [min, max] = gates.area_ratio;
    if !(q.area_ratio >= min && q.area_ratio <= max) {
        return Err(Rejection::Area { ratio: q.area_ratio, min, max });
    }
    let aspect_error = (q.aspect_ratio / q.reference_aspect_ratio - 1.0).abs();
    if aspect_error.is_nan() || aspect_error > gates.max_aspect_error {
        return Err(Rejection::Aspect {
            found: q.aspect_ratio,
            expected: q.reference_aspect_ratio,
            tolerance: gates.max_aspect_error,
        });
    }
    if q.max_skew_deg.is_nan() || q.max_skew_deg > gates.max_skew_deg {
        return Err(Rejection::Skew { deg: q.max_skew_deg, max: gates.max_skew_deg });
    }
    let [ew, eh] = hit.extent;
    let min_extent = if hit.similarity { 0.5 * gates.min_inlier_extent } else { gates.min_inlier_extent };
    if ew < min_extent || eh < min_extent {
        return Err(Rejection::InlierExtent { width: ew, height: eh, min: min_extent });
    }
    Ok(())
}

/// Even–odd point-in-polygon test.
pub(crate) fn point_in_polygon(p: [f64; 2], polygon: &[[f64; 2]]) -> bool {
    let mut inside = false;
    let n = polygon.len();
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[(i + 1) % n]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
            if p[0] < x {
                inside = !inside;
            }
        }
    }
    inside
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygon_test() {
        let square = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]];
        assert!(point_in_polygon([5.0, 5.0], &square));
        assert!(!point_in_polygon([15.0, 5.0], &square));
        assert!(!point_in_polygon([5.0, -1.0], &square));
    }
}
