//! The aligned take against the simulator's truth, the sync.csv path, and the
//! errors a take that cannot be aligned gets.

use crate::common;

use common::{simulated, simulated_with};
use underfoot_drivers::Segment;
use underfoot_sim::{Activity, TakeConfig};
use underfoot_sync::{SyncError, SyncOptions, sync_take, sync_with_spans};

#[test]
fn resampled_motion_reproduces_the_true_motion() {
    let (take, motion, insoles) = simulated(Activity::Run, 12.0, 31);
    let r = sync_take(
        "run",
        &motion,
        [&insoles[0], &insoles[1]],
        &SyncOptions::default(),
    )
    .unwrap();
    let a = &r.take;
    assert!(a.frames() > 900, "{} frames", a.frames());
    let (mut worst_p, mut worst_q, mut worst_step) = (0.0f32, 0.0f32, 0.0f32);
    for k in 0..a.frames() {
        let truth = take.pose(a.time_s[k]);
        for s in 0..23 {
            worst_p = worst_p.max((a.positions_m[k][s] - truth.positions_m[s]).length());
            worst_q = worst_q.max(a.orientations[k][s].angle_between(truth.orientations[s]));
            if k > 0 {
                worst_step =
                    worst_step.max(a.orientations[k][s].angle_between(a.orientations[k - 1][s]));
            }
        }
    }
    // Interpolation between 240 Hz frames (h = 4.2 ms) is off by a h^2 / 8: a
    // foot accelerating at up to 100 m/s² by 0.2 mm (bound 1 mm), a foot turning
    // with up to 5000 rad/s² at toe-off by 0.011 rad (bound 0.02 rad).
    assert!(worst_p < 1e-3, "positions off by {worst_p} m");
    assert!(worst_q < 0.02, "orientations off by {worst_q} rad");
    // Slerp never takes the long way: no segment turns by more than a few
    // degrees from one 100 Hz frame to the next.
    assert!(worst_step < 0.2, "{worst_step} rad between frames");
    // The aligned span holds the activity and none of the sync jumps.
    let (a0, a1) = take.plan.activity_s;
    let j0 = &take.plan.jumps[0];
    let j1 = &take.plan.jumps[1];
    assert!(
        a.time_s[0] > j0.landing_s + 0.5 && a.time_s[0] < a0 + 0.5,
        "starts at {}",
        a.time_s[0]
    );
    let end = a.time_s[a.frames() - 1];
    assert!(end < j1.takeoff_s - 0.8 && end > a1 - 1.5, "ends at {end}");
    // Insole samples come through: filled where short gaps were, present elsewhere.
    for ins in &a.insoles {
        let present = ins.present.iter().filter(|p| **p).count();
        assert!(present as f64 > 0.98 * a.frames() as f64);
    }
    let heel = Segment::LeftFoot.index();
    assert!(a.positions_m.iter().all(|p| p[heel].z > -0.01));
}

#[test]
fn sync_csv_maps_frames_as_underpressure_does() {
    let (take, motion, insoles) = simulated(Activity::Walk, 10.0, 32);
    let spans = take.true_sync_spans();
    let r = sync_with_spans(
        "walk",
        &motion,
        [&insoles[0], &insoles[1]],
        &spans,
        &SyncOptions::default(),
    )
    .unwrap();
    let n = spans.output_frames(240.0, 100.0);
    assert_eq!(r.take.frames(), n);
    assert_eq!(r.report.method, "sync.csv");
    // Frame k is at mocap index start + k / n * (stop - start).
    for k in [0, n / 2, n - 1] {
        let x = spans.mocap.source_index(k, n);
        assert!((r.take.time_s[k] - x / 240.0).abs() < 1e-9);
        let truth = take.pose(x / 240.0);
        assert!((r.take.positions_m[k][0] - truth.positions_m[0]).length() < 1e-3);
    }
    // The clock the spans imply is the truth's within a row.
    let truth = take.schedule.timing(underfoot_drivers::Side::Left).clock;
    let t = 0.5 * (take.plan.activity_s.0 + take.plan.activity_s.1);
    let err = r.report.left_insole.model.to_suit(truth.from_suit(t)) - t;
    assert!(err.abs() < 0.012, "{err} s");
    let bad = underfoot_drivers::underpressure::SyncSpans {
        mocap: underfoot_drivers::underpressure::Span {
            start: 10,
            stop: 10_000_000,
        },
        ..spans
    };
    let e = sync_with_spans(
        "walk",
        &motion,
        [&insoles[0], &insoles[1]],
        &bad,
        &SyncOptions::default(),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("mocap span 10..10000000 is outside"),
        "{e}"
    );
}

#[test]
fn a_take_without_jumps_says_what_it_saw() {
    // The suit recorded no movement at all (a frozen stream): its centre of
    // mass never leaves the ground, whatever the insoles saw.
    let (_, mut motion, insoles) = simulated_with(TakeConfig::new(Activity::Walk, 8.0), 33);
    let still = motion.positions_m[0];
    motion.positions_m.iter_mut().for_each(|p| *p = still);
    motion.accelerations = None;
    motion.centre_of_mass = None;
    let e = sync_take(
        "flat",
        &motion,
        [&insoles[0], &insoles[1]],
        &SyncOptions::default(),
    )
    .unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, SyncError::NoJump { .. }), "{text}");
    assert!(
        text.contains("take flat: no sync jump found in the suit"),
        "{text}"
    );
    assert!(
        text.contains("lowest") && text.contains("sync.csv"),
        "{text}"
    );
}

#[test]
fn an_implausible_drift_is_refused() {
    let (_, motion, mut insoles) = simulated(Activity::Idle, 8.0, 34);
    // An export whose clock runs 0.2 % fast: 2000 ppm.
    for ins in &mut insoles {
        for t in &mut ins.time_s {
            *t *= 1.002;
        }
    }
    let e = sync_take(
        "fast",
        &motion,
        [&insoles[0], &insoles[1]],
        &SyncOptions::default(),
    )
    .unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, SyncError::Drift { .. }), "{text}");
    assert!(
        text.contains("ppm") && text.contains("suit") && text.contains("insole"),
        "{text}"
    );
}

#[test]
fn dropped_suit_frames_are_filled_in_place_and_flagged() {
    let mut model = underfoot_sim::SensorModel::fixed(true);
    model.suit.dropped_runs_per_minute = 20.0;
    let cfg = TakeConfig {
        sensor_model: Some(model),
        ..TakeConfig::new(Activity::Walk, 10.0)
    };
    let (take, motion, _) = simulated_with(cfg, 44);
    assert!(!take.dropped_frames.is_empty());
    // Frame i stays at i / rate: the track has every frame, the dropped ones
    // flagged, and its time axis is the suit's.
    assert_eq!(motion.len(), take.suit_frames);
    let flagged: Vec<usize> = (0..motion.len()).filter(|&i| motion.filled[i]).collect();
    assert_eq!(flagged, take.dropped_frames);
    for &i in &take.dropped_frames {
        let truth = take.pose(i as f64 / take.suit_rate_hz());
        let pelvis = Segment::Pelvis.index();
        // Linear between neighbours at most 3 frames apart: within a few mm.
        let d = (motion.positions_m[i][pelvis] - truth.positions_m[pelvis]).length();
        assert!(d < 0.005, "frame {i}: {d} m");
    }
}
