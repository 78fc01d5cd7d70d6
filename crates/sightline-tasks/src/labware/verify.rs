//! Appearance verification of a detection: the taught reference, carried into the detection
//! image by the hit's homography, must look like what is there (the comparison and the
//! realignment are [`super::photometric`]'s; here, when a hit passes).
//!
//! Local features can agree on a part of a mark only — the "10" of a look-alike labelled
//! "110", the "3" of mark 23 — and a homography through that part passes every geometric gate.
//! Normalized cross-correlation over the whole mark, cell by cell, sees the rest. A cell is
//! evidence *for* the mark when it correlates, *against* it when it is textured and does not,
//! *covered* when the reference is textured there and the scene is flat (a plain card lying on
//! the mark, glare washing it out), and no evidence when the reference is flat. A contradicting
//! cell is excused when it borders a covered cell (it straddles the cover's edge) or when
//! something stands in front of the mark there (its depth is nearer than the mark's plane:
//! Fig. 17's half-hidden mark); see `LabwareLocator::localize`.
//!
//! A homography fitted to keypoints bunched in part of a mark can be several pixels off at its
//! corners (4–7 px seen on a holder mark under the lamp; up to 22 px on red-path marks, whose
//! binary image has its keypoints in the text of the top half, so the homography came out 9 %
//! too large), which thin strokes do not forgive. A hit that fails the comparison is therefore
//! aligned once more on the pixels themselves ([`realign`](sightline_vision::photometric::realign):
//! Gauss–Newton on the homography and a gain and offset, first at quarter scale so that the
//! basin reaches a dozen pixels, then at full scale) and compared again, and kept only if it
//! then agrees twice as clearly (a look-alike "124" for mark 24 went from 8 contradicting cells
//! of 24 to 6 when realigned). The alignment moves the whole mark, 8 degrees of freedom for
//! thousands of pixels, so a look-alike's different digit still disagrees after it: in the decoy condition (200 look-alike lids) realigned look-alikes kept
//! 6–13 contradicting cells of 24, true marks 0–4.
//!
//! In a top view, where a mark is a similarity of its reference, the coarse level of a
//! similarity hit moves it as a similarity
//! ([`Motion::Similarity`](sightline_vision::photometric::Motion::Similarity); with all 8 parameters a
//! blurred, washed-out mark folded onto flat scene), and a skewed homography is realigned from
//! its nearest similarity as well, and last from the least-squares similarity of its inliers: a
//! homography fitted to inliers bunched on one side of a mark extrapolates the other side
//! (seed 7, GS_HE_L, mark 15 at P8: 18 inliers on "DWELL" and the left texture, the right edge
//! 25 px short, 13 of 24 cells contradicting; from its inliers' similarity, 2).

use super::rejection::Rejection;
use sightline_vision::photometric::{Appearance, Cell};

/// Judges the cells ([`Appearance::of`]: a contradicting cell beside a covered one, or one for
/// which `hidden` says something stands in front of the mark, is excused): more than
/// `max_contradicting` of the cells with evidence contradicting rejects the hit, and so do fewer
/// than `min_agreeing` agreeing cells.
pub(crate) fn judge(
    cells: &[Cell],
    hidden: impl Fn(&Cell) -> bool,
    max_contradicting: f64,
    min_agreeing: usize,
) -> Result<Appearance, Rejection> {
    let appearance = Appearance::of(cells, hidden);
    let (agreeing, contradicting) = (appearance.agreeing, appearance.contradicting);
    let with_evidence = agreeing + contradicting;
    if with_evidence == 0 || contradicting as f64 > max_contradicting * with_evidence as f64 {
        return Err(Rejection::Appearance {
            agreeing,
            contradicting,
            hidden: appearance.hidden,
            max_fraction: max_contradicting,
        });
    }
    if agreeing < min_agreeing {
        return Err(Rejection::TooFewAgreeing { agreeing, needed: min_agreeing });
    }
    Ok(appearance)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point2;
    use sightline_vision::photometric::CellVerdict;

    /// A weak hit needs agreeing cells, not only few contradicting ones: one agreeing cell among
    /// covered ones passes the plain judgement and fails with half the grid required.
    #[test]
    fn judging_a_weak_hit_needs_half_the_cells_to_agree() {
        let cells: Vec<Cell> = (0..24u32)
            .map(|i| Cell {
                centre: Point2::new(f64::from(i % 6), f64::from(i / 6)),
                ncc: if i == 0 { 0.9 } else { 0.0 },
                verdict: if i == 0 { CellVerdict::Agree } else { CellVerdict::Covered },
                grid: [i % 6, i / 6],
            })
            .collect();
        assert!(judge(&cells, |_| false, 0.125, 0).is_ok());
        assert_eq!(
            judge(&cells, |_| false, 0.125, 12).err(),
            Some(Rejection::TooFewAgreeing { agreeing: 1, needed: 12 })
        );
    }
}
