//! `bench sim`: simulating and writing one subject-hour (every activity,
//! MVNX at 240 Hz with all kinematic elements, the text export and the
//! truth) on disk.

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use underfoot_sim::session::{SessionSummary, simulate_session};
use underfoot_sim::{Activity, SessionConfig};

use crate::error::BenchError;

const MB: f64 = 1e6;

/// Simulates `minutes` of recording of one subject on `jobs` threads (0:
/// one per core) into `dir`.
pub fn run(minutes: f64, jobs: usize, dir: &Path, out: &mut dyn Write) -> Result<(), BenchError> {
    let start = Instant::now();
    let summary = simulate_one_subject(minutes, 1, dir, jobs)?;
    let wall = start.elapsed().as_secs_f64();
    let recorded: f64 = summary.takes.iter().map(|t| t.seconds).sum::<f64>() / 60.0;
    let mvnx: f64 = summary.takes.iter().map(|t| t.mvnx_bytes as f64).sum();
    let text: f64 = summary.takes.iter().map(|t| t.text_bytes as f64).sum();
    writeln!(
        out,
        "sim   {:.1} min recorded ({} takes, {} threads) in {wall:.1} s: {:.0}x real time; one subject-hour in {:.1} s",
        recorded,
        summary.takes.len(),
        threads(jobs),
        recorded * 60.0 / wall,
        wall * 60.0 / recorded
    )?;
    writeln!(
        out,
        "      MVNX {:.1} MB/min of recording ({:.0} MB), text {:.2} MB/min ({:.0} MB); written at {:.0} MB/s",
        mvnx / MB / recorded,
        mvnx / MB,
        text / MB / recorded,
        text / MB,
        (mvnx + text) / MB / wall
    )?;
    Ok(())
}

/// One subject doing every activity in turn for about `minutes` in all.
pub(crate) fn simulate_one_subject(
    minutes: f64,
    seed: u64,
    dir: &Path,
    jobs: usize,
) -> Result<SessionSummary, BenchError> {
    let activities = Activity::ALL.to_vec();
    // Each take adds about 12 s of sync jumps and quiet standing to its activity.
    let per_take = (minutes * 60.0 / activities.len() as f64 - 12.0).max(5.0);
    let cfg = SessionConfig::new(1, activities, per_take, seed);
    Ok(simulate_session(&cfg, dir, jobs, &mut |_| {})?)
}

/// The threads `jobs` asks for (0: one per core).
pub(crate) fn threads(jobs: usize) -> usize {
    if jobs == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        jobs
    }
}
