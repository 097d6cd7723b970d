//! The linear clock most of a device's time pairs agree with, found before
//! any least-squares fit: one jump paired with the wrong one (an activity's
//! hop taken for a sync jump, a flight read late) would bend such a fit, and
//! the drift check would then refuse the whole take.

use serde::Serialize;

use crate::clock::{ClockModel, fit_line};
use crate::error::SyncError;
use crate::fit::MAX_DRIFT_PPM;

/// One `(device, suit)` time pair with how far from a clock it may lie and
/// still agree with it, seconds, and its say in the vote: the sync jumps
/// (framed by quiet standing, double-leg) outweigh an activity's hops, whose
/// flights are found less sharply.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Point {
    pub(crate) device_s: f64,
    pub(crate) suit_s: f64,
    pub(crate) tolerance_s: f64,
    pub(crate) weight: f64,
}

/// The clock the most points agree with, and which do.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Consensus {
    pub(crate) model: ClockModel,
    /// Indices of the points within their tolerance of `model`, in input order.
    pub(crate) inliers: Vec<usize>,
    /// The others, in input order.
    pub(crate) outliers: Vec<usize>,
}

/// A time pair left out of a clock because it disagreed with the one the
/// others agree on.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RejectedAnchor {
    /// "insoles" for a jump pairing (both insoles' summed load), else the
    /// insole whose force match it was.
    pub device: String,
    /// The jump's flight centre on the device's clock, and where the pair put
    /// it on the suit's, seconds.
    pub device_s: f64,
    pub suit_s: f64,
    /// How far the pair lies from the consensus clock, ms.
    pub miss_ms: f64,
}

/// The clock that the most `points` agree with, among those with a drift
/// within `max_drift_ppm`: every two points with distinct device times propose
/// the line through them and every point its offset at zero drift (a take
/// holds a handful of anchors, so every pair is tried and nothing is drawn at
/// random). The greater weight of agreeing points wins, then the smaller sum
/// of their squared residuals. The winner is refitted through its inliers (unweighted), and the
/// inliers taken again about the refit while its drift stays within bounds.
/// `None` for no point.
pub(crate) fn consensus(points: &[Point], max_drift_ppm: f64) -> Option<Consensus> {
    let mut proposals: Vec<ClockModel> = points
        .iter()
        .map(|p| ClockModel::through(&[(p.device_s, p.suit_s)]))
        .collect();
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            if (b.device_s - a.device_s).abs() > 1e-6 {
                proposals.push(ClockModel::through(&[
                    (a.device_s, a.suit_s),
                    (b.device_s, b.suit_s),
                ]));
            }
        }
    }
    let mut best: Option<(f64, f64, ClockModel)> = None;
    for m in proposals
        .into_iter()
        .filter(|m| m.drift_ppm.abs() <= max_drift_ppm)
    {
        let (_, w, ss) = agreeing(points, &m);
        let better = best
            .as_ref()
            .is_none_or(|(bw, bs, _)| w > *bw || (w == *bw && ss < *bs));
        if better {
            best = Some((w, ss, m));
        }
    }
    let (_, _, mut model) = best?;
    let (mut inliers, weight, _) = agreeing(points, &model);
    let line: Vec<(f64, f64, f64)> = inliers
        .iter()
        .map(|&k| (points[k].device_s, points[k].suit_s, 1.0))
        .collect();
    if let Some(refit) = fit_line(&line).filter(|r| r.drift_ppm.abs() <= max_drift_ppm) {
        let (again, w, _) = agreeing(points, &refit);
        if w >= weight {
            (model, inliers) = (refit, again);
        }
    }
    let outliers = (0..points.len()).filter(|k| !inliers.contains(k)).collect();
    Some(Consensus {
        model,
        inliers,
        outliers,
    })
}

/// The consensus of a device's `points` within [`MAX_DRIFT_PPM`], resting on
/// two points or more where there are two or more; else the error: an
/// implausible drift where one line passes through all of them, and otherwise
/// the anchors that agree on nothing, named. `None` for no point.
pub(crate) fn consistent(
    take: &str,
    device: &str,
    points: &[Point],
) -> Result<Option<Consensus>, SyncError> {
    let Some(c) = consensus(points, MAX_DRIFT_PPM) else {
        return Ok(None);
    };
    if c.inliers.len() >= 2 || points.len() < 2 {
        return Ok(Some(c));
    }
    if collinear(points) {
        let line = consensus(points, f64::INFINITY).map_or(0.0, |l| l.model.drift_ppm);
        return Err(SyncError::Drift {
            take: take.to_string(),
            device: device.to_string(),
            drift_ppm: line,
            seen: describe(points),
        });
    }
    Err(SyncError::Inconsistent {
        take: take.to_string(),
        device: device.to_string(),
        count: points.len(),
        seen: describe(points),
    })
}

/// The points within their tolerance of `m`, their summed weight, and the
/// sum of their squared residuals (s²).
fn agreeing(points: &[Point], m: &ClockModel) -> (Vec<usize>, f64, f64) {
    let (mut w, mut ss) = (0.0, 0.0);
    let inliers = points
        .iter()
        .enumerate()
        .filter(|(_, p)| {
            let r = p.suit_s - m.to_suit(p.device_s);
            let ok = r.abs() <= p.tolerance_s;
            if ok {
                w += p.weight;
                ss += r * r;
            }
            ok
        })
        .map(|(k, _)| k)
        .collect();
    (inliers, w, ss)
}

/// Whether one line (of any drift) passes within tolerance of every point:
/// then the points agree with each other and only the drift is implausible.
pub(crate) fn collinear(points: &[Point]) -> bool {
    consensus(points, f64::INFINITY).is_some_and(|c| c.outliers.is_empty())
}

/// What a device's anchors were, for an error that names them.
pub(crate) fn describe(points: &[Point]) -> String {
    points
        .iter()
        .map(|p| format!("insole {:.3} s / suit {:.3} s", p.device_s, p.suit_s))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The outliers of `c` as the report lists them.
pub(crate) fn rejected(device: &str, points: &[Point], c: &Consensus) -> Vec<RejectedAnchor> {
    c.outliers
        .iter()
        .map(|&k| RejectedAnchor {
            device: device.to_string(),
            device_s: points[k].device_s,
            suit_s: points[k].suit_s,
            miss_ms: (points[k].suit_s - c.model.to_suit(points[k].device_s)) * 1000.0,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const TRUTH: ClockModel = ClockModel {
        offset_s: 3.2,
        drift_ppm: 80.0,
    };

    /// Points on [`TRUTH`] at `device_s`, each `miss_s` off it, 3 ms tolerance.
    fn points(device_s: &[f64], miss_s: &[f64]) -> Vec<Point> {
        device_s
            .iter()
            .zip(miss_s)
            .map(|(&d, &m)| Point {
                device_s: d,
                suit_s: TRUTH.to_suit(d) + m,
                tolerance_s: 0.003,
                weight: 1.0,
            })
            .collect()
    }

    #[test]
    fn one_wrong_pair_among_seven_is_rejected_and_the_drift_kept() {
        // A hop 480 ms off (the neighbouring one) at 70 s; the rest within
        // ±0.5 ms of the truth.
        let p = points(
            &[5.0, 20.0, 35.0, 50.0, 70.0, 85.0, 100.0],
            &[0.0002, -0.0003, 0.0001, 0.0, 0.48, -0.0001, 0.0002],
        );
        let c = consensus(&p, 500.0).unwrap();
        assert_eq!(c.inliers, vec![0, 1, 2, 3, 5, 6]);
        assert_eq!(c.outliers, vec![4]);
        // The unweighted line through the six: its drift within 1 ppm of 80.
        assert!((c.model.drift_ppm - 80.0).abs() < 1.0, "{:?}", c.model);
        assert!((c.model.to_suit(50.0) - TRUTH.to_suit(50.0)).abs() < 3e-4);
        let r = rejected("insoles", &p, &c);
        assert_eq!(r.len(), 1);
        assert_eq!((r[0].device.as_str(), r[0].device_s), ("insoles", 70.0));
        assert!((r[0].miss_ms - 480.0).abs() < 0.5, "{r:?}");
    }

    #[test]
    fn two_consistent_anchors_outvote_scattered_wrong_ones() {
        // Five wrong pairs, each off by its own amount (no two on one line
        // within 500 ppm), and the two sync jumps on the truth.
        let p = points(
            &[4.0, 12.0, 19.0, 27.0, 33.0, 41.0, 96.0],
            &[0.0, 0.45, -0.31, 0.52, -0.12, 0.27, 0.0],
        );
        let c = consensus(&p, 500.0).unwrap();
        assert_eq!(c.inliers, vec![0, 6]);
        assert_eq!(c.outliers, vec![1, 2, 3, 4, 5]);
        assert!((c.model.drift_ppm - 80.0).abs() < 1e-6, "{:?}", c.model);
        assert!((c.model.offset_s - 3.2).abs() < 1e-9);
    }

    #[test]
    fn the_sync_jumps_outweigh_hops_that_agree_on_another_clock() {
        // Four hops whose flights read 40 ms late, and the two sync jumps on
        // the truth: by count the hops would win.
        let mut p = points(
            &[4.0, 8.0, 9.0, 20.0, 21.0, 26.0],
            &[0.0, 0.04, 0.04, 0.04, 0.04, 0.0],
        );
        for k in [0, 5] {
            p[k].weight = 5.0;
        }
        let c = consensus(&p, 500.0).unwrap();
        assert_eq!((c.inliers, c.outliers), (vec![0, 5], vec![1, 2, 3, 4]));
        assert!((c.model.drift_ppm - 80.0).abs() < 1e-6, "{:?}", c.model);
    }

    #[test]
    fn anchors_that_agree_on_no_plausible_clock_leave_one() {
        // Each pair of them implies more than 500 ppm against the others.
        let p = points(&[5.0, 50.0, 95.0], &[0.0, 0.2, -0.1]);
        let c = consensus(&p, 500.0).unwrap();
        assert_eq!(c.inliers.len(), 1, "{c:?}");
        assert!(!collinear(&p));
        assert_eq!(
            describe(&p[..2]),
            "insole 5.000 s / suit 8.200 s, insole 50.000 s / suit 53.404 s"
        );
        // A clock 2000 ppm fast agrees with itself: collinear, only implausible.
        let fast: Vec<Point> = [5.0, 50.0, 95.0]
            .iter()
            .map(|&d| Point {
                device_s: d,
                suit_s: d * 1.002,
                tolerance_s: 0.003,
                weight: 1.0,
            })
            .collect();
        assert_eq!(consensus(&fast, 500.0).unwrap().inliers.len(), 1);
        assert!(collinear(&fast));
        assert!(consensus(&[], 500.0).is_none());
    }

    #[test]
    fn fewer_than_two_consistent_anchors_fail_naming_them() {
        let p = points(&[5.0, 50.0, 95.0], &[0.0, 0.2, -0.1]);
        let err = consistent("hops", "left insole", &p).unwrap_err();
        let SyncError::Inconsistent {
            count, ref seen, ..
        } = err
        else {
            panic!("{err}")
        };
        assert_eq!(count, 3);
        assert_eq!(
            seen,
            "insole 5.000 s / suit 8.200 s, insole 50.000 s / suit 53.404 s, \
             insole 95.000 s / suit 98.108 s"
        );
        assert!(
            err.to_string().starts_with(
                "take hops: no two of the 3 jump anchors of the left insole agree on a clock"
            ),
            "{err}"
        );
        // Two anchors 2000 ppm apart agree with each other: the drift is what fails.
        let fast = points(&[5.0, 95.0], &[0.0, 0.18]);
        let err = consistent("fast", "insoles", &fast).unwrap_err();
        let SyncError::Drift { drift_ppm, .. } = err else {
            panic!("{err}")
        };
        assert!((drift_ppm - 2080.0).abs() < 1e-3, "{drift_ppm}");
        // One anchor: an offset only, not an error.
        let one = consistent("one", "insoles", &p[..1]).unwrap().unwrap();
        assert_eq!((one.inliers.clone(), one.model.drift_ppm), (vec![0], 0.0));
        // Three with one 300 ms off: two kept.
        let seven = points(&[5.0, 20.0, 35.0], &[0.0, 0.0, 0.3]);
        let c = consistent("t", "insoles", &seven).unwrap().unwrap();
        assert_eq!(c.outliers, vec![2]);
    }
}
