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
//! only on the lower bars. Why 5 inliers: crates/sightline-tasks/BENCH_NOTES_LABWARE.md, "Weak hits".

use super::catalog::TaughtMark;
use super::config::LabwareConfig;
use super::hit::{Hit, MarkSearch, gate_2d};
use super::references::ReferencePool;
use super::rejection::Rejection;
use nalgebra::Point2;
use sightline_geometry::polygon::inside_even_odd;
use sightline_geometry::{RansacConfig, RansacError, ransac};
use sightline_vision::VisionError;
use sightline_vision::features::Features;
use sightline_vision::homography::{Correspondence, estimate_homography};
use sightline_vision::matching::Match;
use sightline_vision::similarity::SimilarityEstimator;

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
            if polygon.as_ref().is_some_and(|polygon| inside_even_odd(&[polygon], [c.dst.x, c.dst.y])) {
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
