//! `underfoot bench`: the benches' arguments; the measuring is
//! `underfoot_bench`'s, which writes its report to this program's output.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Subcommand;
use underfoot_bench::models::PyTorch;
use underfoot_bench::recover::Options;

#[derive(Subcommand)]
pub enum Bench {
    /// Parse throughput of MVNX and OpenGo text (single thread).
    Formats {
        /// Size of the generated MVNX file, MB.
        #[arg(long, default_value_t = 100)]
        mvnx_mb: u64,
        /// Size of the generated text export, MB.
        #[arg(long, default_value_t = 20)]
        text_mb: u64,
        /// Timed repetitions; the best is reported.
        #[arg(long, default_value_t = 3)]
        runs: usize,
    },
    /// Simulating and writing one subject-hour: every activity, MVNX 240 Hz with
    /// all kinematic elements, text export and truth, on disk.
    Sim {
        /// Minutes of recording to simulate.
        #[arg(long, default_value_t = 60.0)]
        minutes: f64,
        /// Worker threads (0: one per core).
        #[arg(long, default_value_t = 0)]
        jobs: usize,
        /// Folder to write into (a temporary folder by default, removed after).
        #[arg(long)]
        out: Option<std::path::PathBuf>,
    },
    /// Building a dataset from a simulated UnderPressure-sized subject (about 34
    /// minutes of takes): raw input MB/s.
    Build {
        /// Minutes of recording to simulate.
        #[arg(long, default_value_t = 34.0)]
        minutes: f64,
        /// Worker threads for the build (0: one per core).
        #[arg(long, default_value_t = 0)]
        jobs: usize,
    },
    /// Sync accuracy against the simulator's truth over many seeds, per sensor
    /// model class, and the time a sync of a 60 s take takes (files already read).
    Sync {
        /// Simulated takes for the timing errors (activities in turn).
        #[arg(long, default_value_t = 240)]
        seeds: u64,
        /// Activity seconds of those takes.
        #[arg(
            long,
            default_value_t = 15.0,
            allow_negative_numbers = true,
            value_parser = crate::arg_value::seconds
        )]
        seconds: f64,
        /// Takes with 60 s of activity for the drift errors.
        #[arg(long, default_value_t = 12)]
        long_takes: u64,
        /// `random`: a sensor model drawn per take (IMU placement, filter, gyro,
        /// suit acceleration source, noise, rate, ...); `fixed`: the reference one.
        #[arg(long, default_value = "random")]
        sensor_models: underfoot_sim::SensorModels,
    },
    /// Live protocols: MXTP02 and OpenGo datagrams parsed per second on one
    /// core; then simulated suits and insoles received on loopback (loss, the
    /// latency from each datagram's send to its receive stamp, CPU).
    Live {
        #[arg(long, default_value_t = 50)]
        suits: usize,
        /// Insole pairs (one OpenGo datagram carries both sides).
        #[arg(long, default_value_t = 100)]
        pairs: usize,
        /// Seconds on loopback (0: parsing only).
        #[arg(
            long,
            default_value_t = 30.0,
            allow_negative_numbers = true,
            value_parser = crate::arg_value::seconds
        )]
        seconds: f64,
        /// Datagrams per parsing run.
        #[arg(long, default_value_t = 4_000_000)]
        datagrams: u64,
        /// The loopback figures only, as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// The recorder: simulated suits and insole pairs on loopback recorded as
    /// one take (losses, the recorder's CPU, receive-to-disk latency, MB/min).
    Record {
        #[arg(long, default_value_t = 20)]
        suits: usize,
        /// Insole pairs (one OpenGo device each: 20 pairs are 40 insoles).
        #[arg(long, default_value_t = 20)]
        pairs: usize,
        #[arg(
            long,
            default_value_t = 60.0,
            allow_negative_numbers = true,
            value_parser = crate::arg_value::seconds
        )]
        seconds: f64,
    },
    /// Footskate cleanup of one simulated walk with the published settings.
    Cleanup {
        #[arg(long, default_value_t = 500)]
        frames: usize,
        #[arg(long, default_value_t = 100)]
        iterations: usize,
        #[arg(long, default_value_t = 2)]
        runs: usize,
        /// A Ψ checkpoint (default: Ψ freshly initialised; the time is the same).
        #[arg(long)]
        checkpoint: Option<std::path::PathBuf>,
    },
    /// Ψ's inference and training-step speed on each CPU backend (batch 64 x
    /// 240 frames by default; threads from RAYON_NUM_THREADS).
    Models {
        #[arg(long, default_value_t = 64)]
        batch: usize,
        #[arg(long, default_value_t = 240)]
        frames: usize,
        /// Timed repetitions; the best is reported.
        #[arg(long, default_value_t = 3)]
        runs: usize,
        /// One backend only.
        #[arg(long, value_enum)]
        backend: Option<underfoot_models::Backend>,
        /// A Python interpreter with PyTorch: times Ψ in PyTorch in this same
        /// run (`bench/pytorch_psi.py`, at the same batch, frames, runs and
        /// threads) and prints the ratios to it. Without it, no ratio is printed.
        #[arg(long, value_name = "PYTHON")]
        pytorch: Option<std::path::PathBuf>,
        /// With --pytorch: time `DeepNetwork` from this checkout of the
        /// published UnderPressure code instead of our PyTorch version of it.
        #[arg(long, value_name = "DIR", requires = "pytorch")]
        underpressure: Option<std::path::PathBuf>,
        /// Instead of timing: hold the fused layers to the generic ones on
        /// ndarray at this batch and length (outputs and every gradient,
        /// within 1e-5 relative), print which gemm kernels this CPU runs,
        /// and fail if any differs.
        #[arg(long)]
        check: bool,
    },
    /// Recovering a one-hour, 60-device take torn by a crash: its size, the
    /// time, the peak memory of the scan and of the recovery.
    Recover(RecoverArgs),
    /// Every benchmark above at its defaults, each in a child process; with
    /// `--markdown FILE`, their outputs written as FILE (BENCHMARKS.md) with
    /// the commit, the machine and the date.
    All {
        #[arg(long, value_name = "FILE")]
        markdown: Option<std::path::PathBuf>,
        /// Small sizes: a check that every benchmark runs, not figures to report.
        #[arg(long)]
        quick: bool,
        /// Passed to `bench models`: PyTorch timed in the same run, for the
        /// ratios (without it, `models` prints none).
        #[arg(long, value_name = "PYTHON")]
        pytorch: Option<std::path::PathBuf>,
    },
}

#[derive(clap::Args)]
pub struct RecoverArgs {
    /// Minutes of recording in the take.
    #[arg(long, default_value_t = 60.0)]
    minutes: f64,
    /// Devices: a third MVN suits at 60 Hz, a third OpenGo insole pairs at
    /// 100 Hz, a third Xbus trackers at 100 Hz.
    #[arg(long, default_value_t = 60)]
    devices: usize,
    /// Folder to write the session into (a temporary folder by default,
    /// removed after); it needs about twice the take's size.
    #[arg(long)]
    out: Option<PathBuf>,
    /// (Internal) scan this raw log and print what it took, as JSON.
    #[arg(long, hide = true)]
    child_scan: Option<PathBuf>,
    /// (Internal) recover this session and print what it took, as JSON.
    #[arg(long, hide = true)]
    child_recover: Option<PathBuf>,
}

/// This program, for the benches that run it in child processes.
fn program() -> Result<PathBuf> {
    std::env::current_exe().context("finding this program")
}

pub fn run(what: Bench) -> Result<()> {
    let mut stdout = std::io::stdout().lock();
    let out: &mut dyn Write = &mut stdout;
    match what {
        Bench::Formats {
            mvnx_mb,
            text_mb,
            runs,
        } => underfoot_bench::formats::run(mvnx_mb, text_mb, runs, out)?,
        Bench::Sim {
            minutes,
            jobs,
            out: dir,
        } => {
            let (dir, _tmp) = crate::demo::folder(dir)?;
            underfoot_bench::simulation::run(minutes, jobs, &dir, out)?
        }
        Bench::Build { minutes, jobs } => underfoot_bench::build::run(minutes, jobs, out)?,
        Bench::Sync {
            seeds,
            seconds,
            long_takes,
            sensor_models,
        } => underfoot_bench::sync::run(seeds, seconds, long_takes, sensor_models, out)?,
        Bench::Live {
            suits,
            pairs,
            seconds,
            datagrams,
            json,
        } => underfoot_bench::live::run(suits, pairs, seconds, datagrams, json, out)?,
        Bench::Record {
            suits,
            pairs,
            seconds,
        } => underfoot_bench::record::run(suits, pairs, seconds, out)?,
        Bench::Cleanup {
            frames,
            iterations,
            runs,
            checkpoint,
        } => underfoot_bench::cleanup::run(frames, iterations, runs, checkpoint.as_deref(), out)?,
        Bench::Models {
            batch,
            frames,
            runs,
            backend,
            pytorch,
            underpressure,
            check,
        } => models(
            batch,
            frames,
            runs,
            backend,
            pytorch.map(|python| PyTorch {
                python,
                underpressure,
            }),
            check,
            out,
        )?,
        Bench::Recover(args) => recover(args, out)?,
        Bench::All {
            markdown,
            quick,
            pytorch,
        } => underfoot_bench::all::run(
            &program()?,
            markdown.as_deref(),
            quick,
            pytorch.as_deref(),
            out,
            &mut std::io::stderr(),
        )?,
    }
    Ok(())
}

fn models(
    batch: usize,
    frames: usize,
    runs: usize,
    backend: Option<underfoot_models::Backend>,
    pytorch: Option<PyTorch>,
    check: bool,
    out: &mut dyn Write,
) -> Result<()> {
    if check {
        underfoot_bench::models::check_fused(batch, frames, out)?;
    } else {
        underfoot_bench::models::run(batch, frames, runs, backend, pytorch.as_ref(), out)?;
    }
    Ok(())
}

fn recover(args: RecoverArgs, out: &mut dyn Write) -> Result<()> {
    if let Some(path) = &args.child_scan {
        return Ok(underfoot_bench::recover::child_scan(path, out)?);
    }
    if let Some(dir) = &args.child_recover {
        return Ok(underfoot_bench::recover::child_recover(dir, out)?);
    }
    let options = Options {
        minutes: args.minutes,
        devices: args.devices,
        dir: args.out,
    };
    Ok(underfoot_bench::recover::run(&options, &program()?, out)?)
}
