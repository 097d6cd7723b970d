//! Takes whose activity holds jumps or hops, with one jump's insole flight
//! read 70 ms late: paired all the same (within the pairing's 0.1 s), it
//! disagrees with the clock the other jumps agree on, is left out and named
//! in the report, and the take aligns as the simulator says.

use crate::common::simulated;
use underfoot_drivers::Side;
use underfoot_sim::{Activity, Take};
use underfoot_sync::{InsoleTrack, MotionTrack, SyncError, SyncOptions, sync_take};

/// Both insoles' rows whose time (on the insoles' clock) lies in
/// `from_s..to_s`, moved `rows` rows later: what the insoles saw there reads
/// `rows` x 10 ms late.
fn delay_rows(insoles: &mut [InsoleTrack; 2], from_s: f64, to_s: f64, rows: usize) {
    fn shift<T: Copy>(v: &mut [T], a: usize, b: usize, rows: usize) {
        for i in (a + rows..b).rev() {
            v[i] = v[i - rows];
        }
    }
    for t in insoles {
        let a = t.time_s.partition_point(|x| *x < from_s);
        let b = t.time_s.partition_point(|x| *x < to_s);
        shift(&mut t.pressure_n_cm2, a, b, rows);
        shift(&mut t.total_force_n, a, b, rows);
        shift(&mut t.acceleration_g, a, b, rows);
        shift(&mut t.angular_rate_dps, a, b, rows);
        shift(&mut t.cop, a, b, rows);
        shift(&mut t.present, a, b, rows);
        shift(&mut t.filled, a, b, rows);
    }
}

/// A take of `activity` whose last sync jump the insoles read 70 ms late,
/// with where that jump's flight centre lies on the insoles' clock.
fn late_last_jump(activity: Activity, seed: u64) -> (Take, f64, underfoot_sync::SyncResult) {
    late_last_jump_with(activity, seed, &SyncOptions::default())
}

fn late_last_jump_with(
    activity: Activity,
    seed: u64,
    options: &SyncOptions,
) -> (Take, f64, underfoot_sync::SyncResult) {
    let (take, motion, insoles) = late_insoles(activity, seed);
    let result = sync_take(
        activity.name(),
        &motion,
        [&insoles[0], &insoles[1]],
        options,
    )
    .unwrap_or_else(|e| panic!("{} seed {seed}: {e}", activity.name()));
    let clock = take.schedule.timing(Side::Left).clock;
    let last = &take.plan.jumps[take.plan.jumps.len() - 1];
    let centre = clock.from_suit(0.5 * (last.takeoff_s + last.landing_s));
    (take, centre, result)
}

/// The take and its insoles with the last sync jump's rows 70 ms late.
fn late_insoles(activity: Activity, seed: u64) -> (Take, MotionTrack, [InsoleTrack; 2]) {
    let (take, motion, mut insoles) = simulated(activity, 20.0, seed);
    let clock = take.schedule.timing(Side::Left).clock;
    let last = &take.plan.jumps[take.plan.jumps.len() - 1];
    let (takeoff_s, landing_s) = (last.takeoff_s, last.landing_s);
    delay_rows(
        &mut insoles,
        clock.from_suit(takeoff_s - 0.6),
        clock.from_suit(landing_s + 0.6),
        7,
    );
    (take, motion, insoles)
}

#[test]
fn a_jump_read_late_is_rejected_and_the_take_aligns_within_a_millisecond() {
    for (activity, seed) in [(Activity::Jump, 2), (Activity::Jump, 5)] {
        let (take, centre, result) = late_last_jump(activity, seed);
        let r = &result.report;
        let name = activity.name();
        // The late pairing is the one left out, 70 ms off the others' clock
        // (flight edges within a couple of rows).
        assert_eq!(r.rejected.len(), 1, "{name}: {:?}", r.rejected);
        let x = &r.rejected[0];
        assert_eq!(x.device, "insoles");
        assert!((x.device_s - (centre + 0.07)).abs() < 0.02, "{name}: {x:?}");
        assert!((x.miss_ms + 70.0).abs() < 15.0, "{name}: {x:?}");
        for (side, fit) in [(Side::Left, &r.left_insole), (Side::Right, &r.right_insole)] {
            let e = take.clock_errors(side, fit.model.offset_s, fit.model.drift_ppm);
            println!(
                "{name} {side:?}: errors {:?} ms, drift {:+.2} ppm",
                e.timing_ms, e.drift_ppm
            );
            assert!(
                e.timing_ms.iter().all(|t| t.abs() < 1.0),
                "{name} {side:?}: {e:?}"
            );
        }
        // The activity still runs to the quiet standing before the suit's last
        // sync jump, which the suit saw as it was.
        let (_, a1) = take.plan.activity_s;
        assert!(r.activity.stop_s > a1 - 1.5, "{name}: {:?}", r.activity);
        let text = r.to_string();
        assert!(
            text.contains(
                "  rejected      1 jump anchor(s) off the clock the others agree on: insoles "
            ),
            "{text}"
        );
    }
}

#[test]
fn a_one_legged_hop_take_that_lost_its_last_jump_is_flagged_not_silently_off() {
    // One-legged hops load one insole only: with the last sync jump left out,
    // the other insole's clock rests on the first sync jump and a hop whose
    // force it cannot match, its flight edges alone (5 ms). The take is then
    // refused by the quality gate, and its expected error covers the error.
    let (take, motion, insoles) = late_insoles(Activity::Hop, 1);
    let err = sync_take(
        "hop",
        &motion,
        [&insoles[0], &insoles[1]],
        &SyncOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(err, SyncError::LowQuality { .. }), "{err}");
    let any = SyncOptions {
        min_quality: 0.0,
        ..SyncOptions::default()
    };
    let (_, _, result) = late_last_jump_with(Activity::Hop, 1, &any);
    let r = &result.report;
    assert_eq!(r.rejected.len(), 1, "{:?}", r.rejected);
    assert!(!r.good);
    for (side, fit) in [(Side::Left, &r.left_insole), (Side::Right, &r.right_insole)] {
        let e = take.clock_errors(side, fit.model.offset_s, fit.model.drift_ppm);
        let worst = e.timing_ms.iter().fold(0.0f64, |w, t| w.max(t.abs()));
        let expected = fit.expected_error_ms.expect("a detected clock's error");
        println!("hop {side:?}: worst {worst:.2} ms, expected {expected:.2} ms");
        assert!(worst <= expected, "{side:?}: {e:?} beyond {expected} ms");
    }
}
