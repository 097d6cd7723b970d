//! UnderPressure's `sync.csv` both ways: aligning a take by its spans instead
//! of detection, and a detected alignment written as spans.

use underfoot_drivers::underpressure::{Span, SyncSpans};

use crate::clock::{ClockFit, ClockModel, ClockSource};
use crate::error::SyncError;
use crate::timeline::trimmed;
use crate::track::{InsoleTrack, MotionTrack};
use crate::{
    ALIGNED_RATE_HZ, Jumps, SyncOptions, SyncReport, SyncResult, TimeSpan, gyro_state, resample,
};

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
        rejected: Vec::new(),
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
