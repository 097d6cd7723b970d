//! Quantiles of a sample: the one definition every crate of the workspace uses,
//! so that figures in one report (a median here, a 95th percentile there) are
//! comparable.
//!
//! Linear interpolation between the closest ranks (Hyndman and Fan's type 7,
//! numpy's default `method="linear"`, R's default): the `q` quantile
//! (0 ≤ q ≤ 1) of `n` values sorted ascending, `x[0] ..= x[n - 1]`, lies at rank
//! `h = (n - 1) q`, and is `x[⌊h⌋] + (h - ⌊h⌋) (x[⌊h⌋ + 1] - x[⌊h⌋])`. The median
//! of an even count is the mean of the middle two; quantile 0 is the least
//! value and quantile 1 the greatest. NaN has no rank and is left out; an empty
//! sample (or a `q` outside 0..=1) has no quantile (`None`).
//!
//! It lives in the lowest crate because the drivers use it too (a frame rate
//! from the median time step).

/// Values sorted once, for several quantiles of the same sample.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Sorted {
    values: Vec<f64>,
}

impl Sorted {
    /// The values without NaN, sorted ascending (−∞ and +∞ keep their ranks).
    pub fn new(values: impl IntoIterator<Item = f64>) -> Sorted {
        let mut values: Vec<f64> = values.into_iter().filter(|v| !v.is_nan()).collect();
        values.sort_by(f64::total_cmp);
        Sorted { values }
    }

    /// The ranked values, ascending.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// The `q` quantile (0..=1) by the module's definition.
    pub fn quantile(&self, q: f64) -> Option<f64> {
        ranked_quantile(self.values.len(), q, |rank| self.values[rank])
    }

    pub fn median(&self) -> Option<f64> {
        self.quantile(0.5)
    }
}

/// The `q` quantile (0..=1) of `values` by the module's definition.
pub fn quantile(values: &[f64], q: f64) -> Option<f64> {
    Sorted::new(values.iter().copied()).quantile(q)
}

/// The median (the 0.5 quantile) of `values`.
pub fn median(values: &[f64]) -> Option<f64> {
    quantile(values, 0.5)
}

/// The `q` quantile (0..=1) of `n` values held in some other ranked form than a
/// sorted slice (a histogram): `value_at(rank)` is the value of rank `rank`
/// (0: the least, `n - 1`: the greatest) and is only asked for ranks below `n`.
pub fn ranked_quantile(n: usize, q: f64, value_at: impl Fn(usize) -> f64) -> Option<f64> {
    if n == 0 || !(0.0..=1.0).contains(&q) {
        return None;
    }
    let h = (n - 1) as f64 * q;
    let below = (h.floor() as usize).min(n - 1);
    let above = (below + 1).min(n - 1);
    let (a, b) = (value_at(below), value_at(above));
    let fraction = h - below as f64;
    // A level on a rank, or between equal neighbours (ties, two infinities),
    // needs no interpolation: with an infinite neighbour it would give NaN.
    if fraction == 0.0 || a == b {
        return Some(a);
    }
    Some(a + fraction * (b - a))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Option<f64>, b: f64) -> bool {
        a.is_some_and(|a| (a - b).abs() <= 1e-12 * b.abs().max(1.0))
    }

    /// numpy 2 `numpy.percentile(x, [50, 90, 95, 99])` (its default, linear)
    /// of x = [7, 1, 3, 3, 10, 2] (unsorted, with a tie): sorted
    /// [1, 2, 3, 3, 7, 10], ranks h = 5 q: 2.5 -> 3, 4.5 -> 8.5, 4.75 -> 9.25,
    /// 4.95 -> 9.85.
    #[test]
    fn quantiles_match_numpy_linear_with_ties() {
        let x = [7.0, 1.0, 3.0, 3.0, 10.0, 2.0];
        for (q, want) in [(0.5, 3.0), (0.9, 8.5), (0.95, 9.25), (0.99, 9.85)] {
            assert!(close(quantile(&x, q), want), "{q}: {:?}", quantile(&x, q));
        }
        assert_eq!(quantile(&x, 0.0), Some(1.0));
        assert_eq!(quantile(&x, 1.0), Some(10.0));
        // The tie's own rank range reads the tied value: h = 2.25 and 2.75.
        assert_eq!(quantile(&x, 0.45), Some(3.0));
        assert_eq!(quantile(&x, 0.55), Some(3.0));
    }

    /// An odd count's median is its middle value; an even count's is the
    /// mean of the middle two (numpy.median and numpy.percentile(x, 50) alike).
    #[test]
    fn the_median_is_the_middle_or_the_mean_of_the_middle_two() {
        assert_eq!(median(&[5.0, 1.0, 4.0]), Some(4.0));
        assert_eq!(median(&[5.0, 1.0, 4.0, 2.0]), Some(3.0));
        // numpy.percentile([0, 10], 25) = 2.5.
        assert!(close(quantile(&[10.0, 0.0], 0.25), 2.5));
    }

    #[test]
    fn one_value_is_every_quantile() {
        for q in [0.0, 0.01, 0.5, 0.99, 1.0] {
            assert_eq!(quantile(&[4.25], q), Some(4.25));
        }
    }

    #[test]
    fn an_empty_sample_or_a_level_outside_0_1_has_no_quantile() {
        assert_eq!(quantile(&[], 0.5), None);
        assert_eq!(median(&[]), None);
        // NaN has no rank: only NaN is an empty sample.
        assert_eq!(median(&[f64::NAN, f64::NAN]), None);
        assert_eq!(median(&[3.0, f64::NAN, 1.0, 2.0]), Some(2.0));
        assert_eq!(quantile(&[1.0, 2.0], -0.01), None);
        assert_eq!(quantile(&[1.0, 2.0], 1.01), None);
        assert_eq!(quantile(&[1.0, 2.0], f64::NAN), None);
    }

    #[test]
    fn infinities_keep_their_ranks() {
        let x = [f64::INFINITY, 1.0, f64::INFINITY, f64::NEG_INFINITY];
        assert_eq!(quantile(&x, 1.0), Some(f64::INFINITY));
        assert_eq!(quantile(&x, 0.0), Some(f64::NEG_INFINITY));
        // h = 3 q: 1.5 lies between 1 and +∞, 2.7 between the two +∞.
        assert_eq!(quantile(&x, 0.5), Some(f64::INFINITY));
        assert_eq!(quantile(&x, 0.9), Some(f64::INFINITY));
    }

    #[test]
    fn a_sorted_sample_answers_several_levels() {
        let s = Sorted::new([4.0, f64::NAN, 2.0, 8.0, 6.0]);
        assert_eq!(s.values(), &[2.0, 4.0, 6.0, 8.0]);
        assert_eq!(s.len(), 4);
        assert_eq!(s.median(), Some(5.0));
        assert!(close(s.quantile(0.9), 7.4));
    }

    #[test]
    fn a_ranked_form_gives_what_the_sorted_slice_gives() {
        // Ranks of [1, 1, 1, 4, 4] as a histogram walk would give them.
        let v = [1.0, 1.0, 1.0, 4.0, 4.0];
        for q in [0.0, 0.3, 0.5, 0.6, 0.75, 0.99, 1.0] {
            assert_eq!(ranked_quantile(5, q, |r| v[r]), quantile(&v, q), "{q}");
        }
        assert_eq!(ranked_quantile(0, 0.5, |_| unreachable!()), None);
    }
}
