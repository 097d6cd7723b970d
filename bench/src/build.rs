//! `bench build`: building a dataset from a simulated UnderPressure-sized
//! subject (about 34 minutes of takes), in MB/s of raw input.

use std::io::Write;
use std::time::Instant;

use underfoot_dataset::build::{BuildOptions, Outcome, build};

use crate::error::{BenchError, check};
use crate::simulation::{simulate_one_subject, threads};

const MB: f64 = 1e6;

/// How much to build, on how many threads.
#[derive(clap::Args, Clone, Debug)]
pub struct Options {
    /// Minutes of recording to simulate.
    #[arg(long, default_value_t = 34.0)]
    pub minutes: f64,
    /// Worker threads for the build (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
}

/// Builds `minutes` of one simulated subject's takes on `jobs` threads (0:
/// one per core).
pub fn run(options: &Options, out: &mut dyn Write) -> Result<(), BenchError> {
    let Options { minutes, jobs } = *options;
    let raw = tempfile::tempdir()?;
    let dataset = tempfile::tempdir()?;
    let summary = simulate_one_subject(minutes, 3, raw.path(), 0)?;
    let bytes = summary.mvnx_bytes() + summary.text_bytes();
    let recorded = summary.recorded_s() / 60.0;
    let options = BuildOptions {
        jobs,
        ..Default::default()
    };
    let start = Instant::now();
    let reports = build(raw.path(), dataset.path(), &options, &mut |_, _, _| {})?;
    let wall = start.elapsed().as_secs_f64();
    let failed = reports
        .iter()
        .filter(|r| matches!(r.outcome, Outcome::Failed(_)))
        .count();
    check(failed == 0, || format!("{failed} takes failed"))?;
    writeln!(
        out,
        "build {recorded:.1} min recorded ({} takes, {:.0} MB of MVNX and text) in {wall:.2} s on {} threads: {:.0} MB/s of raw input",
        reports.len(),
        bytes as f64 / MB,
        threads(jobs),
        bytes as f64 / MB / wall
    )?;
    Ok(())
}
