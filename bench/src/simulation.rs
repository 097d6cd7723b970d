//! `bench sim`: simulating and writing one subject-hour (every activity,
//! MVNX at 240 Hz with all kinematic elements, the text export and the
//! truth) on disk.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use underfoot_sim::session::{SessionSummary, simulate_session};
use underfoot_sim::{Activity, SessionConfig};

use crate::error::BenchError;

const MB: f64 = 1e6;

/// How much to simulate, and where.
#[derive(clap::Args, Clone, Debug)]
pub struct Options {
    /// Minutes of recording to simulate.
    #[arg(long, default_value_t = 60.0)]
    pub minutes: f64,
    /// Worker threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// Folder to write into (a temporary folder by default, removed after).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Simulates `minutes` of recording of one subject on `jobs` threads (0:
/// one per core) into `out` (a temporary folder without one).
pub fn run(options: &Options, out: &mut dyn Write) -> Result<(), BenchError> {
    let Options { minutes, jobs, .. } = *options;
    let tmp;
    let dir = match &options.out {
        Some(d) => d.as_path(),
        None => {
            tmp = tempfile::tempdir()?;
            tmp.path()
        }
    };
    let start = Instant::now();
    let summary = simulate_one_subject(minutes, 1, dir, jobs)?;
    let wall = start.elapsed().as_secs_f64();
    let recorded = summary.recorded_s() / 60.0;
    let mvnx = summary.mvnx_bytes() as f64;
    let text = summary.text_bytes() as f64;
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
