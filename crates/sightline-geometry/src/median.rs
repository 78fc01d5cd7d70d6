//! The one median of sightline: of a temporal stack of depth readings (seed 003 Fig. 4), of the
//! depth window around a pixel, of evaluation errors and of benchmark times.

use nalgebra::RealField;
use std::cmp::Ordering;

/// The median of `values`, which it reorders: the middle value, or the mean of the two middle
/// ones for an even count; `None` when there are none. NaN must not be among them (callers drop
/// invalid readings first). Three values take a comparison network, more a selection (linear
/// time).
pub fn median_in_place<T: RealField + Copy>(values: &mut [T]) -> Option<T> {
    let n = values.len();
    if n == 3 {
        let (a, b, c) = (values[0], values[1], values[2]);
        return Some(a.max(b).min(a.min(b).max(c)));
    }
    if n == 0 {
        return None;
    }
    let (lower, &mut upper, _) =
        values.select_nth_unstable_by(n / 2, |a, b| a.partial_cmp(b).unwrap_or(Ordering::Equal));
    if n % 2 == 1 {
        return Some(upper);
    }
    let below = lower.iter().copied().reduce(|a, b| a.max(b))?;
    Some((below + upper) * nalgebra::convert::<f64, T>(0.5))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn odd_even_empty_and_the_network() {
        assert_eq!(median_in_place::<f64>(&mut []), None);
        assert_eq!(median_in_place(&mut [4.0f32]), Some(4.0));
        assert_eq!(median_in_place(&mut [3.0f32, 1.0, 2.0]), Some(2.0));
        assert_eq!(median_in_place(&mut [5.0f64, 1.0, 4.0, 2.0]), Some(3.0));
        assert_eq!(median_in_place(&mut [9.0f64, 1.0, 7.0, 3.0, 5.0]), Some(5.0));
    }

    proptest! {
        #[test]
        fn agrees_with_sorting(mut values in prop::collection::vec(-1e3f64..1e3, 1..40)) {
            let mut sorted = values.clone();
            sorted.sort_by(f64::total_cmp);
            let n = sorted.len();
            let expected = if n % 2 == 1 { sorted[n / 2] } else { 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]) };
            prop_assert_eq!(median_in_place(&mut values), Some(expected));
        }
    }
}
