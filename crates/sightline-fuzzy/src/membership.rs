//! Membership functions and the sampled universes they live on.
//!
//! The shapes use scikit-fuzzy 0.5's formulas operation for operation (`trimf`, `trapmf`,
//! `gaussmf`, unions as `fmax`), so that sampled values agree with it to the last bit; a
//! [`Universe`] is sampled like `numpy.linspace(min, max, points)`, and a value between samples
//! is read by linear interpolation like `numpy.interp` (scikit-fuzzy's `interp_membership`).
//! Both matter where two rules tie to within rounding: the oracle's vector 1 fires `Low` with
//! 0.5000000000000001 and `High` with 0.4999999999999999, and the bisector lands on the side
//! the last bit decides.

use crate::error::ConfigError;
use serde::Deserialize;

/// The largest number of samples a universe may have (a guard against a typo such as
/// `step = 1e-9`, which would allocate gigabytes).
pub const MAX_SAMPLES: usize = 1_000_000;

/// A membership function of one term.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum Shape {
    /// `[a, b, c]`: 0 at or below `a`, rising to 1 at `b`, falling to 0 at `c` (`a <= b <= c`).
    Triangle([f64; 3]),
    /// `[a, b, c, d]`: rising from 0 at `a` to 1 at `b`, 1 up to `c`, 0 again at `d`
    /// (`a <= b <= c <= d`; `a == b` or `c == d` gives a shoulder).
    Trapezoid([f64; 4]),
    /// `exp(-(x - mean)² / (2 sigma²))`.
    Gaussian { mean: f64, sigma: f64 },
    /// The pointwise maximum of its shapes (e.g. "near either door edge").
    Union(Vec<Shape>),
}

impl Shape {
    /// The membership of `x`, in `[0, 1]` for a valid shape.
    pub fn membership(&self, x: f64) -> f64 {
        match self {
            Shape::Triangle([a, b, c]) => triangle(x, *a, *b, *c),
            Shape::Trapezoid([a, b, c, d]) => {
                // trapmf: the left half is trimf(a, b, b), the right half trimf(c, c, d).
                if x < *a || x > *d {
                    0.0
                } else if x <= *b {
                    triangle(x, *a, *b, *b)
                } else if x >= *c {
                    triangle(x, *c, *c, *d)
                } else {
                    1.0
                }
            }
            Shape::Gaussian { mean, sigma } => (-((x - mean) * (x - mean)) / (2.0 * (sigma * sigma))).exp(),
            Shape::Union(parts) => parts.iter().map(|p| p.membership(x)).fold(0.0, f64::max),
        }
    }

    /// Checks that every number is finite and the corners are ordered.
    pub(crate) fn validate(&self, variable: &str, term: &str) -> Result<(), ConfigError> {
        let item = || format!("term `{variable}.{term}`");
        let finite = |values: &[f64]| match values.iter().find(|v| !v.is_finite()) {
            Some(&value) => Err(ConfigError::NonFinite { item: item(), value }),
            None => Ok(()),
        };
        let ordered = |points: &[f64]| {
            if points.windows(2).all(|w| w[0] <= w[1]) {
                Ok(())
            } else {
                Err(ConfigError::UnorderedPoints {
                    variable: variable.to_owned(),
                    term: term.to_owned(),
                    points: points.to_vec(),
                })
            }
        };
        match self {
            Shape::Triangle(p) => finite(p).and_then(|()| ordered(p)),
            Shape::Trapezoid(p) => finite(p).and_then(|()| ordered(p)),
            Shape::Gaussian { mean, sigma } => {
                finite(&[*mean, *sigma])?;
                if *sigma > 0.0 {
                    Ok(())
                } else {
                    Err(ConfigError::BadSigma { variable: variable.to_owned(), term: term.to_owned(), sigma: *sigma })
                }
            }
            Shape::Union(parts) => {
                if parts.is_empty() {
                    return Err(ConfigError::EmptyUnion { variable: variable.to_owned(), term: term.to_owned() });
                }
                parts.iter().try_for_each(|p| p.validate(variable, term))
            }
        }
    }
}

/// scikit-fuzzy's `trimf` at one point, with its exact branch order and divisions.
fn triangle(x: f64, a: f64, b: f64, c: f64) -> f64 {
    if x == b {
        1.0
    } else if a < x && x < b {
        (x - a) / (b - a)
    } else if b < x && x < c {
        (c - x) / (c - b)
    } else {
        0.0
    }
}

/// A variable's domain, sampled at `points` evenly spaced values from `min` to `max`
/// (both included, as `numpy.linspace`).
#[derive(Clone, Debug, PartialEq)]
pub struct Universe {
    samples: Vec<f64>,
    step: f64,
}

impl Universe {
    /// Samples `[min, max]` at `points` values; `variable` names the errors.
    pub fn new(variable: &str, min: f64, max: f64, points: usize) -> Result<Self, ConfigError> {
        for value in [min, max] {
            if !value.is_finite() {
                return Err(ConfigError::NonFinite { item: format!("universe of `{variable}`"), value });
            }
        }
        if min >= max || points < 2 {
            return Err(ConfigError::EmptyUniverse { variable: variable.to_owned(), min, max, points });
        }
        if points > MAX_SAMPLES {
            return Err(ConfigError::UniverseTooLarge { variable: variable.to_owned(), points, limit: MAX_SAMPLES });
        }
        // numpy.linspace: i * step + min, and the last sample set to max exactly.
        let step = (max - min) / (points - 1) as f64;
        let mut samples: Vec<f64> = (0..points).map(|i| i as f64 * step + min).collect();
        samples[points - 1] = max;
        Ok(Self { samples, step })
    }

    /// Samples `[min, max]` every `step` (which must divide the range to within 1e-9 of a step).
    pub fn with_step(variable: &str, min: f64, max: f64, step: f64) -> Result<Self, ConfigError> {
        if !step.is_finite() {
            return Err(ConfigError::NonFinite { item: format!("universe step of `{variable}`"), value: step });
        }
        let uneven = || ConfigError::UnevenStep { variable: variable.to_owned(), min, max, step };
        if step <= 0.0 {
            return Err(uneven());
        }
        let intervals = ((max - min) / step).round();
        if !intervals.is_finite() || ((max - min) / step - intervals).abs() > 1e-9 {
            return Err(uneven());
        }
        // The cast saturates; `new` refuses more than MAX_SAMPLES before allocating.
        Self::new(variable, min, max, (intervals as usize).saturating_add(1))
    }

    /// The sample values, ascending.
    pub fn samples(&self) -> &[f64] {
        &self.samples
    }

    /// The smallest value.
    pub fn min(&self) -> f64 {
        self.samples[0]
    }

    /// The largest value.
    pub fn max(&self) -> f64 {
        self.samples[self.samples.len() - 1]
    }

    /// `shape` at every sample.
    pub fn sample(&self, shape: &Shape) -> Vec<f64> {
        self.samples.iter().map(|&x| shape.membership(x)).collect()
    }

    /// Where `x` (inside the universe) falls: the index `j` of the sample at or below it, with
    /// `samples[j] <= x < samples[j + 1]`, or the last index when `x` is the maximum
    /// (`numpy.interp`'s search, found in O(1) from the even spacing).
    pub fn locate(&self, x: f64) -> usize {
        let last = self.samples.len() - 1;
        if x >= self.samples[last] {
            return last;
        }
        let guess = ((x - self.samples[0]) / self.step).floor();
        let mut j = if guess > 0.0 { (guess as usize).min(last - 1) } else { 0 };
        // The guess can be one off where i * step rounds across x.
        while j > 0 && self.samples[j] > x {
            j -= 1;
        }
        while j + 1 < last && self.samples[j + 1] <= x {
            j += 1;
        }
        j
    }

    /// The linear interpolation of the sampled `values` at `x` found at index `j` by
    /// [`Universe::locate`], with `numpy.interp`'s arithmetic.
    pub fn interpolate(&self, values: &[f64], x: f64, j: usize) -> f64 {
        let xs = &self.samples;
        if j + 1 >= xs.len() || xs[j] == x {
            return values[j];
        }
        let slope = (values[j + 1] - values[j]) / (xs[j + 1] - xs[j]);
        slope * (x - xs[j]) + values[j]
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn triangle_by_hand() {
        let t = Shape::Triangle([0.2, 0.5, 0.8]);
        assert_eq!(t.membership(0.2), 0.0);
        assert_eq!(t.membership(0.5), 1.0);
        assert!((t.membership(0.35) - 0.5).abs() < 1e-12);
        assert!((t.membership(0.65) - 0.5).abs() < 1e-12);
        assert!((t.membership(0.74) - 0.2).abs() < 1e-12);
        assert_eq!(t.membership(0.9), 0.0);
        // Degenerate left side: a == b is a right-angled triangle, 1 at b.
        let right = Shape::Triangle([0.0, 0.0, 1.0]);
        assert_eq!(right.membership(0.0), 1.0);
        assert!((right.membership(0.25) - 0.75).abs() < 1e-12);
    }

    #[test]
    fn trapezoid_by_hand() {
        let t = Shape::Trapezoid([1.0, 2.0, 4.0, 8.0]);
        assert_eq!(t.membership(0.5), 0.0);
        assert!((t.membership(1.5) - 0.5).abs() < 1e-12);
        assert_eq!(t.membership(2.0), 1.0);
        assert_eq!(t.membership(3.0), 1.0);
        assert_eq!(t.membership(4.0), 1.0);
        assert!((t.membership(7.0) - 0.25).abs() < 1e-12);
        assert_eq!(t.membership(8.5), 0.0);
        // Shoulders: a == b is 1 from a on, c == d is 1 up to d.
        let shoulder = Shape::Trapezoid([0.0, 0.0, 0.15, 0.35]);
        assert_eq!(shoulder.membership(0.0), 1.0);
        assert!((shoulder.membership(0.25) - 0.5).abs() < 1e-12);
        let right = Shape::Trapezoid([0.6, 0.8, 1.0, 1.0]);
        assert_eq!(right.membership(1.0), 1.0);
    }

    #[test]
    fn gaussian_by_hand() {
        let g = Shape::Gaussian { mean: 1.0, sigma: 0.5 };
        assert_eq!(g.membership(1.0), 1.0);
        // One sigma away: exp(-1/2).
        assert!((g.membership(1.5) - (-0.5f64).exp()).abs() < 1e-15);
        assert!((g.membership(0.0) - (-2.0f64).exp()).abs() < 1e-15);
    }

    #[test]
    fn union_is_the_maximum() {
        let edge =
            Shape::Union(vec![Shape::Trapezoid([0.0, 0.0, 0.15, 0.35]), Shape::Trapezoid([0.65, 0.85, 1.0, 1.0])]);
        assert_eq!(edge.membership(0.1), 1.0);
        assert_eq!(edge.membership(0.5), 0.0);
        assert!((edge.membership(0.75) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn bad_shapes_name_the_term() {
        let err = Shape::Triangle([0.5, 0.2, 0.8]).validate("height", "Low").unwrap_err();
        assert!(matches!(err, ConfigError::UnorderedPoints { ref term, .. } if term == "Low"), "{err}");
        assert!(err.to_string().contains("height.Low"), "{err}");
        let err = Shape::Trapezoid([0.0, f64::NAN, 1.0, 2.0]).validate("size", "Small").unwrap_err();
        assert!(matches!(err, ConfigError::NonFinite { .. }), "{err}");
        let err = Shape::Gaussian { mean: 0.0, sigma: 0.0 }.validate("v", "g").unwrap_err();
        assert!(matches!(err, ConfigError::BadSigma { .. }), "{err}");
        let err = Shape::Union(vec![]).validate("v", "u").unwrap_err();
        assert!(matches!(err, ConfigError::EmptyUnion { .. }), "{err}");
    }

    #[test]
    fn universe_like_linspace() {
        let u = Universe::new("pos", 0.0, 1.0, 1001).unwrap();
        assert_eq!(u.samples().len(), 1001);
        assert_eq!(u.samples()[300], 300.0 * 0.001);
        assert_eq!(u.max(), 1.0);
        let s300 = u.samples()[300];
        assert_eq!(u.locate(s300), 300);
        assert_eq!(u.locate(s300.next_down()), 299);
        assert_eq!(u.locate(s300.next_up()), 300);
        assert_eq!(u.locate(1.0), 1000);
        assert_eq!(u.locate(0.0), 0);
        let stepped = Universe::with_step("h", 0.0, 2.2, 0.001).unwrap();
        assert_eq!(stepped.samples().len(), 2201);
        assert!(matches!(Universe::with_step("h", 0.0, 1.0, 0.3), Err(ConfigError::UnevenStep { .. })));
        assert!(matches!(Universe::with_step("h", 0.0, 1.0, 1e-7), Err(ConfigError::UniverseTooLarge { .. })));
        assert!(matches!(Universe::new("h", 1.0, 1.0, 10), Err(ConfigError::EmptyUniverse { .. })));
        assert!(matches!(Universe::new("h", 0.0, 1.0, 1), Err(ConfigError::EmptyUniverse { .. })));
        assert!(matches!(Universe::new("h", 0.0, f64::INFINITY, 10), Err(ConfigError::NonFinite { .. })));
    }

    /// Valid shapes on about [-2, 3], unions nested up to twice.
    pub(crate) fn any_shape() -> impl Strategy<Value = Shape> {
        let corners = |n: usize| {
            proptest::collection::vec(-2.0f64..3.0, n).prop_map(|mut v| {
                v.sort_by(f64::total_cmp);
                v
            })
        };
        let leaf = prop_oneof![
            corners(3).prop_map(|v| Shape::Triangle([v[0], v[1], v[2]])),
            corners(4).prop_map(|v| Shape::Trapezoid([v[0], v[1], v[2], v[3]])),
            (-2.0f64..3.0, 0.01f64..2.0).prop_map(|(mean, sigma)| Shape::Gaussian { mean, sigma }),
        ];
        leaf.prop_recursive(2, 6, 3, |inner| proptest::collection::vec(inner, 1..4).prop_map(Shape::Union))
    }

    proptest! {
        #[test]
        fn memberships_lie_in_unit_interval(shape in any_shape(), x in -3.0f64..4.0) {
            let m = shape.membership(x);
            prop_assert!((0.0..=1.0).contains(&m), "{shape:?} at {x}: {m}");
        }

        #[test]
        fn interpolation_stays_between_neighbours(shape in any_shape(), x in 0.0f64..=1.0, points in 2usize..300) {
            let u = Universe::new("x", 0.0, 1.0, points).unwrap();
            let values = u.sample(&shape);
            let j = u.locate(x);
            prop_assert!(u.samples()[j] <= x && (j + 1 == points || x < u.samples()[j + 1]));
            let m = u.interpolate(&values, x, j);
            let (lo, hi) = if j + 1 < points {
                (values[j].min(values[j + 1]), values[j].max(values[j + 1]))
            } else {
                (values[j], values[j])
            };
            prop_assert!(m >= lo - 1e-12 && m <= hi + 1e-12);
        }
    }
}
