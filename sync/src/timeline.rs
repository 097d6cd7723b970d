//! The aligned timeline: a 100 Hz grid of suit seconds inside every device's
//! recording, the take resampled onto it, and what was trimmed either side.

use crate::clock::ClockModel;
use crate::resample::{self, AlignedTake, MissingSpan};
use crate::track::{InsoleTrack, MotionTrack};
use crate::{ALIGNED_RATE_HZ, SyncOptions, TimeSpan};

/// The aligned take on suit seconds of a 100 Hz grid inside `span` and inside
/// every device's recording, with its missing spans and the span it covers.
pub(crate) fn timeline(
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
pub(crate) fn trimmed(motion: &MotionTrack, activity: &TimeSpan) -> Vec<TimeSpan> {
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

#[cfg(test)]
mod tests {
    use underfoot_drivers::Side;
    use underfoot_sim::Activity;

    use super::*;
    use crate::simulated::simulated;

    fn sync_clock(c: underfoot_sim::clock::ClockModel) -> ClockModel {
        ClockModel {
            offset_s: c.offset_s,
            drift_ppm: c.drift_ppm,
        }
    }

    #[test]
    fn the_timeline_is_the_100_hz_grid_inside_the_span_and_every_device() {
        let (take, motion, tracks) = simulated(Activity::Walk, 6.0, 13);
        let models = [Side::Left, Side::Right].map(|s| sync_clock(take.schedule.timing(s).clock));
        let insoles = [&tracks[0], &tracks[1]];
        let options = SyncOptions::default();
        // A span well inside every recording: 2.0 s to 5.0 s on the grid.
        let (aligned, missing, span) = timeline(&motion, insoles, models, (1.995, 5.004), &options);
        assert_eq!((span.start_s, span.stop_s), (1.995, 5.004));
        assert_eq!(aligned.frames(), 301);
        assert_eq!((aligned.time_s[0], aligned.time_s[300]), (2.0, 5.0));
        assert!(
            aligned
                .time_s
                .windows(2)
                .all(|w| (w[1] - w[0] - 0.01).abs() < 1e-12)
        );
        assert!(
            missing.iter().all(|m| m.start_s >= 2.0 && m.stop_s <= 5.0),
            "{missing:?}"
        );
        // 2.0 s is suit frame 480 at 240 Hz: the pelvis there as recorded.
        let x = (2.0 - motion.t0_s) * motion.rate_hz;
        assert!((x - x.round()).abs() < 1e-9);
        let p = motion.positions_m[x.round() as usize][0];
        assert!((aligned.positions_m[0][0] - p).length() < 1e-6);
        // An open span stops at the devices' common recording.
        let (_, _, all) = timeline(&motion, insoles, models, (-1e9, 1e9), &options);
        let t = &tracks[0].time_s;
        assert!(all.start_s >= motion.time_s(0) && all.start_s >= models[0].to_suit(t[0]));
        assert!(all.stop_s <= motion.end_s() && all.stop_s <= models[0].to_suit(t[t.len() - 1]));
    }

    #[test]
    fn trimmed_is_what_the_suit_recorded_either_side() {
        let (_, motion, _) = simulated(Activity::Idle, 4.0, 14);
        let activity = TimeSpan {
            start_s: 3.0,
            stop_s: 6.5,
        };
        let t = trimmed(&motion, &activity);
        assert_eq!(t.len(), 2);
        assert_eq!((t[0].start_s, t[0].stop_s), (motion.time_s(0), 3.0));
        assert_eq!((t[1].start_s, t[1].stop_s), (6.5, motion.end_s()));
    }
}
