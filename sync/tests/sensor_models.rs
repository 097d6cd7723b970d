//! Sync on takes whose sensor models were drawn at random (IMU placement,
//! tilt, filter and delay, gyroscope state, biases, pressure gain, suit rate,
//! derived elements, position and orientation noise, dropped frames), so that
//! no method passes by being tuned to one model.
//!
//! Bounds (issue 13): every take syncs; median |error| <= 1 ms and 95th
//! percentile <= 3 ms at both jumps and mid-take; takes flagged good have a
//! 95th percentile <= 3 ms and every take with an error over 5 ms is flagged;
//! a position-only MVNX with 0.5 mm of noise syncs.

use crate::common;

use common::simulated_with;
use underfoot_drivers::Side;
use underfoot_sim::sensor::{SensorModel, SensorModels};
use underfoot_sim::{Activity, Take, TakeConfig};
use underfoot_sync::{SyncError, SyncOptions, SyncResult, sync_take};

/// |timing error| (ms) of each insole at both jumps and mid-take.
fn errors(take: &Take, result: &SyncResult) -> Vec<f64> {
    [
        (Side::Left, &result.report.left_insole),
        (Side::Right, &result.report.right_insole),
    ]
    .iter()
    .flat_map(|(side, fit)| {
        take.clock_errors(*side, fit.model.offset_s, fit.model.drift_ppm)
            .timing_ms
    })
    .map(f64::abs)
    .collect()
}

/// The workspace's one quantile definition; an empty list fails the test.
fn percentile(v: Vec<f64>, p: f64) -> f64 {
    underfoot_drivers::quantile::quantile(&v, p).expect("errors to rank")
}

/// The activities in turn: the first 7 of the sync's rotation.
const ACTIVITIES: usize = 7;

#[test]
fn random_sensor_models_sync_within_bounds_and_flag_their_errors() {
    let mut all = Vec::new();
    let mut good = Vec::new();
    let mut unflagged_bad = Vec::new();
    for seed in 0..42u64 {
        let activity = Activity::sync_rotation(seed, ACTIVITIES);
        let cfg = TakeConfig {
            sensors: SensorModels::Random,
            ..TakeConfig::new(activity, 15.0)
        };
        let (take, motion, insoles) = simulated_with(cfg, 5000 + seed);
        let result = sync_take(
            activity.name(),
            &motion,
            [&insoles[0], &insoles[1]],
            &SyncOptions::default(),
        )
        .unwrap_or_else(|e| panic!("seed {seed} ({activity}): {e}"));
        let e = errors(&take, &result);
        let r = &result.report;
        let worst = e.iter().copied().fold(0.0, f64::max);
        println!(
            "seed {seed:2} {:13} worst {worst:5.2} ms, expected {:5.2} / {:5.2} ms, good {}, source {:?}/{:?}, windows {} {}, {:?}",
            activity.name(),
            r.left_insole.expected_error_ms.unwrap_or(f64::NAN),
            r.right_insole.expected_error_ms.unwrap_or(f64::NAN),
            r.good,
            r.left_insole.source,
            r.right_insole.source,
            r.left_insole.windows_used,
            r.right_insole.windows_used,
            take.sensor
                .classes()
                .iter()
                .map(|c| c.1.clone())
                .collect::<Vec<_>>(),
        );
        if r.good {
            good.extend(e.iter().copied());
        } else if worst > 5.0 {
            // flagged, as it must be
        }
        if worst > 5.0 && r.good {
            unflagged_bad.push(seed);
        }
        all.extend(e);
    }
    let median = percentile(all.clone(), 0.5);
    let p95 = percentile(all.clone(), 0.95);
    println!(
        "timing |error|: median {median:.3} ms, 95th percentile {p95:.3} ms, max {:.3} ms over {} values; {} of {} values in takes flagged good",
        percentile(all.clone(), 1.0),
        all.len(),
        good.len(),
        all.len()
    );
    assert!(median <= 1.0, "median {median} ms");
    assert!(p95 <= 3.0, "95th percentile {p95} ms");
    assert!(!good.is_empty(), "no take flagged good");
    let good_p95 = percentile(good, 0.95);
    assert!(
        good_p95 <= 3.0,
        "takes flagged good: 95th percentile {good_p95} ms"
    );
    assert!(
        unflagged_bad.is_empty(),
        "errors over 5 ms not flagged: seeds {unflagged_bad:?}"
    );
}

#[test]
fn a_position_only_mvnx_with_half_a_millimetre_of_noise_syncs() {
    for (seed, activity, rate) in [(71u64, Activity::Walk, 240.0), (72, Activity::Run, 60.0)] {
        let mut model = SensorModel::random(seed);
        model.suit.derivatives = false;
        model.suit.centre_of_mass = false;
        model.suit.position_noise_m = 0.0005;
        model.suit.rate_hz = rate;
        let cfg = TakeConfig {
            sensor_model: Some(model),
            ..TakeConfig::new(activity, 15.0)
        };
        let (take, motion, insoles) = simulated_with(cfg, seed);
        assert!(motion.accelerations.is_none() && motion.centre_of_mass.is_none());
        let result = sync_take(
            activity.name(),
            &motion,
            [&insoles[0], &insoles[1]],
            &SyncOptions::default(),
        )
        .unwrap_or_else(|e| panic!("{activity} at {rate} Hz: {e}"));
        let e = errors(&take, &result);
        println!("{activity} at {rate} Hz: errors {e:?} ms");
        assert_eq!(
            result.report.suit_acceleration,
            Some(underfoot_sync::force::AccelerationSource::Positions)
        );
        assert!(e.iter().all(|x| *x <= 3.0), "{e:?}");
    }
}

#[test]
fn a_take_that_lost_its_last_jump_is_flagged_and_its_expected_error_covers_the_error() {
    let cfg = TakeConfig {
        sensors: SensorModels::Random,
        ..TakeConfig::new(Activity::Walk, 30.0)
    };
    let (take, motion, mut insoles) = simulated_with(cfg, 81);
    // The insoles stopped recording 3 s before the last jump.
    let last = take.plan.jumps[1].takeoff_s - 3.0;
    for (side, track) in [Side::Left, Side::Right]
        .into_iter()
        .zip(insoles.iter_mut())
    {
        let stop = take.schedule.timing(side).clock.from_suit(last);
        let keep = track.time_s.partition_point(|t| *t < stop);
        track.time_s.truncate(keep);
        track.present.truncate(keep);
        track.filled.truncate(keep);
        track.pressure_n_cm2.truncate(keep);
        track.acceleration_g.truncate(keep);
        track.angular_rate_dps.truncate(keep);
        track.total_force_n.truncate(keep);
        track.cop.truncate(keep);
    }
    // A dataset does not take it: its expected error mid-take is over 5 ms.
    let refused = sync_take(
        "walk",
        &motion,
        [&insoles[0], &insoles[1]],
        &SyncOptions::default(),
    )
    .unwrap_err();
    assert!(
        matches!(&refused, SyncError::LowQuality { quality, why, .. }
            if *quality < underfoot_sync::MIN_QUALITY && why.contains("matched 1 sync jump(s)")),
        "{refused}"
    );
    // Its report, asked for whatever the quality, says why.
    let options = SyncOptions {
        min_quality: 0.0,
        ..SyncOptions::default()
    };
    let result = sync_take("walk", &motion, [&insoles[0], &insoles[1]], &options).unwrap();
    let r = &result.report;
    assert!(!r.good, "one jump cannot be good: {:?}", r.notes);
    assert!(r.notes.iter().any(|n| n.contains("one usable sync jump")));
    let mid = 0.5 * (take.plan.jumps[0].landing_s + last);
    for (side, fit) in [(Side::Left, &r.left_insole), (Side::Right, &r.right_insole)] {
        let truth = take.schedule.timing(side).clock;
        let e = ((fit.model.to_suit(truth.from_suit(mid)) - mid) * 1000.0).abs();
        let expected = fit.expected_error_ms.unwrap();
        println!("{side}: error {e:.2} ms mid-take, expected {expected:.2} ms");
        assert!(!fit.drift_estimated);
        assert!(e <= expected, "{side}: {e} ms > expected {expected} ms");
    }
}

#[test]
fn the_imu_lag_behind_the_pressures_is_measured_and_the_gyro_state_reported() {
    let mut lags = Vec::new();
    for (tau, gyro) in [
        (0.0, underfoot_sim::sensor::Gyro::Present),
        (0.02, underfoot_sim::sensor::Gyro::Absent),
    ] {
        let mut model = SensorModel::fixed(true);
        for insole in model.insoles.iter_mut() {
            insole.filter.causal_time_constant_s = tau;
            insole.gyro = gyro;
        }
        let cfg = TakeConfig {
            sensor_model: Some(model),
            ..TakeConfig::new(Activity::Walk, 10.0)
        };
        let (take, motion, insoles) = simulated_with(cfg, 91);
        let r = sync_take(
            "walk",
            &motion,
            [&insoles[0], &insoles[1]],
            &SyncOptions::default(),
        )
        .unwrap();
        let fits = [&r.report.left_insole, &r.report.right_insole];
        let want = match gyro {
            underfoot_sim::sensor::Gyro::Present => underfoot_sync::clock::GyroState::Present,
            _ => underfoot_sync::clock::GyroState::Absent,
        };
        assert!(fits.iter().all(|f| f.gyro == want), "{:?}", r.report.notes);
        // The clock itself does not move with the IMU's delay.
        assert!(errors(&take, &r).iter().all(|e| *e < 1.0));
        lags.push(fits.map(|f| f.imu_lag_ms.unwrap()));
    }
    // A first-order low-pass delays a step's edges by about its time constant.
    for (before, after) in lags[0].iter().zip(&lags[1]) {
        let d = after - before;
        println!("IMU lag grows by {d:.1} ms with a 20 ms causal filter");
        assert!((12.0..=28.0).contains(&d), "{d} ms");
    }
}
