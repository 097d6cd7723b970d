//! `underfoot bench`: throughput measurements on generated files.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use clap::Subcommand;
use underfoot_drivers::mvnx::MvnxReader;
use underfoot_drivers::opengo::{Decimals, read_opengo, write_opengo};

use underfoot_sim::session::session_subjects;
use underfoot_sim::{Activity, Take, TakeConfig};

#[path = "recover_bench.rs"]
mod recover_bench;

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
            value_parser = crate::seconds::seconds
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
            value_parser = crate::seconds::seconds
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
            value_parser = crate::seconds::seconds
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
    Recover(recover_bench::Args),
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

pub fn run(what: Bench) -> Result<()> {
    match what {
        Bench::Formats {
            mvnx_mb,
            text_mb,
            runs,
        } => formats(mvnx_mb, text_mb, runs.max(1)),
        Bench::Sim { minutes, jobs, out } => sim(minutes, jobs, out),
        Bench::Build { minutes, jobs } => build(minutes, jobs),
        Bench::Sync {
            seeds,
            seconds,
            long_takes,
            sensor_models,
        } => crate::sync_bench::run(seeds, seconds, long_takes, sensor_models),
        Bench::Live {
            suits,
            pairs,
            seconds,
            datagrams,
            json,
        } => crate::live_bench::run(suits, pairs, seconds, datagrams, json),
        Bench::Record {
            suits,
            pairs,
            seconds,
        } => crate::record_bench::run(suits, pairs, seconds),
        Bench::Cleanup {
            frames,
            iterations,
            runs,
            checkpoint,
        } => crate::cleanup_bench::run(frames, iterations, runs, checkpoint),
        Bench::Models {
            batch,
            frames,
            runs,
            backend,
            pytorch,
            underpressure,
            check,
        } => {
            if check {
                models_check(batch, frames)
            } else {
                let torch = pytorch.map(|python| PyTorch {
                    python,
                    underpressure,
                });
                models(batch, frames, runs, backend, torch.as_ref())
            }
        }
        Bench::Recover(args) => recover_bench::run(args),
        Bench::All {
            markdown,
            quick,
            pytorch,
        } => crate::bench_all::run(markdown.as_deref(), quick, pytorch.as_deref()),
    }
}

const MB: f64 = 1e6;

fn formats(mvnx_mb: u64, text_mb: u64, runs: usize) -> Result<()> {
    let dir = tempfile::tempdir()?;
    let mvnx = dir.path().join("bench.mvnx");
    let frames = write_mvnx(&mvnx, mvnx_mb * 1_000_000)?;
    let size = std::fs::metadata(&mvnx)?.len() as f64;
    let (best, count) = best_of(runs, || {
        let mut n = 0usize;
        for f in MvnxReader::open(&mvnx)? {
            f?;
            n += 1;
        }
        Ok(n)
    })?;
    anyhow::ensure!(count == frames, "read {count} of {frames} frames");
    println!(
        "MVNX  {:7.1} MB, {frames} frames (all elements): best of {runs} {:.3} s = {:6.1} MB/s, {:.0} frames/s",
        size / MB,
        best,
        size / MB / best,
        frames as f64 / best
    );

    let txt = dir.path().join("bench.txt");
    // About 2 MB of text per minute of walking (both insoles at 100 Hz).
    let export = corpus_take((text_mb as f64 / 2.0 * 60.0).max(10.0)).opengo();
    let rows = export.rows();
    write_opengo(&txt, &export, Decimals::Moticon)?;
    let size = std::fs::metadata(&txt)?.len() as f64;
    let (best, count) = best_of(runs, || Ok(read_opengo(&txt)?.rows()))?;
    anyhow::ensure!(count == rows, "read {count} of {rows} rows");
    println!(
        "text  {:7.1} MB, {rows} rows: best of {runs} {:.3} s = {:6.1} MB/s, {:.0} rows/s",
        size / MB,
        best,
        size / MB / best,
        rows as f64 / best
    );
    if let Some(peak) = peak_rss_mb() {
        println!(
            "peak resident memory of this process: {peak:.0} MB (the MVNX reader holds one frame at a time)"
        );
    }
    Ok(())
}

/// A simulated walking take of about `seconds` of activity: the corpus.
fn corpus_take(seconds: f64) -> Take {
    let subject = &session_subjects(1, 1)[0];
    Take::new(
        subject,
        "bench",
        &TakeConfig::new(Activity::Walk, seconds),
        1,
    )
}

fn write_mvnx(path: &Path, bytes: u64) -> Result<usize> {
    // About 57 MB per minute with every kinematic element.
    let take = corpus_take((bytes as f64 / 57e6 * 60.0 - 12.0).max(10.0));
    take.write_mvnx(BufWriter::new(File::create(path)?))?;
    Ok(take.suit_frames)
}

fn sim(minutes: f64, jobs: usize, out: Option<std::path::PathBuf>) -> Result<()> {
    let (dir, _tmp) = crate::demo::folder(out)?;
    let activities = Activity::ALL.to_vec();
    // Each take adds about 12 s of sync jumps and quiet standing to its activity.
    let per_take = (minutes * 60.0 / activities.len() as f64 - 12.0).max(5.0);
    let cfg = underfoot_sim::SessionConfig::new(1, activities, per_take, 1);
    let start = Instant::now();
    let summary = crate::sim::simulate(&cfg, &dir, jobs, true)?;
    let wall = start.elapsed().as_secs_f64();
    let recorded: f64 = summary.takes.iter().map(|t| t.seconds).sum::<f64>() / 60.0;
    let mvnx: f64 = summary.takes.iter().map(|t| t.mvnx_bytes as f64).sum();
    let text: f64 = summary.takes.iter().map(|t| t.text_bytes as f64).sum();
    let threads = if jobs == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        jobs
    };
    println!(
        "sim   {:.1} min recorded ({} takes, {threads} threads) in {wall:.1} s: {:.0}x real time; one subject-hour in {:.1} s",
        recorded,
        summary.takes.len(),
        recorded * 60.0 / wall,
        wall * 60.0 / recorded
    );
    println!(
        "      MVNX {:.1} MB/min of recording ({:.0} MB), text {:.2} MB/min ({:.0} MB); written at {:.0} MB/s",
        mvnx / MB / recorded,
        mvnx / MB,
        text / MB / recorded,
        text / MB,
        (mvnx + text) / MB / wall
    );
    Ok(())
}

fn build(minutes: f64, jobs: usize) -> Result<()> {
    let raw = tempfile::tempdir()?;
    let out = tempfile::tempdir()?;
    let activities = Activity::ALL.to_vec();
    let per_take = (minutes * 60.0 / activities.len() as f64 - 12.0).max(5.0);
    let cfg = underfoot_sim::SessionConfig::new(1, activities, per_take, 3);
    let summary = crate::sim::simulate(&cfg, raw.path(), 0, true)?;
    let bytes: u64 = summary
        .takes
        .iter()
        .map(|t| t.mvnx_bytes + t.text_bytes)
        .sum();
    let recorded: f64 = summary.takes.iter().map(|t| t.seconds).sum::<f64>() / 60.0;
    let options = underfoot_dataset::build::BuildOptions {
        jobs,
        ..Default::default()
    };
    let start = Instant::now();
    let reports =
        underfoot_dataset::build::build(raw.path(), out.path(), &options, &mut |_, _, _| {})?;
    let wall = start.elapsed().as_secs_f64();
    let failed = reports
        .iter()
        .filter(|r| matches!(r.outcome, underfoot_dataset::build::Outcome::Failed(_)))
        .count();
    anyhow::ensure!(failed == 0, "{failed} takes failed");
    let threads = if jobs == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        jobs
    };
    println!(
        "build {recorded:.1} min recorded ({} takes, {:.0} MB of MVNX and text) in {wall:.2} s on {threads} threads: {:.0} MB/s of raw input",
        reports.len(),
        bytes as f64 / MB,
        bytes as f64 / MB / wall
    );
    Ok(())
}

fn best_of(runs: usize, mut f: impl FnMut() -> Result<usize>) -> Result<(f64, usize)> {
    let mut best = f64::INFINITY;
    let mut out = 0;
    for _ in 0..runs {
        let t = Instant::now();
        out = f()?;
        best = best.min(t.elapsed().as_secs_f64());
    }
    Ok((best, out))
}

fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// The PyTorch side of `bench models`: our PyTorch version of Ψ, run by
/// `python` in this same invocation.
pub const PYTORCH_SCRIPT: &str = include_str!("../bench/pytorch_psi.py");

/// How to time PyTorch: the interpreter, and optionally the user's checkout of
/// the published code.
pub struct PyTorch {
    pub python: std::path::PathBuf,
    pub underpressure: Option<std::path::PathBuf>,
}

/// What the script measured.
#[derive(serde::Deserialize)]
struct TorchTiming {
    torch: String,
    threads: usize,
    network: String,
    parameters: u64,
    inference_ms: f64,
    train_step_ms: f64,
}

/// The threads both sides run on: RAYON_NUM_THREADS where set, else every core.
fn bench_threads() -> usize {
    std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|&n: &usize| n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// Runs `bench/pytorch_psi.py` (written to a temporary file) with the user's
/// interpreter; its last line of output is the JSON result.
fn time_pytorch(t: &PyTorch, batch: usize, frames: usize, runs: usize) -> Result<TorchTiming> {
    use anyhow::Context as _;
    let dir = tempfile::tempdir()?;
    let script = dir.path().join("pytorch_psi.py");
    std::fs::write(&script, PYTORCH_SCRIPT)?;
    let mut cmd = std::process::Command::new(&t.python);
    cmd.arg(&script)
        .args(["--batch", &batch.to_string()])
        .args(["--frames", &frames.to_string()])
        .args(["--runs", &runs.to_string()])
        .args(["--threads", &bench_threads().to_string()]);
    if let Some(dir) = &t.underpressure {
        cmd.arg("--underpressure").arg(dir);
    }
    let o = cmd
        .output()
        .with_context(|| format!("running {}", t.python.display()))?;
    let stdout = String::from_utf8_lossy(&o.stdout);
    anyhow::ensure!(
        o.status.success(),
        "the PyTorch timing ({} bench/pytorch_psi.py) failed ({}):\n{}{}",
        t.python.display(),
        o.status,
        stdout,
        String::from_utf8_lossy(&o.stderr)
    );
    let line = stdout
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("");
    let r: TorchTiming = serde_json::from_str(line)
        .with_context(|| format!("the PyTorch timing printed no result line: {stdout:?}"))?;
    anyhow::ensure!(
        r.inference_ms > 0.0 && r.train_step_ms > 0.0,
        "the PyTorch timing gave {} ms and {} ms",
        r.inference_ms,
        r.train_step_ms
    );
    Ok(r)
}

fn models(
    batch: usize,
    frames: usize,
    runs: usize,
    backend: Option<underfoot_models::Backend>,
    pytorch: Option<&PyTorch>,
) -> Result<()> {
    use underfoot_models::Backend;
    let backends: Vec<Backend> = match backend {
        Some(b) => vec![b],
        None => Backend::ALL.to_vec(),
    };
    println!(
        "Ψ (1,005,184 parameters), batch {batch} x {frames} frames, best of {runs}, threads: {}, gemm kernels: {}",
        std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| "all cores".into()),
        underfoot_models::fused::check::gemm_kernels(),
    );
    // PyTorch first, in this process's invocation, at the same sizes.
    let torch_ms = match pytorch {
        Some(t) => {
            let r = time_pytorch(t, batch, frames, runs)?;
            println!(
                "PyTorch {} ({}, {} parameters, {} threads), measured in this run: inference {:.1} ms, training step {:.1} ms",
                r.torch, r.network, r.parameters, r.threads, r.inference_ms, r.train_step_ms
            );
            Some((r.inference_ms, r.train_step_ms))
        }
        None => {
            println!(
                "PyTorch: not run (give --pytorch PYTHON for ratios measured in the same run)"
            );
            None
        }
    };
    let line = |name: &str, inference_s: f64, step_s: f64| {
        let (infer_ratio, step_ratio) = match torch_ms {
            Some((i, t)) => (
                format!(" ({:.2}x PyTorch's frames/s)", i / (1e3 * inference_s)),
                format!(" ({:.2}x PyTorch's time)", 1e3 * step_s / t),
            ),
            None => (String::new(), String::new()),
        };
        println!(
            "{name:16} inference {:7.1} ms/batch = {:8.0} frames/s{infer_ratio}; training step {:7.1} ms = {:7.0} frames/s{step_ratio}",
            1e3 * inference_s,
            (batch * frames) as f64 / inference_s,
            1e3 * step_s,
            (batch * frames) as f64 / step_s,
        );
    };
    for b in backends {
        let t = underfoot_models::bench::time_psi(b, batch, frames, runs);
        match t.generic {
            Some((inference_s, step_s)) => {
                line(
                    &format!("{} (fused)", b.name()),
                    t.inference_s,
                    t.train_step_s,
                );
                line(&format!("{} (generic)", b.name()), inference_s, step_s);
            }
            None => line(b.name(), t.inference_s, t.train_step_s),
        }
    }
    Ok(())
}

fn models_check(batch: usize, frames: usize) -> Result<()> {
    use underfoot_models::fused::check;
    println!(
        "fused layers (flex) against the generic ones (ndarray), batch {batch} x {frames} frames, gemm kernels: {}",
        check::gemm_kernels()
    );
    let compared = check::compare(batch, frames);
    let mut failed = Vec::new();
    for (name, d) in &compared {
        println!("  {name:28} {d:.2e}");
        // NaN counts as a failure.
        if d.is_nan() || *d >= check::TOLERANCE {
            failed.push(name.as_str());
        }
    }
    if !failed.is_empty() {
        anyhow::bail!(
            "the fused layers differ from the generic ones by more than {:e} in: {}",
            check::TOLERANCE,
            failed.join(", ")
        );
    }
    println!("all {} within {:e}", compared.len(), check::TOLERANCE);
    Ok(())
}
