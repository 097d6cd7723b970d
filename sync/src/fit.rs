//! Each insole's clock against the suit's: anchored at the sync jumps by
//! matching the forces around them, refined by whole-take windows where they
//! agree with the jumps, and checked for drift and overlap.

use crate::clock::{self, Anchor, ClockFit, ClockModel, ClockSource, GyroState};
use crate::consensus::{self, Point, RejectedAnchor};
use crate::detect::{self, JumpEvent};
use crate::error::SyncError;
use crate::force::SuitForce;
use crate::insole::Insole;
use crate::pairing::JumpPair;
use crate::track::MotionTrack;
use crate::{gyro_state, matching, signal};

/// The largest clock drift believed, ppm: beyond it a fit is an error.
pub(crate) const MAX_DRIFT_PPM: f64 = 500.0;
/// How far a jump's force-matched anchor may lie from the clock the others
/// agree on, beyond three of its standard errors, seconds: the sync's own
/// error bound (95th percentile 3 ms).
pub(crate) const ANCHOR_TOLERANCE_S: f64 = 0.003;
/// The least an insole's recording must overlap the suit's, seconds.
pub(crate) const MIN_OVERLAP_S: f64 = 5.0;
/// Whole-take matching windows, seconds (half overlapping).
pub(crate) const WINDOW_S: f64 = 2.0;
/// The drift an insole clock may have against the suit's when a take has one
/// jump and so cannot measure it, ppm (one standard deviation, for the
/// expected error).
pub(crate) const DRIFT_PRIOR_PPM: f64 = 100.0;

/// An insole's clock from the jumps alone, with the anchors it rests on.
pub(crate) struct JumpFit {
    pub(crate) model: ClockModel,
    /// The line through the anchors, with its errors (two anchors or more).
    line: Option<clock::LineFit>,
    anchors: Vec<Anchor>,
    /// The insole's own flights at the sync jumps.
    pub(crate) own: Vec<JumpEvent>,
    refinement_ms: Vec<f64>,
    scores: Vec<f64>,
    imu_lag_ms: Option<f64>,
    /// Anchors left out: off the clock the others agree on.
    pub(crate) rejected: Vec<RejectedAnchor>,
}

/// This insole's own flight nearest a joint one (within 0.1 s), else the joint.
pub(crate) fn own_flight(d: &Insole<'_>, j: JumpEvent) -> JumpEvent {
    d.flights
        .iter()
        .filter(|f| (f.takeoff_s - j.takeoff_s).abs() < 0.1)
        .min_by(|a, b| {
            (a.takeoff_s - j.takeoff_s)
                .abs()
                .total_cmp(&(b.takeoff_s - j.takeoff_s).abs())
        })
        .map_or(j, |f| JumpEvent {
            takeoff_s: f.takeoff_s,
            landing_s: f.landing_s,
            quality: j.quality,
        })
}

/// Where an insole's force matches the suit's around one of its flights.
pub(crate) fn jump_match(
    suit: &SuitForce,
    d: &Insole<'_>,
    j: &JumpEvent,
    model: &ClockModel,
    span_ms: i32,
) -> Option<(Anchor, f64)> {
    let window = (j.takeoff_s - 0.5, j.landing_s + 0.5);
    let m = matching::match_one(suit, &d.track.time_s, &d.force, window, model, span_ms)?;
    let centre = j.centre_s();
    Some((
        Anchor {
            device_s: centre,
            suit_s: model.to_suit(centre) + m.lag_s,
            sigma_s: m.sigma_s.max(1e-5),
        },
        m.r2,
    ))
}

/// Anchors an insole's clock at the jumps: its own pressure flight nearest each
/// sync jump pairs its edges with the suit's, then its force is matched against
/// the suit's around it (twice, so that the second match is centred). Every
/// other jump both devices saw (an activity of jumps) adds an anchor where
/// its match is clean.
pub(crate) fn jump_anchors(
    take: &str,
    suit: &SuitForce,
    d: &Insole<'_>,
    pairs: &[JumpPair],
    matched: &[JumpPair],
) -> Result<JumpFit, SyncError> {
    let own: Vec<JumpPair> = pairs.iter().map(|&(s, j)| (s, own_flight(d, j))).collect();
    let edges = ClockModel::through(
        &own.iter()
            .map(|(s, j)| (j.centre_s(), s.centre_s()))
            .collect::<Vec<_>>(),
    );
    let mut model = edges;
    let mut anchors = Vec::new();
    let mut scores = Vec::new();
    for span in [40, 8] {
        anchors.clear();
        scores.clear();
        for (s, j) in &own {
            match jump_match(suit, d, j, &model, span) {
                Some((a, r2)) => {
                    anchors.push(a);
                    scores.push(r2);
                }
                None => {
                    // No match: the flight edges alone, weighed as such.
                    anchors.push(Anchor {
                        device_s: j.centre_s(),
                        suit_s: s.centre_s(),
                        sigma_s: 0.005,
                    });
                    scores.push(0.0);
                }
            }
        }
        model = ClockModel::through(
            &anchors
                .iter()
                .map(|a| (a.device_s, a.suit_s))
                .collect::<Vec<_>>(),
        );
    }
    let refinement_ms = anchors
        .iter()
        .map(|a| (a.suit_s - edges.to_suit(a.device_s)) * 1000.0)
        .collect();
    let first_last: Vec<f64> = own.iter().map(|(s, _)| s.takeoff_s).collect();
    for &(s, j) in matched {
        if first_last.iter().any(|t| (t - s.takeoff_s).abs() < 1e-9) {
            continue;
        }
        if let Some((a, r2)) = jump_match(suit, d, &own_flight(d, j), &model, 8)
            && r2 >= 0.95
        {
            anchors.push(a);
        }
    }
    // The anchors at the clock's own jumps (the first `own.len()`) outweigh
    // the activity's together.
    let points: Vec<Point> = anchors
        .iter()
        .enumerate()
        .map(|(k, a)| Point {
            device_s: a.device_s,
            suit_s: a.suit_s,
            tolerance_s: ANCHOR_TOLERANCE_S + 3.0 * a.sigma_s,
            weight: if k < own.len() {
                anchors.len() as f64
            } else {
                1.0
            },
        })
        .collect();
    let mut rejected = Vec::new();
    if let Some(c) = consensus::consistent(take, d.name, &points)? {
        rejected = consensus::rejected(d.name, &points, &c);
        anchors = c.inliers.iter().map(|&k| anchors[k]).collect();
    }
    let line = (anchors.len() >= 2)
        .then(|| clock::fit_anchors(&anchors))
        .flatten();
    if let Some(l) = &line {
        model = l.model;
    }
    if model.drift_ppm.abs() > MAX_DRIFT_PPM {
        return Err(SyncError::Drift {
            take: take.to_string(),
            device: d.name.to_string(),
            drift_ppm: model.drift_ppm,
            seen: own
                .iter()
                .map(|(s, j)| format!("suit {:.3} s / insole {:.3} s", s.centre_s(), j.centre_s()))
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    Ok(JumpFit {
        model,
        line,
        anchors,
        imu_lag_ms: imu_lag_ms(d, &own),
        own: own.into_iter().map(|p| p.1).collect(),
        refinement_ms,
        scores,
        rejected,
    })
}

/// How much later the insole's accelerometer sees each jump's free fall than
/// its pressures see the flight, on its own clock, ms (mean over the jumps).
pub(crate) fn imu_lag_ms(d: &Insole<'_>, own: &[JumpPair]) -> Option<f64> {
    let g = signal::insole_g(d.track);
    let falls = detect::flights(&d.track.time_s, &g);
    let lags: Vec<f64> = own
        .iter()
        .filter_map(|(_, j)| {
            falls
                .iter()
                .map(|f| 0.5 * (f.takeoff_s + f.landing_s) - j.centre_s())
                .filter(|l| l.abs() < 0.08)
                .min_by(|a, b| a.abs().total_cmp(&b.abs()))
        })
        .collect();
    (!lags.is_empty()).then(|| lags.iter().sum::<f64>() / lags.len() as f64 * 1000.0)
}

/// Anchors of both insoles from 2 s windows across the take where both forces
/// together explain the suit's (score >= 0.9), around the jumps' clocks.
pub(crate) fn window_anchors(
    suit: &SuitForce,
    devices: [&Insole<'_>; 2],
    models: [ClockModel; 2],
) -> [Vec<Anchor>; 2] {
    let sides = [0, 1].map(|k| matching::Side {
        t: &devices[k].track.time_s,
        force: &devices[k].force,
        model: models[k],
    });
    let span = |k: usize| {
        let t = &devices[k].track.time_s;
        (models[k].to_suit(t[0]), models[k].to_suit(t[t.len() - 1]))
    };
    let (a0, a1) = (span(0).0.max(span(1).0), span(0).1.min(span(1).1));
    let mut out = [Vec::new(), Vec::new()];
    let mut a = a0;
    while a + WINDOW_S <= a1 {
        let w = (a, a + WINDOW_S);
        a += WINDOW_S / 2.0;
        let Some(m) = matching::match_both(suit, [&sides[0], &sides[1]], w, 6) else {
            continue;
        };
        if m[0].r2 < 0.9 {
            continue;
        }
        let centre = 0.5 * (w.0 + w.1);
        for k in 0..2 {
            if m[k].sigma_s > 0.003 || m[k].lag_s.abs() > 0.0055 {
                continue;
            }
            out[k].push(Anchor {
                device_s: models[k].from_suit(centre),
                suit_s: centre + m[k].lag_s,
                sigma_s: m[k].sigma_s.max(1e-5),
            });
        }
    }
    out
}

/// The insole's final clock: the jumps and the windows together where they
/// agree at the jumps within their errors, the jumps alone otherwise.
pub(crate) fn final_fit(
    take: &str,
    d: &Insole<'_>,
    jumps: &JumpFit,
    windows: &[Anchor],
    notes: &mut Vec<String>,
) -> Result<ClockFit, SyncError> {
    let (first, last) = (
        jumps.own.first().map_or(0.0, |j| j.centre_s()),
        jumps.own.last().map_or(0.0, |j| j.centre_s()),
    );
    let eval = [first, 0.5 * (first + last), last];
    let jumps_only = match (&jumps.line, jumps.anchors.as_slice()) {
        (Some(l), _) => eval.iter().map(|x| l.sigma_at(*x)).fold(0.0, f64::max),
        (None, [a]) => {
            // Offset only: the drift it could not see grows the error away from
            // the jump, to the ends of the recording.
            let t = &d.track.time_s;
            let far = (t[0] - a.device_s)
                .abs()
                .max((t[t.len() - 1] - a.device_s).abs());
            (a.sigma_s.powi(2) + (far * DRIFT_PRIOR_PPM * 1e-6).powi(2)).sqrt()
        }
        _ => f64::INFINITY,
    };
    let mut all = jumps.anchors.clone();
    all.extend_from_slice(windows);
    let whole = (windows.len() >= 3 && jumps.own.len() >= 2)
        .then(|| clock::fit_anchors(&all))
        .flatten();
    // The whole-take model must explain the jumps as well as they explain
    // themselves: within three standard errors of each, and no scatter
    // beyond what the anchors' errors allow.
    let agrees = whole.is_some_and(|w| {
        w.chi2 < 9.0
            && jumps.anchors.iter().all(|a| {
                let miss = (w.model.to_suit(a.device_s) - a.suit_s).abs();
                miss <= 3.0 * (a.sigma_s.powi(2) + w.sigma_at(a.device_s).powi(2)).sqrt() + 2e-4
            })
    });
    let (model, source, sigma, residual) = match whole {
        Some(w) if agrees => {
            let s = eval.iter().map(|x| w.sigma_at(*x)).fold(0.0, f64::max);
            (w.model, ClockSource::WholeTake, s, w.residual_rms_s)
        }
        _ => {
            if windows.len() >= 3 {
                notes.push(format!(
                    "{}: the whole-take matches ({} windows) disagree with the jumps; the clock rests on the jumps",
                    d.name,
                    windows.len()
                ));
            }
            let residual = all
                .iter()
                .map(|a| (a.suit_s - jumps.model.to_suit(a.device_s)).powi(2))
                .sum::<f64>()
                / all.len().max(1) as f64;
            (jumps.model, ClockSource::Jumps, jumps_only, residual.sqrt())
        }
    };
    if model.drift_ppm.abs() > MAX_DRIFT_PPM {
        return Err(SyncError::Drift {
            take: take.to_string(),
            device: d.name.to_string(),
            drift_ppm: model.drift_ppm,
            seen: format!("{} anchors", all.len()),
        });
    }
    let gyro = gyro_state(d.track);
    if gyro != GyroState::Present {
        notes.push(format!(
            "{}: angular rate {}; not needed, the clock is matched on the pressures",
            d.name,
            match gyro {
                GyroState::Absent => "absent",
                _ => "flat",
            }
        ));
    }
    Ok(ClockFit {
        model,
        jumps_used: jumps.anchors.len(),
        drift_estimated: jumps.anchors.len() >= 2 || source == ClockSource::WholeTake,
        source,
        refinement_ms: jumps.refinement_ms.clone(),
        match_score: jumps.scores.clone(),
        windows_used: if source == ClockSource::WholeTake {
            windows.len()
        } else {
            0
        },
        residual_ms: residual * 1000.0,
        expected_error_ms: Some(2.0 * sigma * 1000.0),
        imu_lag_ms: jumps.imu_lag_ms,
        gyro,
    })
}

pub(crate) fn check_overlap(
    take: &str,
    d: &Insole<'_>,
    model: &ClockModel,
    motion: &MotionTrack,
) -> Result<(), SyncError> {
    let t = &d.track.time_s;
    let first = model.to_suit(t.first().copied().unwrap_or(0.0));
    let last = model.to_suit(t.last().copied().unwrap_or(0.0));
    let overlap = last.min(motion.end_s()) - first.max(motion.time_s(0));
    if overlap < MIN_OVERLAP_S {
        return Err(SyncError::Overlap {
            take: take.to_string(),
            device: d.name.to_string(),
            overlap_s: overlap.max(0.0),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use underfoot_drivers::Side;
    use underfoot_sim::Activity;

    use super::*;
    use crate::detect::Flight;
    use crate::pairing::paired_jumps;
    use crate::simulated::{simulated, track};

    fn suit() -> SuitForce {
        SuitForce {
            t0_s: 0.0,
            rate_hz: 240.0,
            values: vec![1.0; 10],
            valid: vec![true; 10],
            source: crate::force::AccelerationSource::CentreOfMass,
            sigma_s: 0.015,
        }
    }

    #[test]
    fn an_insole_takes_its_own_flight_nearest_the_joint_one() {
        let t = track(Side::Left, 0.0, &[500.0; 100]);
        let mut d = Insole::new(&t, &suit());
        d.flights = vec![
            Flight {
                takeoff_s: 4.96,
                landing_s: 5.3,
                min_g: 0.0,
            },
            Flight {
                takeoff_s: 5.03,
                landing_s: 5.4,
                min_g: 0.0,
            },
        ];
        let joint = JumpEvent {
            takeoff_s: 5.02,
            landing_s: 5.36,
            quality: 0.7,
        };
        let own = own_flight(&d, joint);
        assert_eq!(
            (own.takeoff_s, own.landing_s, own.quality),
            (5.03, 5.4, 0.7)
        );
        let far = JumpEvent {
            takeoff_s: 9.0,
            ..joint
        };
        assert_eq!(own_flight(&d, far), far);
    }

    /// Anchors on the clock `t_suit = t (1 + 50e-6) + 2 s`, `sigma_s` each.
    fn anchors(device_s: &[f64], sigma_s: f64, miss_s: f64) -> Vec<Anchor> {
        let truth = ClockModel {
            offset_s: 2.0,
            drift_ppm: 50.0,
        };
        device_s
            .iter()
            .map(|&d| Anchor {
                device_s: d,
                suit_s: truth.to_suit(d) + miss_s,
                sigma_s,
            })
            .collect()
    }

    fn jump_fit(anchors: Vec<Anchor>) -> JumpFit {
        let line = clock::fit_anchors(&anchors);
        let jump = |c: f64| JumpEvent {
            takeoff_s: c - 0.15,
            landing_s: c + 0.15,
            quality: 1.0,
        };
        JumpFit {
            model: line.expect("two anchors").model,
            line,
            own: anchors.iter().map(|a| jump(a.device_s)).collect(),
            anchors,
            refinement_ms: vec![0.1, -0.2],
            scores: vec![0.99, 0.98],
            imu_lag_ms: Some(4.0),
            rejected: Vec::new(),
        }
    }

    #[test]
    fn windows_that_agree_with_the_jumps_refine_the_clock() {
        let t = track(Side::Left, 0.0, &vec![500.0; 10_000]);
        let d = Insole::new(&t, &suit());
        let jumps = jump_fit(anchors(&[5.0, 95.0], 2e-4, 0.0));
        let windows = anchors(&[10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0], 1e-3, 0.0);
        let mut notes = Vec::new();
        let fit = final_fit("t", &d, &jumps, &windows, &mut notes).unwrap();
        assert_eq!(fit.source, ClockSource::WholeTake);
        assert_eq!((fit.jumps_used, fit.windows_used), (2, 8));
        assert!(
            (fit.model.drift_ppm - 50.0).abs() < 1e-6 && (fit.model.offset_s - 2.0).abs() < 1e-9
        );
        assert!(fit.residual_ms.abs() < 1e-6 && fit.drift_estimated);
        // Twice the largest standard error of the weighted line at the jumps
        // and between them: at the last jump, 45.7 s from the weighted mean
        // device time (49.3 s), sqrt(1 / 5.8e7 + 45.7² / 1.056e11) s = 0.192 ms.
        let e = fit.expected_error_ms.unwrap();
        assert!((e - 0.3847).abs() < 1e-3, "{e}");
        assert_eq!(fit.imu_lag_ms, Some(4.0));
        assert_eq!(fit.gyro, GyroState::Flat);
        assert_eq!(notes.len(), 1, "{notes:?}");
    }

    #[test]
    fn windows_that_disagree_leave_the_clock_on_the_jumps() {
        let t = track(Side::Right, 0.0, &vec![500.0; 10_000]);
        let d = Insole::new(&t, &suit());
        let jumps = jump_fit(anchors(&[5.0, 95.0], 2e-4, 0.0));
        // 5 ms off the jumps' line, twenty-five standard errors.
        let windows = anchors(
            &[10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0],
            2e-4,
            0.005,
        );
        let mut notes = Vec::new();
        let fit = final_fit("t", &d, &jumps, &windows, &mut notes).unwrap();
        assert_eq!(fit.source, ClockSource::Jumps);
        assert_eq!(fit.windows_used, 0);
        assert_eq!(fit.model, jumps.model);
        // The residual over all ten anchors: 8 of them 5 ms off, sqrt(0.8) x 5 ms.
        assert!(
            (fit.residual_ms - 0.8f64.sqrt() * 5.0).abs() < 1e-6,
            "{}",
            fit.residual_ms
        );
        assert!(notes[0].contains("disagree"), "{notes:?}");
    }

    #[test]
    fn a_drift_beyond_500_ppm_is_an_error() {
        let t = track(Side::Left, 0.0, &vec![500.0; 10_000]);
        let d = Insole::new(&t, &suit());
        let mut a = anchors(&[5.0, 95.0], 2e-4, 0.0);
        // 90 ms more over 90 s: 1000 ppm more.
        a[1].suit_s += 0.09;
        let err = final_fit("t", &d, &jump_fit(a), &[], &mut Vec::new()).unwrap_err();
        let SyncError::Drift { drift_ppm, .. } = err else {
            panic!("{err}")
        };
        assert!((drift_ppm - 1050.0).abs() < 1e-3, "{drift_ppm}");
    }

    #[test]
    fn a_simulated_take_is_anchored_at_its_jumps_within_a_millisecond() {
        let (take, motion, tracks) = simulated(Activity::Walk, 20.0, 12);
        let suit = SuitForce::new(&motion);
        let mut d = [
            Insole::new(&tracks[0], &suit),
            Insole::new(&tracks[1], &suit),
        ];
        let pairs = paired_jumps("walk", &motion, &suit, &mut d)
            .unwrap()
            .matched;
        let jumps = [0, 1].map(|k| jump_anchors("walk", &suit, &d[k], &pairs, &pairs).unwrap());
        let windows = window_anchors(&suit, [&d[0], &d[1]], [jumps[0].model, jumps[1].model]);
        for (k, side) in [Side::Left, Side::Right].into_iter().enumerate() {
            let truth = take.schedule.timing(side).clock;
            assert_eq!(jumps[k].anchors.len(), 2);
            // The bounds of issue 4 (1 ms median, 3 ms 95th percentile): each
            // jump anchor within 2 ms of the truth; the windows (some biased
            // by a jump or a turn, which the final fit weighs) within 1 ms at
            // the median.
            for a in &jumps[k].anchors {
                let miss = (truth.to_suit(a.device_s) - a.suit_s).abs();
                assert!(miss < 0.002, "{side:?}: {miss} s at {a:?}");
            }
            let misses: Vec<f64> = windows[k]
                .iter()
                .map(|a| (truth.to_suit(a.device_s) - a.suit_s).abs())
                .collect();
            assert!(misses.len() >= 5, "{side:?}: {misses:?}");
            let median = underfoot_drivers::quantile::median(&misses).unwrap();
            assert!(median < 0.001, "{side:?}: {misses:?}");
            let fit = final_fit("walk", &d[k], &jumps[k], &windows[k], &mut Vec::new()).unwrap();
            let e = take.clock_errors(side, fit.model.offset_s, fit.model.drift_ppm);
            assert!(e.timing_ms.iter().all(|x| x.abs() < 2.0), "{side:?}: {e:?}");
            check_overlap("walk", &d[k], &fit.model, &motion).unwrap();
            // 3.5 s before the suit's end: too little overlap.
            let t = &d[k].track.time_s;
            let late = ClockModel {
                offset_s: motion.time_s(0) + 3.5 - t[t.len() - 1],
                drift_ppm: 0.0,
            };
            let err = check_overlap("walk", &d[k], &late, &motion).unwrap_err();
            let SyncError::Overlap { overlap_s, .. } = err else {
                panic!("{err}")
            };
            assert!((overlap_s - 3.5).abs() < 1e-9, "{overlap_s}");
        }
    }
}
