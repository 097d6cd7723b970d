//! Sync accuracy against the simulator's truth, on a fixed set of seeds.
//!
//! Bounds (issue 4): median absolute timing error <= 1 ms and 95th percentile
//! <= 3 ms for each insole at both jumps and at the middle of the take; drift
//! error <= 5 ppm when the jumps are at least 60 s apart.

use crate::common;

use common::{simulated, simulated_with};
use underfoot_drivers::Side;
use underfoot_sim::{Activity, Take, TakeConfig};
use underfoot_sync::{SyncOptions, SyncResult, sync_take};

/// Timing errors (ms) of each insole at both jumps and mid-take, and drift
/// errors (ppm).
fn errors(take: &Take, result: &SyncResult) -> (Vec<f64>, Vec<f64>) {
    let mut timing = Vec::new();
    let mut drift = Vec::new();
    for (side, fit) in [
        (Side::Left, &result.report.left_insole),
        (Side::Right, &result.report.right_insole),
    ] {
        let e = take.clock_errors(side, fit.model.offset_s, fit.model.drift_ppm);
        timing.extend(e.timing_ms);
        drift.push(e.drift_ppm);
    }
    (timing, drift)
}

/// The workspace's one quantile definition; an empty list fails the test.
fn percentile(v: Vec<f64>, p: f64) -> f64 {
    underfoot_drivers::quantile::quantile(&v, p).expect("errors to rank")
}

/// The activities in turn: the first 6 of the sync's rotation.
const ACTIVITIES: usize = 6;

#[test]
fn timing_errors_on_fifty_takes() {
    let mut all = Vec::new();
    for seed in 0..50u64 {
        let activity = Activity::sync_rotation(seed, ACTIVITIES);
        let (take, motion, insoles) = simulated(activity, 15.0, 1000 + seed);
        let result = sync_take(
            activity.name(),
            &motion,
            [&insoles[0], &insoles[1]],
            &SyncOptions::default(),
        )
        .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        let (timing, _) = errors(&take, &result);
        println!(
            "seed {seed:2} {:13} errors ms {:?}",
            activity.name(),
            timing
                .iter()
                .map(|e| (e * 100.0).round() / 100.0)
                .collect::<Vec<_>>()
        );
        all.extend(timing.into_iter().map(f64::abs));
    }
    let median = percentile(all.clone(), 0.5);
    let p95 = percentile(all.clone(), 0.95);
    println!(
        "timing |error|: median {median:.3} ms, 95th percentile {p95:.3} ms, max {:.3} ms over {} values",
        percentile(all.clone(), 1.0),
        all.len()
    );
    assert!(median <= 1.0, "median {median} ms");
    assert!(p95 <= 3.0, "95th percentile {p95} ms");
}

#[test]
fn drift_errors_with_jumps_a_minute_apart() {
    let mut worst: f64 = 0.0;
    for seed in 0..6u64 {
        let activity = Activity::sync_rotation(seed, ACTIVITIES);
        let (take, motion, insoles) = simulated_with(TakeConfig::new(activity, 60.0), 2000 + seed);
        let result = sync_take(
            activity.name(),
            &motion,
            [&insoles[0], &insoles[1]],
            &SyncOptions::default(),
        )
        .unwrap();
        let (_, drift) = errors(&take, &result);
        println!(
            "seed {seed} {:13} drift errors ppm {drift:?} windows {} {}",
            activity.name(),
            result.report.left_insole.windows_used,
            result.report.right_insole.windows_used
        );
        worst = drift.iter().fold(worst, |w, d| w.max(d.abs()));
    }
    assert!(worst <= 5.0, "drift error {worst} ppm");
}
