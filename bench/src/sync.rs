//! `underfoot bench sync`: the sync against the simulator's truth, per sensor
//! model class, and its speed.

use std::collections::BTreeMap;
use std::io::Write;
use std::time::Instant;

use underfoot_drivers::Side;
use underfoot_sim::session::session_subjects;
use underfoot_sim::{Activity, ClockErrors, SensorModels, Take, TakeConfig};
use underfoot_sync::{InsoleTrack, MotionTrack, SyncOptions, SyncResult, read_take, sync_take};

use crate::error::BenchError;

/// The takes to sync.
#[derive(clap::Args, Clone, Debug)]
pub struct Options {
    /// Simulated takes for the timing errors (activities in turn).
    #[arg(long, default_value_t = 240)]
    pub seeds: u64,
    /// Activity seconds of those takes.
    #[arg(
        long,
        default_value_t = 15.0,
        allow_negative_numbers = true,
        value_parser = crate::seconds::parse
    )]
    pub seconds: f64,
    /// Takes with 60 s of activity for the drift errors.
    #[arg(long, default_value_t = 12)]
    pub long_takes: u64,
    /// `random`: a sensor model drawn per take (IMU placement, filter, gyro,
    /// suit acceleration source, noise, rate, ...); `fixed`: the reference one.
    #[arg(long, default_value = "random")]
    pub sensor_models: SensorModels,
}

/// Every activity of the rotation the sync's accuracy turns over.
const ROTATION: usize = Activity::SYNC_ROTATION.len();

/// A simulated take through its files' bytes, and the sync of it.
pub fn simulate_and_sync(
    activity: Activity,
    seconds: f64,
    seed: u64,
    sensors: SensorModels,
) -> Result<(Take, MotionTrack, [InsoleTrack; 2], SyncResult), BenchError> {
    let subject = &session_subjects(4, seed / 7)[(seed % 4) as usize];
    let config = TakeConfig {
        sensors,
        ..TakeConfig::new(activity, seconds)
    };
    let take = Take::new(subject, activity.name(), &config, seed);
    let (mvnx, text) = take.file_bytes()?;
    let (motion, insoles) = read_take(&mvnx[..], "take.mvnx", &text[..], "take.txt")?;
    // Every alignment is measured against the truth, the ones `build` would
    // refuse for their quality too: how often the quality is right is part of
    // what the bench reports.
    let options = SyncOptions {
        min_quality: 0.0,
        ..SyncOptions::default()
    };
    let result = sync_take(
        activity.name(),
        &motion,
        [&insoles[0], &insoles[1]],
        &options,
    )
    .map_err(|source| BenchError::SyncOf {
        take: format!("seed {seed} ({activity}, {sensors} sensor model)"),
        source: Box::new(source),
    })?;
    Ok((take, motion, insoles, result))
}

/// Both insoles' clock errors against the truth (left, right).
pub fn clock_errors(take: &Take, r: &SyncResult) -> [ClockErrors; 2] {
    [
        (Side::Left, &r.report.left_insole),
        (Side::Right, &r.report.right_insole),
    ]
    .map(|(side, fit)| take.clock_errors(side, fit.model.offset_s, fit.model.drift_ppm))
}

/// Timing errors (ms) of both insoles at the first jump, the last and mid-take.
pub fn timing_errors(take: &Take, r: &SyncResult) -> [[f64; 3]; 2] {
    clock_errors(take, r).map(|e| e.timing_ms)
}

fn stats(v: Vec<f64>) -> (f64, f64, f64) {
    let at = |p| underfoot_drivers::quantile::quantile(&v, p).unwrap_or(f64::NAN);
    (at(0.5), at(0.95), at(1.0))
}

/// One take's outcome.
struct Outcome {
    classes: Vec<(&'static str, String)>,
    /// |error| at the six instants, ms.
    errors: Vec<f64>,
    good: bool,
    /// Whether each insole's |error| stayed within its expected error.
    covered: [bool; 2],
    sources: [String; 2],
    imu_lag_ms: Vec<f64>,
    causal_s: f64,
}

/// The sync's timing errors over `seeds` takes of `seconds` of activity, per
/// sensor-model class, its drift errors and speed over `long_takes` takes
/// of 60 s.
pub fn run(options: &Options, out: &mut dyn Write) -> Result<(), BenchError> {
    let Options {
        seeds,
        seconds,
        long_takes,
        sensor_models: sensors,
    } = *options;
    let mut table: [[Vec<f64>; 3]; 2] = Default::default();
    let mut outcomes = Vec::new();
    for seed in 0..seeds {
        let activity = Activity::sync_rotation(seed, ROTATION);
        let (take, _, _, r) = simulate_and_sync(activity, seconds, 10_000 + seed, sensors)?;
        let e = timing_errors(&take, &r);
        for side in 0..2 {
            for k in 0..3 {
                table[side][k].push(e[side][k].abs());
            }
        }
        let fits = [&r.report.left_insole, &r.report.right_insole];
        let mut classes = take.sensor.classes();
        classes.push(("activity", activity.name().to_string()));
        outcomes.push(Outcome {
            classes,
            errors: e.iter().flatten().map(|x| x.abs()).collect(),
            good: r.report.good,
            covered: [0, 1].map(|k| {
                let worst = e[k].iter().fold(0.0f64, |m, x| m.max(x.abs()));
                worst <= fits[k].expected_error_ms.unwrap_or(f64::INFINITY)
            }),
            sources: fits.map(|f| f.source.to_string()),
            imu_lag_ms: fits.iter().filter_map(|f| f.imu_lag_ms).collect(),
            causal_s: take.sensor.insoles[0].filter.causal_time_constant_s,
        });
    }
    writeln!(
        out,
        "sync timing |error| over {seeds} simulated takes ({seconds} s of activity each, {sensors} sensor models), ms:"
    )?;
    writeln!(
        out,
        "  {:<13} {:>10} {:>10} {:>10} {:>10}",
        "insole", "event", "median", "95th pct", "max"
    )?;
    for (side, name) in ["left", "right"].iter().enumerate() {
        for (k, event) in ["first jump", "last jump", "mid-take"].iter().enumerate() {
            let (m, p, x) = stats(table[side][k].clone());
            writeln!(
                out,
                "  {name:<13} {event:>10} {m:>10.3} {p:>10.3} {x:>10.3}"
            )?;
        }
    }
    print_classes(&outcomes, out)?;
    print_quality(&outcomes, out)?;
    let mut drift = Vec::new();
    let mut speed = f64::INFINITY;
    for seed in 0..long_takes {
        let activity = Activity::sync_rotation(seed, ROTATION);
        let (take, motion, insoles, r) = simulate_and_sync(activity, 60.0, 20_000 + seed, sensors)?;
        for e in clock_errors(&take, &r) {
            drift.push(e.drift_ppm.abs());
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
    if !drift.is_empty() {
        let (m, p, x) = stats(drift);
        writeln!(
            out,
            "drift |error| over {long_takes} takes with jumps about 70 s apart, ppm: median {m:.2}, 95th pct {p:.2}, max {x:.2}"
        )?;
        writeln!(
            out,
            "speed: sync of a take with 60 s of activity (detection, matching, fit, resampling, trimming) in {:.1} ms (best of 3 runs on 3 takes, one thread)",
            speed * 1000.0
        )?;
    }
    Ok(())
}

/// The error table per sensor-model class: each take's six |errors| pooled.
fn print_classes(outcomes: &[Outcome], out: &mut dyn Write) -> std::io::Result<()> {
    let mut by: BTreeMap<(&str, String), Vec<&Outcome>> = BTreeMap::new();
    for o in outcomes {
        for (what, class) in &o.classes {
            by.entry((what, class.clone())).or_default().push(o);
        }
    }
    writeln!(
        out,
        "per sensor-model class (|error| at both jumps and mid-take, both insoles), ms:"
    )?;
    writeln!(
        out,
        "  {:<18} {:<22} {:>5} {:>8} {:>9} {:>8} {:>6}",
        "what", "class", "takes", "median", "95th pct", "max", "good"
    )?;
    for ((what, class), list) in &by {
        let errors: Vec<f64> = list.iter().flat_map(|o| o.errors.iter().copied()).collect();
        let (m, p, x) = stats(errors);
        let good = list.iter().filter(|o| o.good).count();
        writeln!(
            out,
            "  {what:<18} {class:<22} {:>5} {m:>8.3} {p:>9.3} {x:>8.3} {:>6}",
            list.len(),
            format!("{good}/{}", list.len())
        )?;
    }
    Ok(())
}

/// Whether the report's quality predicts the error, the clock sources, and
/// the IMU lag the sync measured against the causal filters drawn.
fn print_quality(outcomes: &[Outcome], out: &mut dyn Write) -> std::io::Result<()> {
    let good: Vec<f64> = outcomes
        .iter()
        .filter(|o| o.good)
        .flat_map(|o| o.errors.iter().copied())
        .collect();
    let bad: Vec<&Outcome> = outcomes
        .iter()
        .filter(|o| o.errors.iter().any(|e| *e > 5.0))
        .collect();
    let covered = outcomes
        .iter()
        .flat_map(|o| o.covered)
        .filter(|c| *c)
        .count();
    let (_, p95_good, _) = stats(good);
    writeln!(
        out,
        "quality: {} of {} takes flagged good, their 95th pct |error| {p95_good:.3} ms; {} takes over 5 ms, {} of them flagged; |error| within the reported expected error for {covered} of {} insoles",
        outcomes.iter().filter(|o| o.good).count(),
        outcomes.len(),
        bad.len(),
        bad.iter().filter(|o| !o.good).count(),
        2 * outcomes.len()
    )?;
    let mut sources: BTreeMap<&str, usize> = BTreeMap::new();
    for o in outcomes {
        for s in &o.sources {
            *sources.entry(s.as_str()).or_default() += 1;
        }
    }
    writeln!(
        out,
        "clock sources (per insole): {}",
        sources
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    )?;
    // The measured IMU lag against the drawn causal time constant.
    let pairs: Vec<(f64, f64)> = outcomes
        .iter()
        .flat_map(|o| o.imu_lag_ms.iter().map(move |l| (o.causal_s * 1000.0, *l)))
        .collect();
    if !pairs.is_empty() {
        let n = pairs.len() as f64;
        let mx = pairs.iter().map(|p| p.0).sum::<f64>() / n;
        let my = pairs.iter().map(|p| p.1).sum::<f64>() / n;
        let sxy: f64 = pairs.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        let sxx: f64 = pairs.iter().map(|p| (p.0 - mx).powi(2)).sum();
        let slope = if sxx > 0.0 {
            format!(
                "; {:.2} ms more per ms of the causal filter's time constant",
                sxy / sxx
            )
        } else {
            String::new()
        };
        writeln!(
            out,
            "IMU lag behind the pressures, measured per insole: mean {my:.1} ms over {} insoles{slope}",
            pairs.len()
        )?;
    }
    Ok(())
}
