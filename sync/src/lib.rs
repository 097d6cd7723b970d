//! underfoot-sync: aligns a take's three devices (the suit and two insoles),
//! which share no clock.
//!
//! What the dataset needs aligned is the pressures with the motion, so the
//! alignment rests on the one quantity both sides measure without a sensor
//! model: the vertical force under the body ([`force`]). The insoles read it;
//! the suit implies it as `m (g + a_z)` of the centre of mass. The
//! double-leg jumps at the start and end of a take are found as flights in
//! both (force near 0), paired across devices, and each insole's clock
//! `t_suit = t_insole * (1 + drift) + offset` is anchored at them by matching
//! the low-passed forces ([`matching`]); matches over the whole take (both
//! insoles at once, since walking loads the feet in turn) refine it where
//! they explain the data as well as the jumps do. The insole IMU's delay
//! against its pressures is measured, not assumed. The take is then
//! resampled onto a 100 Hz suit timeline (slerp for orientations, linear
//! elsewhere, short insole gaps filled and flagged) and trimmed to the
//! activity. UnderPressure's `sync.csv` can replace detection, and a detected
//! alignment can be written as one.

pub mod clock;
pub mod detect;
pub mod error;
pub mod force;
pub mod matching;
pub mod resample;
pub mod signal;
pub mod track;
pub mod trim;

use serde::Serialize;
use underfoot_drivers::underpressure::{Span, SyncSpans};

use clock::{Anchor, ClockSource, GyroState};
pub use clock::{ClockFit, ClockModel};
pub use detect::JumpEvent;
pub use error::SyncError;
use force::SuitForce;
pub use resample::{AlignedInsole, AlignedTake, MissingSpan};
pub use track::{InsoleTrack, MotionTrack, open_take, read_take};

/// Rate of the aligned timeline, Hz (the insoles').
pub const ALIGNED_RATE_HZ: f64 = 100.0;
const MAX_DRIFT_PPM: f64 = 500.0;
const MIN_OVERLAP_S: f64 = 5.0;
/// Whole-take matching windows, seconds (half overlapping).
const WINDOW_S: f64 = 2.0;
/// The drift an insole clock may have against the suit's when a take has one
/// jump and so cannot measure it, ppm (one standard deviation, for the
/// expected error).
const DRIFT_PRIOR_PPM: f64 = 100.0;
/// A take is flagged good when every insole's expected error is within this, ms.
pub const GOOD_EXPECTED_ERROR_MS: f64 = 2.0;

#[derive(Clone, Debug, PartialEq)]
pub struct SyncOptions {
    /// Insole gaps up to this many rows are filled linearly (UnderPressure fills
    /// every gap; real exports have gaps of 1-7 rows).
    pub max_gap_rows: usize,
    /// Trim the sync jumps and the quiet standing around them.
    pub trim: bool,
}

impl Default for SyncOptions {
    fn default() -> Self {
        SyncOptions {
            max_gap_rows: 10,
            trim: true,
        }
    }
}

/// A span of suit time, seconds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TimeSpan {
    pub start_s: f64,
    pub stop_s: f64,
}

/// Detected jumps per device, each on its own clock: the suit's from its
/// centre of mass, each insole's from its own pressures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Jumps {
    pub suit: Vec<JumpEvent>,
    pub left_insole: Vec<JumpEvent>,
    pub right_insole: Vec<JumpEvent>,
}

/// Everything about an alignment except the aligned samples.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SyncReport {
    pub take: String,
    /// "detected" or "sync.csv".
    pub method: String,
    pub left_insole: ClockFit,
    pub right_insole: ClockFit,
    pub jumps: Jumps,
    /// Where the suit's centre-of-mass acceleration came from.
    pub suit_acceleration: Option<force::AccelerationSource>,
    /// 0..1: 1 - (the larger expected error of the two insoles) / 5 ms, times
    /// the weakest jump detection; see `good`.
    pub quality: f64,
    /// Whether both insoles' expected errors are within
    /// [`GOOD_EXPECTED_ERROR_MS`] and every jump matched (score >= 0.9).
    pub good: bool,
    /// What the aligned take covers, and what was trimmed off either end.
    pub activity: TimeSpan,
    pub trimmed: Vec<TimeSpan>,
    pub frames: usize,
    pub missing: Vec<MissingSpan>,
    pub notes: Vec<String>,
}

#[derive(Clone, Debug)]
pub struct SyncResult {
    pub take: AlignedTake,
    pub report: SyncReport,
}

/// The state of an insole's angular-rate channels over its present rows.
pub fn gyro_state(track: &InsoleTrack) -> GyroState {
    let values: Vec<f32> = track
        .angular_rate_dps
        .iter()
        .zip(&track.present)
        .filter(|(_, p)| **p)
        .flat_map(|(v, _)| v.to_array())
        .filter(|x| x.is_finite())
        .collect();
    match values.first() {
        None => GyroState::Absent,
        Some(first) if values.iter().all(|x| x == first) => GyroState::Flat,
        Some(_) => GyroState::Present,
    }
}

/// A jump seen by the suit and by the insoles, each on its own clock.
type JumpPair = (JumpEvent, JumpEvent);

/// One insole's forces and events, on its own clock.
struct Insole<'a> {
    name: &'static str,
    track: &'a InsoleTrack,
    /// Total force per row, low-passed as the suit's (N, NaN where missing):
    /// for matching, only where the kernel had all its rows (a gap next to an
    /// edge would shift it); `detect_force` reads across short gaps.
    force: Vec<f32>,
    detect_force: Vec<f32>,
    /// Its own flights: its force below [`detect::FLIGHT_G`] of half the
    /// insoles' summed standing load.
    flights: Vec<detect::Flight>,
}

/// Aligns a take by detecting its sync jumps.
pub fn sync_take(
    take: &str,
    motion: &MotionTrack,
    insoles: [&InsoleTrack; 2],
    options: &SyncOptions,
) -> Result<SyncResult, SyncError> {
    let suit = SuitForce::new(motion);
    let mut devices = insoles.map(|track| {
        let raw = force::insole_force(track);
        let low = |coverage| force::lowpass_rows(&track.time_s, &raw, suit.sigma_s, coverage);
        Insole {
            name: if track.side == underfoot_drivers::Side::Left {
                "left insole"
            } else {
                "right insole"
            },
            track,
            force: low(0.98),
            detect_force: low(0.5),
            flights: Vec::new(),
        }
    });
    let (matched, sync_counts) = paired_jumps(take, motion, &suit, &mut devices)?;
    // The clock rests on the first and last matched jumps: the sync jumps when
    // both devices saw them.
    let pairs: Vec<JumpPair> = match matched.as_slice() {
        [one] => vec![*one],
        [first, .., last] => vec![*first, *last],
        [] => unreachable!("checked above"),
    };
    let mut notes = Vec::new();
    if pairs.len() < 2 {
        notes.push(format!(
            "one usable sync jump (suit {}, insoles {}): offsets only, drift not estimated",
            sync_counts[0], sync_counts[1]
        ));
    }
    let mut at_jumps = Vec::new();
    for d in &devices {
        at_jumps.push(jump_anchors(take, &suit, d, &pairs, &matched)?);
    }
    let windows = if pairs.len() >= 2 {
        window_anchors(
            &suit,
            [&devices[0], &devices[1]],
            [at_jumps[0].model, at_jumps[1].model],
        )
    } else {
        [Vec::new(), Vec::new()]
    };
    let mut fits = Vec::new();
    for (k, d) in devices.iter().enumerate() {
        let fit = final_fit(take, d, &at_jumps[k], &windows[k], &mut notes)?;
        check_overlap(take, d, &fit.model, motion)?;
        fits.push(fit);
    }
    let detection = pairs
        .iter()
        .map(|(s, i)| s.quality.min(i.quality))
        .fold(1.0, f64::min);
    let worst = fits
        .iter()
        .map(|f| f.expected_error_ms.unwrap_or(f64::INFINITY))
        .fold(0.0, f64::max);
    let quality = ((1.0 - worst / 5.0).clamp(0.0, 1.0) * detection).clamp(0.0, 1.0);
    let matched_all = fits.iter().all(|f| f.match_score.iter().all(|s| *s >= 0.9));
    let good = worst <= GOOD_EXPECTED_ERROR_MS && matched_all && pairs.len() >= 2;
    let suit_used: Vec<JumpEvent> = pairs.iter().map(|p| p.0).collect();
    let [left_fit, right_fit]: [ClockFit; 2] = fits.try_into().expect("two insoles");
    let span = if options.trim {
        trim::activity_span(motion, &suit_used)
    } else {
        (motion.time_s(0), motion.end_s())
    };
    let filled = motion.filled.iter().filter(|f| **f).count();
    if filled > 0 {
        notes.push(format!(
            "{filled} suit frames missing from the file were interpolated (slerp)"
        ));
    }
    let (aligned, missing, activity) = timeline(
        motion,
        insoles,
        [left_fit.model, right_fit.model],
        span,
        options,
    );
    let report = SyncReport {
        take: take.to_string(),
        method: "detected".into(),
        left_insole: left_fit,
        right_insole: right_fit,
        jumps: Jumps {
            suit: suit_used,
            left_insole: at_jumps[0].own.clone(),
            right_insole: at_jumps[1].own.clone(),
        },
        suit_acceleration: Some(suit.source),
        quality,
        good,
        trimmed: trimmed(motion, &activity),
        activity,
        frames: aligned.frames(),
        missing,
        notes,
    };
    Ok(SyncResult {
        take: aligned,
        report,
    })
}

/// The jumps both the suit and the insoles saw, paired across devices in time
/// order, with the number of sync jumps each side found; fills each insole's
/// own flights.
fn paired_jumps(
    take: &str,
    motion: &MotionTrack,
    suit: &SuitForce,
    devices: &mut [Insole<'_>; 2],
) -> Result<(Vec<JumpPair>, [usize; 2]), SyncError> {
    let (suit_t, suit_s) = suit.series();
    let suit_all = detect::body_jumps(&suit_t, &suit_s);
    let describe_suit = || {
        detect::describe_body(
            &format!("centre-of-mass force (from {:?})", suit.source),
            &suit_t,
            &suit_s,
            &suit_all,
        )
    };
    if detect::sync_jumps(&suit_all).is_empty() {
        return Err(SyncError::NoJump {
            take: take.to_string(),
            device: format!("suit ({})", motion.source),
            seen: describe_suit(),
        });
    }
    let (insole_s, level) = summed_load(take, devices)?;
    let insole_t = &devices[0].track.time_s;
    let insole_all = detect::body_jumps(insole_t, &insole_s);
    if detect::sync_jumps(&insole_all).is_empty() {
        return Err(SyncError::NoJump {
            take: take.to_string(),
            device: format!("insoles ({})", devices[0].track.source),
            seen: detect::describe_body("both insoles' load", insole_t, &insole_s, &insole_all),
        });
    }
    for d in devices.iter_mut() {
        let own: Vec<f32> = d.detect_force.iter().map(|f| f / (0.5 * level)).collect();
        d.flights = detect::flights(&d.track.time_s, &own);
    }
    // Hops and an activity's own jumps are flights too: the sync jumps are the
    // ones with quiet standing around them, and only where none of those pair
    // up are the others tried.
    let quiet = |all: &[JumpEvent]| -> Vec<JumpEvent> {
        all.iter().copied().filter(|j| j.quality > 0.2).collect()
    };
    let mut matched = match_jumps(&quiet(&suit_all), &quiet(&insole_all));
    if matched.is_empty() {
        matched = match_jumps(&suit_all, &insole_all);
    }
    if matched.is_empty() {
        return Err(SyncError::Disagree {
            take: take.to_string(),
            device: "insoles".into(),
            seen: format!(
                "no jump of the suit ({}) matches one of the insoles ({}) in flight time",
                describe_suit(),
                detect::describe_body("both insoles' load", insole_t, &insole_s, &insole_all)
            ),
        });
    }
    let counts = [
        detect::sync_jumps(&suit_all).len(),
        detect::sync_jumps(&insole_all).len(),
    ];
    Ok((matched, counts))
}

/// Both insoles' load per export row in multiples of its standing level, and
/// the level (N): a jump's flight is where both feet are unloaded at once.
fn summed_load(take: &str, devices: &[Insole<'_>; 2]) -> Result<(Vec<f32>, f32), SyncError> {
    let total: Vec<f32> = devices[0]
        .detect_force
        .iter()
        .zip(&devices[1].detect_force)
        .map(|(a, b)| a + b)
        .collect();
    let level = force::load_level(&total).ok_or_else(|| SyncError::NoJump {
        take: take.to_string(),
        device: format!("insoles ({})", devices[0].track.source),
        seen: "the insoles never carry a load together".into(),
    })?;
    Ok((total.iter().map(|f| f / level).collect(), level))
}

/// An insole's clock from the jumps alone, with the anchors it rests on.
struct JumpFit {
    model: ClockModel,
    /// The line through the anchors, with its errors (two anchors or more).
    line: Option<clock::LineFit>,
    anchors: Vec<Anchor>,
    /// The insole's own flights at the sync jumps.
    own: Vec<JumpEvent>,
    refinement_ms: Vec<f64>,
    scores: Vec<f64>,
    imu_lag_ms: Option<f64>,
}

/// This insole's own flight nearest a joint one (within 0.1 s), else the joint.
fn own_flight(d: &Insole<'_>, j: JumpEvent) -> JumpEvent {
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
fn jump_match(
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
fn jump_anchors(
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
    })
}

/// How much later the insole's accelerometer sees each jump's free fall than
/// its pressures see the flight, on its own clock, ms (mean over the jumps).
fn imu_lag_ms(d: &Insole<'_>, own: &[JumpPair]) -> Option<f64> {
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
fn window_anchors(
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
fn final_fit(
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

fn check_overlap(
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

/// The aligned take on suit seconds of a 100 Hz grid inside `span` and inside
/// every device's recording, with its missing spans and the span it covers.
fn timeline(
    motion: &MotionTrack,
    insoles: [&InsoleTrack; 2],
    models: [ClockModel; 2],
    span: (f64, f64),
    options: &SyncOptions,
) -> (AlignedTake, Vec<MissingSpan>, TimeSpan) {
    let mut lo = span.0.max(motion.time_s(0));
    let mut hi = span.1.min(motion.end_s());
    for (k, m) in models.iter().enumerate() {
        let t = &insoles[k].time_s;
        lo = lo.max(m.to_suit(t[0]));
        hi = hi.min(m.to_suit(t[t.len() - 1]));
    }
    let first = (lo * ALIGNED_RATE_HZ).ceil() as i64;
    let last = (hi * ALIGNED_RATE_HZ).floor() as i64;
    let time_s: Vec<f64> = (first..=last).map(|k| k as f64 / ALIGNED_RATE_HZ).collect();
    let motion_x: Vec<f64> = time_s
        .iter()
        .map(|t| (t - motion.t0_s) * motion.rate_hz)
        .collect();
    let rows: [Vec<f64>; 2] = [0, 1].map(|k| {
        time_s
            .iter()
            .map(|t| resample::row_position(&insoles[k].time_s, models[k].from_suit(*t)))
            .collect()
    });
    let (aligned, missing) = resample::resample(
        motion,
        insoles,
        time_s,
        &motion_x,
        [&rows[0], &rows[1]],
        options.max_gap_rows,
        resample::RowBasis::Time,
    );
    (
        aligned,
        missing,
        TimeSpan {
            start_s: lo,
            stop_s: hi,
        },
    )
}

/// What the suit recorded either side of the aligned `activity`.
fn trimmed(motion: &MotionTrack, activity: &TimeSpan) -> Vec<TimeSpan> {
    vec![
        TimeSpan {
            start_s: motion.time_s(0),
            stop_s: activity.start_s,
        },
        TimeSpan {
            start_s: activity.stop_s,
            stop_s: motion.end_s(),
        },
    ]
}

/// Pairs the suit's jumps with the insoles': the clock offset under which the
/// most jumps coincide (centres within 0.1 s, flights within 60 ms) wins, so a
/// jump one device missed (a gap mid-flight, a late start) cannot shift the
/// pairing. Returns the matched pairs in time order.
fn match_jumps(suit: &[JumpEvent], insoles: &[JumpEvent]) -> Vec<JumpPair> {
    let mut best: Vec<JumpPair> = Vec::new();
    let mut best_score = f64::NEG_INFINITY;
    for s in suit {
        for i in insoles {
            let offset = s.centre_s() - i.centre_s();
            let mut pairs = Vec::new();
            for s2 in suit {
                let hit = insoles
                    .iter()
                    .filter(|i2| (s2.centre_s() - i2.centre_s() - offset).abs() < 0.1)
                    .filter(|i2| (s2.flight_s() - i2.flight_s()).abs() < 0.06)
                    .min_by(|a, b| {
                        let d = |x: &JumpEvent| (s2.centre_s() - x.centre_s() - offset).abs();
                        d(a).total_cmp(&d(b))
                    });
                if let Some(i2) = hit {
                    pairs.push((*s2, *i2));
                }
            }
            // More matches first; then better-scored ones; then the smaller offset.
            let quality: f64 = pairs.iter().map(|(a, b)| a.quality.min(b.quality)).sum();
            let score = pairs.len() as f64 * 10.0 + quality - offset.abs() * 1e-3;
            if score > best_score {
                best_score = score;
                best = pairs;
            }
        }
    }
    best.sort_by(|a, b| a.0.takeoff_s.total_cmp(&b.0.takeoff_s));
    best
}

/// Aligns a take from UnderPressure's `sync.csv` instead of detection: output
/// frame `k` of `n = round((mocap.stop - mocap.start) * 100 / rate)` maps to the
/// fractional index `start + k / n * (stop - start)` on each device.
pub fn sync_with_spans(
    take: &str,
    motion: &MotionTrack,
    insoles: [&InsoleTrack; 2],
    spans: &SyncSpans,
    options: &SyncOptions,
) -> Result<SyncResult, SyncError> {
    let err = |what: String| SyncError::Spans {
        take: take.to_string(),
        what,
    };
    let check = |name: &str, s: &Span, len: usize| {
        if s.start < 0 || s.stop <= s.start || s.stop as usize >= len {
            Err(err(format!(
                "{name} span {}..{} is outside the {len} frames of the device",
                s.start, s.stop
            )))
        } else {
            Ok(())
        }
    };
    check("mocap", &spans.mocap, motion.len())?;
    check("left_insole", &spans.left_insole, insoles[0].rows())?;
    check("right_insole", &spans.right_insole, insoles[1].rows())?;
    let n = spans.output_frames(motion.rate_hz, ALIGNED_RATE_HZ);
    let idx = |s: &Span| -> Vec<f64> { (0..n).map(|k| s.source_index(k, n)).collect() };
    let motion_x = idx(&spans.mocap);
    let time_s: Vec<f64> = motion_x
        .iter()
        .map(|x| motion.t0_s + x / motion.rate_hz)
        .collect();
    let rows = [idx(&spans.left_insole), idx(&spans.right_insole)];
    // As the published preprocessing: every missing row filled by row index
    // first (flagged), then sampled at the spans' fractional rows.
    let filled = insoles.map(resample::filled_by_row);
    let mut notes = vec!["aligned by sync.csv; nothing detected".to_string()];
    for (t, f) in insoles.iter().zip(&filled) {
        let rows = f.filled.iter().filter(|x| **x).count();
        if rows > 0 {
            notes.push(format!(
                "{} insole: {rows} missing rows filled by row index, as UnderPressure does",
                t.side.name()
            ));
        }
    }
    let (aligned, missing) = resample::resample(
        motion,
        [&filled[0], &filled[1]],
        time_s,
        &motion_x,
        [&rows[0], &rows[1]],
        options.max_gap_rows,
        resample::RowBasis::Index,
    );
    // The clock each span implies, for the report.
    let fit = |s: &Span, t: &InsoleTrack| {
        let suit = |i: i64| motion.time_s(i as usize);
        let dev = |i: i64| t.time_s[i as usize];
        ClockFit {
            model: ClockModel::through(&[
                (dev(s.start), suit(spans.mocap.start)),
                (dev(s.stop), suit(spans.mocap.stop)),
            ]),
            jumps_used: 0,
            drift_estimated: true,
            source: ClockSource::SyncCsv,
            refinement_ms: Vec::new(),
            match_score: Vec::new(),
            windows_used: 0,
            residual_ms: 0.0,
            expected_error_ms: None,
            imu_lag_ms: None,
            gyro: gyro_state(t),
        }
    };
    let (a, b) = (
        motion.time_s(spans.mocap.start as usize),
        motion.time_s(spans.mocap.stop as usize),
    );
    let report = SyncReport {
        take: take.to_string(),
        method: "sync.csv".into(),
        left_insole: fit(&spans.left_insole, insoles[0]),
        right_insole: fit(&spans.right_insole, insoles[1]),
        jumps: Jumps {
            suit: Vec::new(),
            left_insole: Vec::new(),
            right_insole: Vec::new(),
        },
        suit_acceleration: None,
        quality: 1.0,
        good: true,
        activity: TimeSpan {
            start_s: a,
            stop_s: b,
        },
        trimmed: trimmed(
            motion,
            &TimeSpan {
                start_s: a,
                stop_s: b,
            },
        ),
        frames: aligned.frames(),
        missing,
        notes,
    };
    Ok(SyncResult {
        take: aligned,
        report,
    })
}

/// A detected alignment as UnderPressure's `sync.csv`: the first and last frame
/// of each device inside the aligned span.
pub fn spans_of(
    report: &SyncReport,
    motion: &MotionTrack,
    insoles: [&InsoleTrack; 2],
) -> SyncSpans {
    let (a, b) = (report.activity.start_s, report.activity.stop_s);
    let mocap = Span {
        start: ((a - motion.t0_s) * motion.rate_hz).ceil() as i64,
        stop: ((b - motion.t0_s) * motion.rate_hz).floor() as i64,
    };
    let side = |fit: &ClockFit, t: &InsoleTrack| {
        let x = |s: f64| resample::row_position(&t.time_s, fit.model.from_suit(s));
        Span {
            start: x(a).round() as i64,
            stop: x(b).round() as i64,
        }
    };
    SyncSpans {
        mocap,
        left_insole: side(&report.left_insole, insoles[0]),
        right_insole: side(&report.right_insole, insoles[1]),
    }
}
