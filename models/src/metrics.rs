//! The paper's metrics: F1 of contact labels over all frames, feet and
//! locations (with a temporal tolerance), RMSE of per-foot total vGRF in % body
//! weight, and the median centre-of-pressure error in mm; and the MSLE of
//! vGRFs that Ψ trains on, on tensors.

use burn::tensor::Tensor;
use serde::Serialize;

/// The mean squared logarithmic error of vGRFs (body weights), mean of
/// (ln(1 + f) - ln(1 + f̂))² over every value: Ψ's training loss.
pub fn msle<const D: usize>(estimated: Tensor<D>, measured: Tensor<D>) -> Tensor<1> {
    squared_log_error(estimated, measured).mean()
}

/// The MSLE over the values where `mask` (same shape) is 1 and not 0: the sum
/// of the counted errors over their number, 0 when none counts (so that a
/// batch without a measured frame adds no gradient instead of NaN).
pub fn masked_msle<const D: usize>(
    estimated: Tensor<D>,
    measured: Tensor<D>,
    mask: Tensor<D>,
) -> Tensor<1> {
    masked_mean(squared_log_error(estimated, measured), mask)
}

/// The mean of `values` where `mask` (0 or 1, same shape) is 1; 0 without any.
pub fn masked_mean<const D: usize>(values: Tensor<D>, mask: Tensor<D>) -> Tensor<1> {
    let counted = mask.clone().sum().clamp_min(1.0);
    (values * mask).sum() / counted
}

fn squared_log_error<const D: usize>(estimated: Tensor<D>, measured: Tensor<D>) -> Tensor<D> {
    (estimated.log1p() - measured.log1p()).powi_scalar(2)
}

/// Counts of one label comparison.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Confusion {
    pub true_positive: u64,
    pub false_positive: u64,
    pub false_negative: u64,
    pub true_negative: u64,
}

impl Confusion {
    pub fn add(&mut self, other: Confusion) {
        self.true_positive += other.true_positive;
        self.false_positive += other.false_positive;
        self.false_negative += other.false_negative;
        self.true_negative += other.true_negative;
    }

    /// F1 = 2 TP / (2 TP + FP + FN); 1 when there is nothing to find and nothing found.
    pub fn f1(&self) -> f64 {
        let d = 2 * self.true_positive + self.false_positive + self.false_negative;
        if d == 0 {
            1.0
        } else {
            2.0 * self.true_positive as f64 / d as f64
        }
    }

    pub fn precision(&self) -> f64 {
        let d = self.true_positive + self.false_positive;
        if d == 0 {
            1.0
        } else {
            self.true_positive as f64 / d as f64
        }
    }

    pub fn recall(&self) -> f64 {
        let d = self.true_positive + self.false_negative;
        if d == 0 {
            1.0
        } else {
            self.true_positive as f64 / d as f64
        }
    }
}

/// Compares estimated contact labels with measured ones, frame by frame and
/// label by label. With `tolerance_frames` r > 0 an estimate counts as correct
/// when a measured label of the same value lies within ±r frames (the paper's
/// temporal tolerance).
///
/// `counted`, where given, says which frames' labels count (false where the
/// measured label rests on invented insole values); the tolerance still looks
/// at every measured frame.
pub fn confusion<const L: usize>(
    estimated: &[[bool; L]],
    measured: &[[bool; L]],
    tolerance_frames: usize,
    counted: Option<&[[bool; L]]>,
) -> Confusion {
    let n = estimated.len().min(measured.len());
    let mut c = Confusion::default();
    for l in 0..L {
        // Prefix counts of measured contact, so that "any contact within ±r" and
        // "any non-contact within ±r" are O(1) per frame.
        // (Uncounted frames are neither contact nor free for the tolerance.)
        let kept = |k: usize| counted.is_none_or(|m| m[k][l]);
        let mut ones = vec![0usize; n + 1];
        let mut zeros = vec![0usize; n + 1];
        for k in 0..n {
            ones[k + 1] = ones[k] + usize::from(kept(k) && measured[k][l]);
            zeros[k + 1] = zeros[k] + usize::from(kept(k) && !measured[k][l]);
        }
        for k in 0..n {
            if !kept(k) {
                continue;
            }
            let (a, b) = (
                k.saturating_sub(tolerance_frames),
                (k + tolerance_frames + 1).min(n),
            );
            let any_contact = ones[b] > ones[a];
            let any_free = zeros[b] > zeros[a];
            match (estimated[k][l], measured[k][l]) {
                (true, _) if any_contact => c.true_positive += 1,
                (true, _) => c.false_positive += 1,
                (false, _) if any_free => c.true_negative += 1,
                (false, _) => c.false_negative += 1,
            }
        }
    }
    c
}

/// Root mean square of per-foot total vGRF errors, % body weight.
pub fn force_rmse_percent(estimated: &[[f32; 2]], measured: &[[f32; 2]]) -> f64 {
    let mut sum = 0.0f64;
    let mut n = 0usize;
    for (e, m) in estimated.iter().zip(measured) {
        for s in 0..2 {
            if e[s].is_finite() && m[s].is_finite() {
                sum += f64::from(e[s] - m[s]).powi(2);
                n += 1;
            }
        }
    }
    if n == 0 {
        f64::NAN
    } else {
        100.0 * (sum / n as f64).sqrt()
    }
}

/// Median of finite values by the workspace's one definition
/// ([`underfoot_drivers::quantile`]); NaN when there are none.
pub fn median(mut values: Vec<f64>) -> f64 {
    values.retain(|v| v.is_finite());
    underfoot_drivers::quantile::median(&values).unwrap_or(f64::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f1_counts_every_frame_and_label() {
        let m = [[true, false], [true, true], [false, false], [false, true]];
        let e = [[true, true], [false, true], [false, false], [true, true]];
        let c = confusion(&e, &m, 0, None);
        // Label 0: TP 1, FN 1, TN 1, FP 1. Label 1: FP 1, TP 2, TN 1.
        assert_eq!(
            c,
            Confusion {
                true_positive: 3,
                false_positive: 2,
                false_negative: 1,
                true_negative: 2
            }
        );
        assert!((c.f1() - 6.0 / 9.0).abs() < 1e-12);
    }

    #[test]
    fn uncounted_frames_are_left_out() {
        let m = [[true], [false], [true]];
        let e = [[true], [true], [false]];
        // Frame 1 (a false positive) and frame 2 (a false negative) do not count.
        let keep = [[true], [false], [false]];
        let c = confusion(&e, &m, 0, Some(&keep));
        assert_eq!(
            (c.true_positive, c.false_positive, c.false_negative),
            (1, 0, 0)
        );
        // Nor do they excuse a neighbour within the tolerance: frame 1's
        // estimate (contact) is wrong and its only contact neighbour is uncounted.
        let m = [[false], [false], [true]];
        let e = [[false], [true], [false]];
        let keep = [[true], [true], [false]];
        let c = confusion(&e, &m, 1, Some(&keep));
        assert_eq!((c.true_positive, c.false_positive), (0, 1));
    }

    #[test]
    fn tolerance_forgives_edges_within_the_window() {
        let m: Vec<[bool; 1]> = [0, 0, 1, 1, 1, 0, 0].iter().map(|&v| [v == 1]).collect();
        let e: Vec<[bool; 1]> = [0, 1, 1, 1, 1, 1, 0].iter().map(|&v| [v == 1]).collect();
        assert_eq!(confusion(&e, &m, 0, None).false_positive, 2);
        let c = confusion(&e, &m, 1, None);
        assert_eq!((c.false_positive, c.true_positive), (0, 5));
        assert_eq!(c.f1(), 1.0);
    }

    #[test]
    fn rmse_in_percent_of_body_weight() {
        let r = force_rmse_percent(&[[0.5, 0.0], [1.0, 0.2]], &[[0.4, 0.0], [1.0, 0.0]]);
        // sqrt((0.01 + 0 + 0 + 0.04) / 4) = 0.1118
        assert!((r - 11.180_339_9).abs() < 1e-4, "{r}");
        assert_eq!(median(vec![3.0, f64::NAN, 1.0, 2.0]), 2.0);
    }

    /// The CoP median error: an even count's is the mean of the middle two
    /// (numpy.median), infinities are left out like NaN, none is NaN.
    #[test]
    fn the_median_error_is_the_workspace_definition() {
        assert_eq!(median(vec![4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(vec![4.0, f64::INFINITY, 1.0]), 2.5);
        assert!(median(Vec::new()).is_nan());
        assert!(median(vec![f64::NAN]).is_nan());
    }

    fn scalar(t: Tensor<1>) -> f64 {
        f64::from(t.into_scalar::<f32>())
    }

    #[test]
    fn msle_by_hand() {
        let device = crate::backend::Backend::Flex.device();
        let t = |v: [f32; 4]| Tensor::<2>::from_data([[v[0], v[1]], [v[2], v[3]]], &device);
        // ln(1 + f): 1, 0, ln 4, ln 2 against 0, 0, 1, ln 2.
        let e = std::f32::consts::E;
        let estimated = t([e - 1.0, 0.0, 3.0, 1.0]);
        let measured = t([0.0, 0.0, e - 1.0, 1.0]);
        let ln4 = 4f64.ln();
        let all = (1.0 + (ln4 - 1.0).powi(2)) / 4.0;
        let got = scalar(msle(estimated.clone(), measured.clone()));
        assert!((got - all).abs() < 1e-6, "{got} vs {all}");
        // Masked: the third value (error (ln 4 - 1)²) is left out, and the
        // mean is over the three counted ones.
        let mask = t([1.0, 1.0, 0.0, 1.0]);
        let got = scalar(masked_msle(estimated.clone(), measured.clone(), mask));
        assert!((got - 1.0 / 3.0).abs() < 1e-6, "{got}");
        // Nothing counted: 0, not NaN.
        let none = t([0.0; 4]);
        assert_eq!(scalar(masked_msle(estimated, measured, none)), 0.0);
    }
}
