//! underfoot-sync: aligns a take's three devices (the suit and two insoles), which
//! share no clock.
//!
//! The double-leg jumps at the start and end of a take are found in each
//! insole's accelerometer and in the suit's foot kinematics (both feet in free
//! fall at once). Each insole's clock is fitted to the suit's as
//! `t_suit = t_insole * (1 + drift) + offset` from the two jumps, refined by
//! cross-correlating the feet's specific force around each jump with
//! sub-millisecond interpolation. The take is then resampled onto a 100 Hz suit
//! timeline (slerp for orientations, linear elsewhere, short insole gaps filled
//! and flagged) and trimmed to the activity. UnderPressure's `sync.csv` can
//! replace detection, and a detected alignment can be written as one.

pub mod clock;
pub mod detect;
pub mod error;
pub mod resample;
pub mod signal;
pub mod track;
pub mod trim;

use serde::Serialize;
use underfoot_drivers::underpressure::{Span, SyncSpans};

pub use clock::{ClockFit, ClockModel};
pub use detect::JumpEvent;
pub use error::SyncError;
pub use resample::{AlignedInsole, AlignedTake, MissingSpan};
pub use track::{InsoleTrack, MotionTrack, open_take, read_take};

/// Rate of the aligned timeline, Hz (the insoles').
pub const ALIGNED_RATE_HZ: f64 = 100.0;
const MAX_DRIFT_PPM: f64 = 500.0;
const MIN_OVERLAP_S: f64 = 5.0;
/// Cross-correlation windows over the whole take, seconds (half overlapping).
const WINDOW_S: f64 = 2.0;

#[derive(Clone, Debug, PartialEq)]
pub struct SyncOptions {
    /// Insole gaps up to this many rows are filled linearly (UnderPressure fills
    /// every gap; real exports have gaps of 1-7 rows).
    pub max_gap_rows: usize,
    /// Trim the sync jumps and the quiet standing around them.
    pub trim: bool,
    /// Standard deviation of the insoles' sample instants around their rows'
    /// times, seconds (the simulator's default, 0.3 ms). The suit's signals are
    /// blurred by it before matching; unmodelled, it biases the match wherever a
    /// signal's rise and fall differ (gait initiation against termination).
    pub jitter_s: f64,
}

impl Default for SyncOptions {
    fn default() -> Self {
        SyncOptions {
            max_gap_rows: 10,
            trim: true,
            jitter_s: 0.0003,
        }
    }
}

/// A span of suit time, seconds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TimeSpan {
    pub start_s: f64,
    pub stop_s: f64,
}

/// Detected jumps per device, each on its own clock.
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
    /// 0..1: the weakest of the jumps' detection and match scores.
    pub quality: f64,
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

struct Device<'a> {
    name: &'static str,
    track: &'a InsoleTrack,
    g: Vec<f32>,
}

/// Aligns a take by detecting its sync jumps.
pub fn sync_take(
    take: &str,
    motion: &MotionTrack,
    insoles: [&InsoleTrack; 2],
    options: &SyncOptions,
) -> Result<SyncResult, SyncError> {
    let suit_t: Vec<f64> = (0..motion.len()).map(|i| motion.time_s(i)).collect();
    let suit_feet = [
        signal::foot_origin_g(motion, 0),
        signal::foot_origin_g(motion, 1),
    ];
    let suit_all = detect::jumps([(&suit_t, &suit_feet[0]), (&suit_t, &suit_feet[1])]);
    let suit_jumps = detect::sync_jumps(&suit_all);
    if suit_jumps.is_empty() {
        return Err(SyncError::NoJump {
            take: take.to_string(),
            device: format!("suit ({})", motion.source),
            seen: detect::describe(
                [(&suit_t, &suit_feet[0]), (&suit_t, &suit_feet[1])],
                &suit_all,
            ),
        });
    }
    let devices = [
        Device {
            name: "left insole",
            track: insoles[0],
            g: signal::insole_g(insoles[0]),
        },
        Device {
            name: "right insole",
            track: insoles[1],
            g: signal::insole_g(insoles[1]),
        },
    ];
    // Both insoles reach the export through the app's clock: a jump is both feet
    // in free fall at once on the export's time axis.
    let feet = [
        (&devices[0].track.time_s[..], &devices[0].g[..]),
        (&devices[1].track.time_s[..], &devices[1].g[..]),
    ];
    let insole_all = detect::jumps(feet);
    let insole_jumps = detect::sync_jumps(&insole_all);
    if insole_jumps.is_empty() {
        return Err(SyncError::NoJump {
            take: take.to_string(),
            device: format!("insoles ({})", insoles[0].source),
            seen: detect::describe(feet, &insole_all),
        });
    }
    let mut notes = Vec::new();
    let matched = match_jumps(&suit_all, &insole_all);
    if matched.is_empty() {
        return Err(SyncError::Disagree {
            take: take.to_string(),
            device: "insoles".into(),
            seen: format!(
                "no jump of the suit ({}) matches one of the insoles ({}) in flight time",
                detect::describe(
                    [(&suit_t, &suit_feet[0]), (&suit_t, &suit_feet[1])],
                    &suit_all
                ),
                detect::describe(feet, &insole_all)
            ),
        });
    }
    // The clock rests on the first and last matched jumps: the sync jumps when
    // both devices saw them.
    let pairs: Vec<(JumpEvent, JumpEvent)> = match matched.as_slice() {
        [one] => vec![*one],
        [first, .., last] => vec![*first, *last],
        [] => unreachable!("checked above"),
    };
    if pairs.len() < 2 {
        notes.push(format!(
            "one usable sync jump (suit {}, insoles {}): offsets only, drift not estimated",
            suit_jumps.len(),
            insole_jumps.len()
        ));
    }
    let imus = [
        signal::VirtualImu::new(motion, 0),
        signal::VirtualImu::new(motion, 1),
    ];
    // The suit's versions of each insole's two signals, tabulated at 2 ms (both
    // are averages over ±10 ms, so linear interpolation on that grid is far
    // below the match's resolution) and blurred by the insoles' jitter where it
    // matters: below 1 ms it changes these averaged signals by nothing
    // measurable.
    let (t_lo, t_hi) = (motion.time_s(0), motion.end_s());
    let sigma = if options.jitter_s >= 0.001 {
        options.jitter_s
    } else {
        0.0
    };
    let tab = |f: &dyn Fn(f64) -> Option<f64>| {
        signal::Tabulated::new(|t| blurred(f, t, sigma), t_lo, t_hi, 0.002)
    };
    let suit_acc = [0, 1].map(|k| tab(&|t| imus[k].g_at(t)));
    let suit_gyro = [0, 1].map(|k| tab(&|t| imus[k].dps_at(t)));
    let gyros = [
        signal::insole_dps(insoles[0]),
        signal::insole_dps(insoles[1]),
    ];
    let mut fits = Vec::new();
    let mut per_device_jumps = Vec::new();
    for (k, dev) in devices.iter().enumerate() {
        // This insole's own flights at the joint jumps, on its own clock.
        let own = detect::flights(&dev.track.time_s, &dev.g);
        let mine: Vec<(JumpEvent, JumpEvent)> = pairs
            .iter()
            .map(|&(s, j)| {
                let f = own
                    .iter()
                    .min_by(|a, b| {
                        (a.takeoff_s - j.takeoff_s)
                            .abs()
                            .total_cmp(&(b.takeoff_s - j.takeoff_s).abs())
                    })
                    .filter(|f| (f.takeoff_s - j.takeoff_s).abs() < 0.1)
                    .map_or(j, |f| JumpEvent {
                        takeoff_s: f.takeoff_s,
                        landing_s: f.landing_s,
                        quality: j.quality,
                    });
                (s, f)
            })
            .collect();
        let mut model = ClockModel::through(
            &mine
                .iter()
                .map(|(s, d)| (d.centre_s(), s.centre_s()))
                .collect::<Vec<_>>(),
        );
        let mut refinement = vec![0.0; mine.len()];
        let mut scores = vec![0.0; mine.len()];
        for _ in 0..2 {
            let mut anchors = Vec::new();
            for (n, (_, d)) in mine.iter().enumerate() {
                let window = (d.takeoff_s - 0.6, d.landing_s + 0.6);
                let centre = d.centre_s();
                let acc = |t: f64| suit_acc[k].at(t);
                let gyro = |t: f64| suit_gyro[k].at(t);
                let channels: [clock::Channel<'_>; 2] = [(&acc, &dev.g), (&gyro, &gyros[k])];
                match clock::refine(&channels, &dev.track.time_s, window, &model, 60) {
                    Some((lag, score, _)) => {
                        anchors.push((centre, model.to_suit(centre) + lag));
                        refinement[n] += lag * 1000.0;
                        scores[n] = score;
                    }
                    None => anchors.push((centre, model.to_suit(centre))),
                }
            }
            model = ClockModel::through(&anchors);
        }
        // With the jumps fitted, every stretch of the take where the feet move
        // carries timing: cross-correlate 2 s windows across the whole overlap and
        // fit the clock through all of them, weighted by how much each holds. This
        // averages out the insoles' sample jitter that limits a single jump.
        let mut windows_used = 0;
        if mine.len() >= 2 {
            let t = &dev.track.time_s;
            let (first, last) = (t[0], t[t.len() - 1]);
            let mut anchors = Vec::new();
            let mut a = first;
            while a + WINDOW_S <= last {
                let w = (a, a + WINDOW_S);
                let acc = |t: f64| suit_acc[k].at(t);
                let gyro = |t: f64| suit_gyro[k].at(t);
                let channels: [clock::Channel<'_>; 2] = [(&acc, &dev.g), (&gyro, &gyros[k])];
                if let Some((lag, score, var)) = clock::refine(&channels, t, w, &model, 6)
                    && score > 0.5
                    && lag.abs() < 0.0055
                {
                    let centre = 0.5 * (w.0 + w.1);
                    anchors.push((centre, model.to_suit(centre) + lag, var * score));
                }
                a += WINDOW_S / 2.0;
            }
            if anchors.len() >= 3
                && let Some(m) = clock::fit_line(&anchors)
            {
                model = m;
                windows_used = anchors.len();
            }
        }
        if model.drift_ppm.abs() > MAX_DRIFT_PPM {
            return Err(SyncError::Drift {
                take: take.to_string(),
                device: dev.name.to_string(),
                drift_ppm: model.drift_ppm,
                seen: mine
                    .iter()
                    .map(|(s, d)| {
                        format!("suit {:.3} s / insole {:.3} s", s.centre_s(), d.centre_s())
                    })
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        let first = model.to_suit(dev.track.time_s.first().copied().unwrap_or(0.0));
        let last = model.to_suit(dev.track.time_s.last().copied().unwrap_or(0.0));
        let overlap = last.min(motion.end_s()) - first.max(motion.time_s(0));
        if overlap < MIN_OVERLAP_S {
            return Err(SyncError::Overlap {
                take: take.to_string(),
                device: dev.name.to_string(),
                overlap_s: overlap.max(0.0),
            });
        }
        fits.push(ClockFit {
            model,
            jumps_used: mine.len(),
            drift_estimated: mine.len() >= 2,
            refinement_ms: refinement,
            match_score: scores,
            windows_used,
        });
        per_device_jumps.push(mine.iter().map(|m| m.1).collect::<Vec<_>>());
    }
    let quality = pairs
        .iter()
        .map(|(s, i)| s.quality.min(i.quality))
        .chain(fits.iter().flat_map(|f| f.match_score.iter().copied()))
        .fold(1.0, f64::min);
    let suit_used: Vec<JumpEvent> = pairs.iter().map(|p| p.0).collect();
    let (start, stop) = if options.trim {
        trim::activity_span(motion, &suit_used)
    } else {
        (motion.time_s(0), motion.end_s())
    };
    let [left_fit, right_fit]: [ClockFit; 2] = fits.try_into().expect("two insoles");
    let models = [left_fit.model, right_fit.model];
    // The aligned timeline: suit seconds on a 100 Hz grid inside the activity
    // and inside every device's recording.
    let mut lo = start.max(motion.time_s(0));
    let mut hi = stop.min(motion.end_s());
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
    let trimmed = vec![
        TimeSpan {
            start_s: motion.time_s(0),
            stop_s: lo,
        },
        TimeSpan {
            start_s: hi,
            stop_s: motion.end_s(),
        },
    ];
    let report = SyncReport {
        take: take.to_string(),
        method: "detected".into(),
        left_insole: left_fit,
        right_insole: right_fit,
        jumps: Jumps {
            suit: suit_used,
            left_insole: per_device_jumps[0].clone(),
            right_insole: per_device_jumps[1].clone(),
        },
        quality,
        activity: TimeSpan {
            start_s: lo,
            stop_s: hi,
        },
        trimmed,
        frames: aligned.frames(),
        missing,
        notes,
    };
    Ok(SyncResult {
        take: aligned,
        report,
    })
}

/// A signal's expected value under Gaussian timing jitter of `sigma` seconds (five
/// taps at 0, ±1 and ±2 standard deviations).
fn blurred(f: &dyn Fn(f64) -> Option<f64>, t: f64, sigma: f64) -> Option<f64> {
    if sigma <= 0.0 {
        return f(t);
    }
    const W: [f64; 5] = [0.1353, 0.6065, 1.0, 0.6065, 0.1353];
    let mut sum = 0.0;
    for (k, w) in W.iter().enumerate() {
        sum += w * f(t + (k as f64 - 2.0) * sigma)?;
    }
    Some(sum / W.iter().sum::<f64>())
}

/// Pairs the suit's jumps with the insoles': the clock offset under which the
/// most jumps coincide (centres within 0.1 s, flights within 60 ms) wins, so a
/// jump one device missed (a gap mid-flight, a late start) cannot shift the
/// pairing. Returns the matched pairs in time order.
fn match_jumps(suit: &[JumpEvent], insoles: &[JumpEvent]) -> Vec<(JumpEvent, JumpEvent)> {
    let mut best: Vec<(JumpEvent, JumpEvent)> = Vec::new();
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
            refinement_ms: Vec::new(),
            match_score: Vec::new(),
            windows_used: 0,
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
        quality: 1.0,
        activity: TimeSpan {
            start_s: a,
            stop_s: b,
        },
        trimmed: vec![
            TimeSpan {
                start_s: motion.time_s(0),
                stop_s: a,
            },
            TimeSpan {
                start_s: b,
                stop_s: motion.end_s(),
            },
        ],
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
