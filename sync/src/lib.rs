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
//!
//! `sync_take` runs the steps in order: pairing the jumps (`pairing`), each
//! insole's clock (`fit`), the 100 Hz timeline (`timeline`); before each
//! clock is fitted, the pairings and then the anchors are put to a vote
//! (`consensus`): those off the clock the others agree on (a hop paired with
//! a sync jump, a flight read late) are left out and listed in the report.
//! `spans` holds the `sync.csv` paths and [`aligned_csv`] the aligned take's
//! CSV file; [`motion`] resamples a suit's motion alone (an MVNX file at any
//! rate) onto the same 100 Hz timeline.

#![forbid(unsafe_code)]

pub mod aligned_csv;
pub mod clock;
mod consensus;
pub mod detect;
pub mod error;
mod fit;
pub mod force;
mod insole;
pub mod matching;
pub mod motion;
mod pairing;
#[cfg(feature = "plots")]
pub mod plot;
mod report;
pub mod resample;
pub mod signal;
#[cfg(test)]
mod simulated;
mod spans;
mod timeline;
pub mod track;
pub mod trim;

use serde::Serialize;

pub use aligned_csv::write_aligned;
use clock::GyroState;
pub use clock::{ClockFit, ClockModel};
pub use consensus::RejectedAnchor;
pub use detect::JumpEvent;
pub use error::SyncError;
use fit::{check_overlap, final_fit, jump_anchors, window_anchors};
use force::SuitForce;
use insole::Insole;
pub use motion::{ResampledMotion, resample_motion};
use pairing::{JumpPair, Paired, paired_jumps};
pub use resample::{AlignedInsole, AlignedTake, MissingSpan};
pub use spans::{spans_of, sync_with_spans};
use timeline::{timeline, trimmed};
pub use track::{InsoleTrack, MotionTrack, open_take, read_take};

/// Rate of the aligned timeline, Hz (the insoles').
pub const ALIGNED_RATE_HZ: f64 = 100.0;
/// A take is flagged good when every insole's expected error is within this, ms.
pub const GOOD_EXPECTED_ERROR_MS: f64 = 2.0;
/// The least quality a detected alignment may have to be used (by `build`, and
/// by `sync` for its exit status): 0.2 is an expected error of 4 ms with
/// every jump well detected. At 100 Hz a sample spans 10 ms; an alignment not
/// known to within half of it does not put the pressures in the right frame.
/// The takes of a correct pairing score 0.58-0.95 under the simulator's random
/// sensor models; the suit file of one take with the insoles of another
/// scores 0.00 or fails outright.
pub const MIN_QUALITY: f64 = 0.2;

#[derive(Clone, Debug, PartialEq)]
pub struct SyncOptions {
    /// Insole gaps up to this many rows are filled linearly (UnderPressure fills
    /// every gap; real exports have gaps of 1-7 rows).
    pub max_gap_rows: usize,
    /// Trim the sync jumps and the quiet standing around them.
    pub trim: bool,
    /// A detected alignment below this quality (0..1) is an error
    /// ([`SyncError::LowQuality`]); 0 accepts every alignment, to look at it.
    pub min_quality: f64,
}

impl Default for SyncOptions {
    fn default() -> Self {
        SyncOptions {
            max_gap_rows: 10,
            trim: true,
            min_quality: MIN_QUALITY,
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
    /// Jump pairings and anchors left out of the clocks because they disagreed
    /// with the clock the others agree on (absent from the JSON when none).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub rejected: Vec<RejectedAnchor>,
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

/// Aligns a take by detecting its sync jumps.
pub fn sync_take(
    take: &str,
    motion: &MotionTrack,
    insoles: [&InsoleTrack; 2],
    options: &SyncOptions,
) -> Result<SyncResult, SyncError> {
    let suit = SuitForce::new(motion);
    let mut devices = insoles.map(|track| Insole::new(track, &suit));
    let Paired {
        matched,
        counts: sync_counts,
        mut rejected,
        suit_sync,
    } = paired_jumps(take, motion, &suit, &mut devices)?;
    // The clock rests on the first and last matched jumps that agree with the
    // others: the sync jumps when both devices saw them.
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
        let fit = jump_anchors(take, &suit, d, &pairs, &matched)?;
        rejected.extend(fit.rejected.iter().cloned());
        at_jumps.push(fit);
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
        trim::activity_span(motion, &suit_sync)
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
        rejected,
        notes,
    };
    check_quality(&report, options.min_quality)?;
    Ok(SyncResult {
        take: aligned,
        report,
    })
}

/// An error where `report`'s quality is below `min_quality`, naming what
/// lowered it.
pub fn check_quality(report: &SyncReport, min_quality: f64) -> Result<(), SyncError> {
    if report.quality >= min_quality {
        return Ok(());
    }
    let mut why = Vec::new();
    for (name, fit) in [
        ("left insole", &report.left_insole),
        ("right insole", &report.right_insole),
    ] {
        match fit.expected_error_ms {
            Some(e) if e >= 5.0 * (1.0 - min_quality) => {
                why.push(format!("the {name}'s expected error is {e:.1} ms"))
            }
            Some(_) => {}
            None => why.push(format!("the {name}'s error cannot be estimated")),
        }
        if fit.jumps_used < 2 {
            why.push(format!(
                "the {name} matched {} sync jump(s) of the suit's, not 2",
                fit.jumps_used
            ));
        }
    }
    let weakest = report
        .jumps
        .suit
        .iter()
        .map(|j| j.quality)
        .fold(1.0, f64::min);
    if weakest < 0.5 {
        why.push(format!(
            "the weakest jump was detected with quality {weakest:.2}"
        ));
    }
    if why.is_empty() {
        why.push("the jumps were weakly detected".into());
    }
    Err(SyncError::LowQuality {
        take: report.take.clone(),
        quality: report.quality,
        min_quality,
        why: why.join(", "),
    })
}
