//! `underfoot bench sync`: the sync against the simulator's truth, and its speed.

use std::time::Instant;

use anyhow::{Context, Result};
use underfoot_drivers::Side;
use underfoot_sim::session::session_subjects;
use underfoot_sim::{Activity, Take, TakeConfig};
use underfoot_sync::{InsoleTrack, MotionTrack, SyncOptions, SyncResult, read_take, sync_take};

const ACTIVITIES: [Activity; 8] = [
    Activity::Walk,
    Activity::Run,
    Activity::Idle,
    Activity::Hop,
    Activity::StairsUp,
    Activity::Jump,
    Activity::Sit,
    Activity::RunSideways,
];

/// A simulated take through its files' bytes, and the sync of it.
pub fn simulate_and_sync(
    activity: Activity,
    seconds: f64,
    seed: u64,
) -> Result<(Take, MotionTrack, [InsoleTrack; 2], SyncResult)> {
    let subject = &session_subjects(4, seed / 7)[(seed % 4) as usize];
    let take = Take::new(
        subject,
        activity.name(),
        &TakeConfig::new(activity, seconds),
        seed,
    );
    let (mvnx, text) = take.file_bytes()?;
    let (motion, insoles) = read_take(&mvnx[..], "take.mvnx", &text[..], "take.txt")?;
    let result = sync_take(
        activity.name(),
        &motion,
        [&insoles[0], &insoles[1]],
        &SyncOptions::default(),
    )
    .with_context(|| format!("seed {seed} ({activity})"))?;
    Ok((take, motion, insoles, result))
}

/// Timing errors (ms) of both insoles at the first jump, the last and mid-take.
pub fn timing_errors(take: &Take, r: &SyncResult) -> [[f64; 3]; 2] {
    let mid = 0.5 * (take.plan.jumps[0].landing_s + take.plan.jumps[1].takeoff_s);
    let events = [
        take.plan.jumps[0].takeoff_s,
        take.plan.jumps[1].takeoff_s,
        mid,
    ];
    [
        (Side::Left, &r.report.left_insole),
        (Side::Right, &r.report.right_insole),
    ]
    .map(|(side, fit)| {
        let truth = take.schedule.timing(side).clock;
        events.map(|t| (fit.model.to_suit(truth.from_suit(t)) - t) * 1000.0)
    })
}

fn stats(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let at = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    (at(0.5), at(0.95), at(1.0))
}

pub fn run(seeds: u64, seconds: f64, long_takes: u64) -> Result<()> {
    let mut table: [[Vec<f64>; 3]; 2] = Default::default();
    for seed in 0..seeds {
        let activity = ACTIVITIES[seed as usize % ACTIVITIES.len()];
        let (take, _, _, r) = simulate_and_sync(activity, seconds, 10_000 + seed)?;
        let e = timing_errors(&take, &r);
        for side in 0..2 {
            for k in 0..3 {
                table[side][k].push(e[side][k].abs());
            }
        }
    }
    println!(
        "sync timing |error| over {seeds} simulated takes ({seconds} s of activity each), ms:"
    );
    println!(
        "  {:<13} {:>10} {:>10} {:>10} {:>10}",
        "insole", "event", "median", "95th pct", "max"
    );
    for (side, name) in ["left", "right"].iter().enumerate() {
        for (k, event) in ["first jump", "last jump", "mid-take"].iter().enumerate() {
            let (m, p, x) = stats(table[side][k].clone());
            println!("  {name:<13} {event:>10} {m:>10.3} {p:>10.3} {x:>10.3}");
        }
    }
    let mut drift = Vec::new();
    let mut speed = f64::INFINITY;
    for seed in 0..long_takes {
        let activity = ACTIVITIES[seed as usize % ACTIVITIES.len()];
        let (take, motion, insoles, r) = simulate_and_sync(activity, 60.0, 20_000 + seed)?;
        for (side, fit) in [
            (Side::Left, &r.report.left_insole),
            (Side::Right, &r.report.right_insole),
        ] {
            drift.push((fit.model.drift_ppm - take.schedule.timing(side).clock.drift_ppm).abs());
        }
        if seed < 3 {
            for _ in 0..3 {
                let t = Instant::now();
                sync_take(
                    "bench",
                    &motion,
                    [&insoles[0], &insoles[1]],
                    &SyncOptions::default(),
                )?;
                speed = speed.min(t.elapsed().as_secs_f64());
            }
        }
    }
    let (m, p, x) = stats(drift);
    println!(
        "drift |error| over {long_takes} takes with jumps about 70 s apart, ppm: median {m:.2}, 95th pct {p:.2}, max {x:.2}"
    );
    println!(
        "speed: sync of a take with 60 s of activity (detection, fit, resampling, trimming) in {:.1} ms (best of 3 runs on 3 takes, one thread)",
        speed * 1000.0
    );
    Ok(())
}
