//! `underfoot bench`: the benches' arguments; the measuring is
//! `underfoot_bench`'s, which writes its report to this program's output.

use anyhow::{Context, Result};
use clap::Subcommand;
use underfoot_bench as bench;

#[derive(Subcommand)]
pub enum Bench {
    /// Parse throughput of MVNX and OpenGo text (single thread).
    Formats(bench::formats::Options),
    /// Simulating and writing one subject-hour: every activity, MVNX 240 Hz with
    /// all kinematic elements, text export and truth, on disk.
    Sim(bench::simulation::Options),
    /// Building a dataset from a simulated UnderPressure-sized subject (about 34
    /// minutes of takes): raw input MB/s.
    Build(bench::build::Options),
    /// Sync accuracy against the simulator's truth over many seeds, per sensor
    /// model class, and the time a sync of a 60 s take takes (files already read).
    Sync(bench::sync::Options),
    /// Live protocols: MXTP02 and OpenGo datagrams parsed per second on one
    /// core; then simulated suits and insoles received on loopback (loss, the
    /// latency from each datagram's send to its receive stamp, CPU).
    Live(bench::live::Options),
    /// The recorder: simulated suits and insole pairs on loopback recorded as
    /// one take (losses, the recorder's CPU, receive-to-disk latency, MB/min).
    Record(bench::record::Options),
    /// Footskate cleanup of one simulated walk with the published settings.
    Cleanup(bench::cleanup::Options),
    /// Ψ's inference and training-step speed on each CPU backend (batch 64 x
    /// 240 frames by default; threads from RAYON_NUM_THREADS).
    Models(bench::models::Options),
    /// Recovering a one-hour, 60-device take torn by a crash: its size, the
    /// time, the peak memory of the scan and of the recovery.
    Recover(bench::recover::Options),
    /// Every benchmark above at its defaults, each in a child process; with
    /// `--markdown FILE`, their outputs written as FILE (BENCHMARKS.md) with
    /// the commit, the machine and the date.
    All(bench::all::Options),
}

pub fn run(what: Bench) -> Result<()> {
    let out = &mut std::io::stdout().lock();
    // The benches that run children run this program.
    let program = || std::env::current_exe().context("finding this program");
    match what {
        Bench::Formats(o) => bench::formats::run(&o, out)?,
        Bench::Sim(o) => bench::simulation::run(&o, out)?,
        Bench::Build(o) => bench::build::run(&o, out)?,
        Bench::Sync(o) => bench::sync::run(&o, out)?,
        Bench::Live(o) => bench::live::run(&o, out)?,
        Bench::Record(o) => bench::record::run(&o, out)?,
        Bench::Cleanup(o) => bench::cleanup::run(&o, out)?,
        Bench::Models(o) => bench::models::run(&o, out)?,
        Bench::Recover(o) => bench::recover::run(&o, &program()?, out)?,
        Bench::All(o) => bench::all::run(&o, &program()?, out, &mut std::io::stderr())?,
    }
    Ok(())
}
