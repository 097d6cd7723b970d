//! Sync accuracy against the simulator's truth, on a fixed set of seeds.
//!
//! Bounds (issue 4): median absolute timing error <= 1 ms and 95th percentile
//! <= 3 ms for each insole at both jumps and at the middle of the take; drift
//! error <= 5 ppm when the jumps are at least 60 s apart.

use underfoot_drivers::mvnx::MvnxReader;
use underfoot_drivers::opengo::{Decimals, ReadOptions, read_opengo_from, write_opengo_to};
use underfoot_drivers::Side;
use underfoot_sim::session::session_subjects;
use underfoot_sim::{Activity, Take, TakeConfig};
use underfoot_sync::{InsoleTrack, MotionTrack, SyncOptions, SyncResult, sync_take};

/// Simulates a take and reads it back from its files' bytes.
pub fn simulated(activity: Activity, seconds: f64, seed: u64) -> (Take, MotionTrack, [InsoleTrack; 2]) {
    simulated_with(TakeConfig::new(activity, seconds), seed)
}

pub fn simulated_with(cfg: TakeConfig, seed: u64) -> (Take, MotionTrack, [InsoleTrack; 2]) {
    let activity = cfg.activity;
    let subject = &session_subjects(4, seed / 7)[(seed % 4) as usize];
    let take = Take::new(subject, activity.name(), &cfg, seed);
    let bytes = take.write_mvnx(Vec::new()).unwrap();
    let mut reader = MvnxReader::new(&bytes[..], "take.mvnx").unwrap();
    let normal: Vec<_> = (&mut reader).collect::<Result<_, _>>().unwrap();
    let (header, calibration) = reader.into_parts();
    let motion = MotionTrack::from_mvnx("take.mvnx", &header, &calibration, &normal).unwrap();
    let mut text = Vec::new();
    write_opengo_to(&mut text, &take.opengo(), Decimals::Moticon).unwrap();
    let export = read_opengo_from(&text[..], "take.txt", &ReadOptions::default()).unwrap();
    let insoles = [
        InsoleTrack::from_export("take.txt", &export, Side::Left).unwrap(),
        InsoleTrack::from_export("take.txt", &export, Side::Right).unwrap(),
    ];
    (take, motion, insoles)
}

/// Timing errors (ms) of each insole at both jumps and mid-take, and drift
/// errors (ppm).
fn errors(take: &Take, result: &SyncResult) -> (Vec<f64>, Vec<f64>) {
    let mut timing = Vec::new();
    let mut drift = Vec::new();
    let mid = 0.5 * (take.plan.jumps[0].landing_s + take.plan.jumps[1].takeoff_s);
    for (side, fit) in [(Side::Left, &result.report.left_insole), (Side::Right, &result.report.right_insole)] {
        let truth = take.schedule.timing(side).clock;
        for t_suit in [take.plan.jumps[0].takeoff_s, take.plan.jumps[1].takeoff_s, mid] {
            let tau = truth.from_suit(t_suit);
            timing.push((fit.model.to_suit(tau) - t_suit) * 1000.0);
        }
        drift.push(fit.model.drift_ppm - truth.drift_ppm);
    }
    (timing, drift)
}

fn percentile(mut v: Vec<f64>, p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

const ACTIVITIES: [Activity; 6] = [
    Activity::Walk,
    Activity::Run,
    Activity::Idle,
    Activity::Hop,
    Activity::StairsUp,
    Activity::Jump,
];

#[test]
fn timing_errors_on_fifty_takes() {
    let mut all = Vec::new();
    for seed in 0..50u64 {
        let activity = ACTIVITIES[seed as usize % ACTIVITIES.len()];
        let (take, motion, insoles) = simulated(activity, 15.0, 1000 + seed);
        let result = sync_take(activity.name(), &motion, [&insoles[0], &insoles[1]], &SyncOptions::default())
            .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        let (timing, _) = errors(&take, &result);
        println!("seed {seed:2} {:13} errors ms {:?}", activity.name(), timing.iter().map(|e| (e * 100.0).round() / 100.0).collect::<Vec<_>>());
        all.extend(timing.into_iter().map(f64::abs));
    }
    let median = percentile(all.clone(), 0.5);
    let p95 = percentile(all.clone(), 0.95);
    println!("timing |error|: median {median:.3} ms, 95th percentile {p95:.3} ms, max {:.3} ms over {} values", percentile(all.clone(), 1.0), all.len());
    assert!(median <= 1.0, "median {median} ms");
    assert!(p95 <= 3.0, "95th percentile {p95} ms");
}

#[test]
fn drift_errors_with_jumps_a_minute_apart() {
    let mut worst: f64 = 0.0;
    for seed in 0..6u64 {
        let activity = ACTIVITIES[seed as usize % ACTIVITIES.len()];
        let mut cfg = TakeConfig::new(activity, 60.0);
        if std::env::var("NO_JITTER").is_ok() { cfg.clock.jitter_std_s = 0.0; }
        if std::env::var("NO_IMPACT").is_ok() { cfg.noise.impact_g = 0.0; }
        if std::env::var("NO_NOISE").is_ok() { cfg.noise.acceleration_std_g = 0.0; cfg.noise.angular_rate_std_dps = 0.0; cfg.noise.acceleration_bias_std_g = 0.0; cfg.noise.angular_rate_bias_std_dps = 0.0; }
        let (take, motion, insoles) = simulated_with(cfg, 2000 + seed);
        let result = sync_take(activity.name(), &motion, [&insoles[0], &insoles[1]], &SyncOptions::default()).unwrap();
        let (_, drift) = errors(&take, &result);
        println!("seed {seed} {:13} drift errors ppm {drift:?} windows {} {}", activity.name(), result.report.left_insole.windows_used, result.report.right_insole.windows_used);
        worst = drift.iter().fold(worst, |w, d| w.max(d.abs()));
    }
    assert!(worst <= 5.0, "drift error {worst} ppm");
}

#[test]
#[ignore]
fn debug_windows() {
    use underfoot_sync::{clock, signal};
    let seed: u64 = std::env::var("SEED").unwrap_or("2001".into()).parse().unwrap();
    let activity: Activity = std::env::var("ACT").unwrap_or("run".into()).parse().unwrap();
    let mut cfg = TakeConfig::new(activity, 60.0);
    if std::env::var("NO_JITTER").is_ok() { cfg.clock.jitter_std_s = 0.0; }
    let (take, motion, insoles) = simulated_with(cfg, seed);
    let truth = take.schedule.timing(Side::Left).clock;
    let model = underfoot_sync::ClockModel { offset_s: truth.offset_s, drift_ppm: truth.drift_ppm };
    let imu = signal::VirtualImu::new(&motion, 0);
    let g = signal::insole_g(&insoles[0]);
    let d = signal::insole_dps(&insoles[0]);
    let t = &insoles[0].time_s;
    let mut a = t[0];
    let mut line = String::new();
    while a + 2.0 <= t[t.len() - 1] {
        if let Some((lag, _, _)) = clock::refine(&[(&|x| imu.g_at(x), &g), (&|x| imu.dps_at(x), &d)], t, (a, a + 2.0), &model, 15) {
            line += &format!("{:+.2} ", lag * 1000.0);
        }
        a += 4.0;
    }
    println!("lags {line}");
}
