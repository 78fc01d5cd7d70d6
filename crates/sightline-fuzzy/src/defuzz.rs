//! Defuzzification of an aggregated output membership, given as samples `(xs, ys)` joined by
//! straight lines (the paper's "defuzzifier uses a bisection", Sec. III-B; centroid and mean of
//! maximum as alternatives).
//!
//! The formulas are scikit-fuzzy 0.5's `defuzz.centroid`, `defuzz.bisector` and `mom`: areas and
//! moments of the trapezoid under each segment, summed left to right. Two departures, both
//! where scikit-fuzzy gives a wrong answer: the bisector carries the cumulative area across
//! zero-area segments (scikit-fuzzy resets it to zero there, which puts the bisector outside
//! its segment when the half-area point follows a gap), and square roots are taken of
//! `max(0, ·)` so rounding cannot make them NaN. Neither changes a result on the oracle's
//! 50 vectors, whose `output_exact_bisector` equals `output`.

use serde::Deserialize;

/// How an output's aggregated membership becomes one number.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Defuzzification {
    /// The point that splits the area under the membership in two equal halves (the paper's).
    #[default]
    Bisector,
    /// The centre of gravity of the area.
    Centroid,
    /// The mean of the sample positions where the membership is largest.
    MeanOfMaximum,
}

impl Defuzzification {
    /// Defuzzifies `(xs, ys)` (`xs` ascending, same length); `None` when the area is zero
    /// (for the mean of maximum: when every `ys` is zero).
    pub fn apply(self, xs: &[f64], ys: &[f64]) -> Option<f64> {
        self.apply_with(xs, ys, &mut Vec::new())
    }

    /// [`Defuzzification::apply`] with a reusable work buffer (no allocation once it has grown
    /// to `xs.len()`).
    pub fn apply_with(self, xs: &[f64], ys: &[f64], buffer: &mut Vec<f64>) -> Option<f64> {
        match self {
            Defuzzification::Bisector => bisector_with(xs, ys, buffer),
            Defuzzification::Centroid => centroid(xs, ys),
            Defuzzification::MeanOfMaximum => mean_of_maximum(xs, ys),
        }
    }
}

/// The area under the segment from `(x1, y1)` to `(x2, y2)`. One formula for every segment;
/// it gives the same floating-point value as scikit-fuzzy's rectangle and triangle cases
/// (the factors 0.5 and 2 are exact).
fn segment_area(x1: f64, x2: f64, y1: f64, y2: f64) -> f64 {
    0.5 * (x2 - x1) * (y1 + y2)
}

/// The centre of gravity of the area under `(xs, ys)`.
pub fn centroid(xs: &[f64], ys: &[f64]) -> Option<f64> {
    let mut area_sum = 0.0;
    let mut moment_sum = 0.0;
    for (x, y) in xs.windows(2).zip(ys.windows(2)) {
        let (x1, x2, y1, y2) = (x[0], x[1], y[0], y[1]);
        let area = segment_area(x1, x2, y1, y2);
        if area <= 0.0 {
            continue;
        }
        let moment = if y1 == y2 {
            0.5 * (x1 + x2)
        } else if y1 == 0.0 {
            2.0 / 3.0 * (x2 - x1) + x1
        } else if y2 == 0.0 {
            1.0 / 3.0 * (x2 - x1) + x1
        } else {
            (2.0 / 3.0 * (x2 - x1) * (y2 + 0.5 * y1)) / (y1 + y2) + x1
        };
        moment_sum += moment * area;
        area_sum += area;
    }
    (area_sum > 0.0).then(|| moment_sum / area_sum)
}

/// The abscissa splitting the area under `(xs, ys)` into two equal halves.
pub fn bisector(xs: &[f64], ys: &[f64]) -> Option<f64> {
    bisector_with(xs, ys, &mut Vec::new())
}

/// [`bisector`] with a reusable buffer for the cumulative areas: one pass sums the segments
/// left to right (scikit-fuzzy's `accum_area`, carried across zero-area segments), a binary
/// search finds the segment where the sum reaches half the total.
pub fn bisector_with(xs: &[f64], ys: &[f64], cumulative: &mut Vec<f64>) -> Option<f64> {
    cumulative.clear();
    let mut total = 0.0;
    for (x, y) in xs.windows(2).zip(ys.windows(2)) {
        total += segment_area(x[0], x[1], y[0], y[1]);
        cumulative.push(total);
    }
    if total <= 0.0 {
        return None;
    }
    let half = total / 2.0;
    // The first segment whose cumulative area reaches half has a positive area of its own.
    let i = cumulative.partition_point(|&c| c < half);
    let before = if i == 0 { 0.0 } else { cumulative[i - 1] };
    let (x1, x2, y1, y2) = (xs[i], xs[i + 1], ys[i], ys[i + 1]);
    // Solve for u in [x1, x2] with the area from x1 to u equal to what is still missing.
    let missing = half - before;
    let width = x2 - x1;
    Some(if y1 == y2 {
        missing / y1 + x1
    } else if y1 == 0.0 {
        x1 + (2.0 * missing * width / y2).max(0.0).sqrt()
    } else if y2 == 0.0 {
        x2 - (width * width - 2.0 * missing * width / y1).max(0.0).sqrt()
    } else {
        let slope = (y2 - y1) / width;
        x1 - (y1 - (y1 * y1 + 2.0 * slope * missing).max(0.0).sqrt()) / slope
    })
}

/// The mean of the sample positions where `ys` is largest (scikit-fuzzy's `mom`: on the
/// samples, so the clip points the engine inserts count as samples).
pub fn mean_of_maximum(xs: &[f64], ys: &[f64]) -> Option<f64> {
    let top = ys.iter().copied().fold(0.0, f64::max);
    if top <= 0.0 {
        return None;
    }
    let (sum, count) =
        xs.iter().zip(ys).filter(|&(_, &y)| y == top).fold((0.0, 0usize), |(s, n), (&x, _)| (s + x, n + 1));
    Some(sum / count as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The clipped output term `Low` (trapezoid 0, 0, 0.2, 0.4 cut at 1): area 0.3.
    const LOW_X: [f64; 4] = [0.0, 0.2, 0.4, 1.0];
    const LOW_Y: [f64; 4] = [1.0, 1.0, 0.0, 0.0];

    #[test]
    fn bisector_by_hand() {
        // Half the area (0.15) is reached inside the rectangle, at x = 0.15.
        assert!((bisector(&LOW_X, &LOW_Y).unwrap() - 0.15).abs() < 1e-15);
        // A right triangle from (0, 0) to (1, 1): area 1/2, half reached at sqrt(1/2).
        let b = bisector(&[0.0, 1.0], &[0.0, 1.0]).unwrap();
        assert!((b - 0.5f64.sqrt()).abs() < 1e-15);
        // The mirrored triangle: at 1 - sqrt(1/2).
        let b = bisector(&[0.0, 1.0], &[1.0, 0.0]).unwrap();
        assert!((b - (1.0 - 0.5f64.sqrt())).abs() < 1e-15);
        // A trapezoid rising 0.5 -> 1 over [0, 1]: area 0.75; half (0.375) at the root of
        // 0.5 u + u²/4 = 0.375, u = sqrt(2.5) - 1.
        let b = bisector(&[0.0, 1.0], &[0.5, 1.0]).unwrap();
        assert!((b - (2.5f64.sqrt() - 1.0)).abs() < 1e-15);
    }

    #[test]
    fn bisector_across_a_gap() {
        // A box of height 1 on [0, 1], a gap of zero membership, a box of height 3 on [3, 4]:
        // total area 4, so the half (2) is reached a third of the way into the second box.
        let xs = [0.0, 1.0, 1.0 + 1e-9, 3.0 - 1e-9, 3.0, 4.0];
        let b = bisector(&xs, &[1.0, 1.0, 0.0, 0.0, 3.0, 3.0]).unwrap();
        assert!((b - (3.0 + 1.0 / 3.0)).abs() < 1e-6, "{b}");
    }

    #[test]
    fn centroid_by_hand() {
        // Rectangle [0, 0.2] (area 0.2, centre 0.1) + triangle [0.2, 0.4] (area 0.1, centre
        // 0.2 + 0.2/3): (0.02 + 0.1 * 0.2666…) / 0.3 = 0.15555….
        let c = centroid(&LOW_X, &LOW_Y).unwrap();
        assert!((c - (0.02 + 0.1 * (0.2 + 0.2 / 3.0)) / 0.3).abs() < 1e-15);
        // A symmetric triangle's centroid is its apex.
        let c = centroid(&[0.0, 0.5, 1.0], &[0.0, 1.0, 0.0]).unwrap();
        assert!((c - 0.5).abs() < 1e-15);
        // Trapezoid rising 0.5 -> 1 over [0, 1]: moment ∫x(0.5 + x/2) = 1/4 + 1/6, area 3/4.
        let c = centroid(&[0.0, 1.0], &[0.5, 1.0]).unwrap();
        assert!((c - (0.25 + 1.0 / 6.0) / 0.75).abs() < 1e-15);
    }

    #[test]
    fn mean_of_maximum_by_hand() {
        // The plateau of `Low` has samples 0 and 0.2.
        assert!((mean_of_maximum(&LOW_X, &LOW_Y).unwrap() - 0.1).abs() < 1e-15);
        assert_eq!(mean_of_maximum(&[0.0, 0.5, 1.0], &[0.2, 0.7, 0.1]), Some(0.5));
    }

    #[test]
    fn zero_area_has_no_value() {
        let zeros = [0.0; 4];
        assert_eq!(bisector(&LOW_X, &zeros), None);
        assert_eq!(centroid(&LOW_X, &zeros), None);
        assert_eq!(mean_of_maximum(&LOW_X, &zeros), None);
        assert_eq!(Defuzzification::Bisector.apply(&[0.5], &[1.0]), None);
    }

    fn membership_samples() -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
        (2usize..60).prop_flat_map(|n| {
            (
                proptest::collection::vec(-5.0f64..5.0, n).prop_map(|mut v| {
                    v.sort_by(f64::total_cmp);
                    v
                }),
                proptest::collection::vec(prop_oneof![Just(0.0), 0.0f64..=1.0], n),
            )
        })
    }

    proptest! {
        #[test]
        fn defuzzified_values_lie_in_the_universe((xs, ys) in membership_samples()) {
            let (lo, hi) = (xs[0], xs[xs.len() - 1]);
            for method in [Defuzzification::Bisector, Defuzzification::Centroid, Defuzzification::MeanOfMaximum] {
                if let Some(v) = method.apply(&xs, &ys) {
                    prop_assert!(v >= lo - 1e-9 && v <= hi + 1e-9, "{method:?}: {v} outside [{lo}, {hi}]");
                }
            }
        }

        #[test]
        fn bisector_halves_the_area((xs, ys) in membership_samples()) {
            let Some(b) = bisector(&xs, &ys) else { return Ok(()) };
            // Area left of b, integrating the same straight segments.
            let mut left = 0.0;
            let mut total = 0.0;
            for (x, y) in xs.windows(2).zip(ys.windows(2)) {
                let area = 0.5 * (x[1] - x[0]) * (y[0] + y[1]);
                total += area;
                if x[1] <= b {
                    left += area;
                } else if x[0] < b {
                    let yb = y[0] + (y[1] - y[0]) * (b - x[0]) / (x[1] - x[0]);
                    left += 0.5 * (b - x[0]) * (y[0] + yb);
                }
            }
            prop_assert!((left - total / 2.0).abs() <= 1e-9 * total.max(1.0), "left {left}, total {total}");
        }
    }
}
