//! `bench models`: Ψ's inference and training step on each CPU backend,
//! with the ratios to PyTorch timed in the same run where an interpreter is
//! given; and `--check`, the fused layers held to the generic ones.

use std::io::Write;
use std::path::PathBuf;

use crate::error::{BenchError, check};

/// The PyTorch side of `bench models`: our PyTorch version of Ψ, run by
/// `python` in this same invocation.
pub const PYTORCH_SCRIPT: &str = include_str!("../pytorch_psi.py");

/// What to time (or, with `check`, to compare) and against which PyTorch.
#[derive(clap::Args, Clone, Debug)]
pub struct Options {
    #[arg(long, default_value_t = 64)]
    pub batch: usize,
    #[arg(long, default_value_t = 240)]
    pub frames: usize,
    /// Timed repetitions; the best is reported.
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
    /// One backend only.
    #[arg(long, value_enum)]
    pub backend: Option<underfoot_models::Backend>,
    /// A Python interpreter with PyTorch: times Ψ in PyTorch in this same
    /// run (`bench/pytorch_psi.py`, at the same batch, frames, runs and
    /// threads) and prints the ratios to it. Without it, no ratio is printed.
    #[arg(long, value_name = "PYTHON")]
    pub pytorch: Option<PathBuf>,
    /// With --pytorch: time `DeepNetwork` from this checkout of the
    /// published UnderPressure code instead of our PyTorch version of it.
    #[arg(long, value_name = "DIR", requires = "pytorch")]
    pub underpressure: Option<PathBuf>,
    /// Instead of timing: hold the fused layers to the generic ones on
    /// ndarray at this batch and length (outputs and every gradient,
    /// within 1e-5 relative), print which gemm kernels this CPU runs,
    /// and fail if any differs.
    #[arg(long)]
    pub check: bool,
}

/// How to time PyTorch: the interpreter, and optionally the user's checkout of
/// the published code.
pub struct PyTorch {
    pub python: PathBuf,
    pub underpressure: Option<PathBuf>,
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
fn time_pytorch(
    t: &PyTorch,
    batch: usize,
    frames: usize,
    runs: usize,
) -> Result<TorchTiming, BenchError> {
    let dir = tempfile::tempdir()?;
    let script = dir.path().join("pytorch_psi.py");
    std::fs::write(&script, PYTORCH_SCRIPT).map_err(BenchError::file(&script))?;
    let mut cmd = std::process::Command::new(&t.python);
    cmd.arg(&script)
        .args(["--batch", &batch.to_string()])
        .args(["--frames", &frames.to_string()])
        .args(["--runs", &runs.to_string()])
        .args(["--threads", &bench_threads().to_string()]);
    if let Some(dir) = &t.underpressure {
        cmd.arg("--underpressure").arg(dir);
    }
    let command = format!("{} bench/pytorch_psi.py", t.python.display());
    let o = cmd.output().map_err(|e| BenchError::Child {
        command: command.clone(),
        what: format!("cannot run it: {e}"),
    })?;
    let stdout = String::from_utf8_lossy(&o.stdout);
    if !o.status.success() {
        return Err(BenchError::Child {
            what: format!(
                "the PyTorch timing failed ({}):\n{}{}",
                o.status,
                stdout,
                String::from_utf8_lossy(&o.stderr)
            ),
            command,
        });
    }
    let line = stdout
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("");
    let r: TorchTiming = serde_json::from_str(line).map_err(|e| BenchError::Child {
        command: command.clone(),
        what: format!("printed no result line ({e}): {stdout:?}"),
    })?;
    check(r.inference_ms > 0.0 && r.train_step_ms > 0.0, || {
        format!(
            "the PyTorch timing gave {} ms and {} ms",
            r.inference_ms, r.train_step_ms
        )
    })?;
    Ok(r)
}

/// With `check`, [`check_fused`] at `batch` x `frames`; otherwise [`time`],
/// with PyTorch where `pytorch` names an interpreter.
pub fn run(options: &Options, out: &mut dyn Write) -> Result<(), BenchError> {
    if options.check {
        return check_fused(options.batch, options.frames, out);
    }
    let pytorch = options.pytorch.clone().map(|python| PyTorch {
        python,
        underpressure: options.underpressure.clone(),
    });
    time(
        options.batch,
        options.frames,
        options.runs,
        options.backend,
        pytorch.as_ref(),
        out,
    )
}

/// Times Ψ's inference and training step at `batch` x `frames` on each CPU
/// backend (or `backend` only), best of `runs`, and PyTorch first where
/// `pytorch` is given, for the ratios.
pub fn time(
    batch: usize,
    frames: usize,
    runs: usize,
    backend: Option<underfoot_models::Backend>,
    pytorch: Option<&PyTorch>,
    out: &mut dyn Write,
) -> Result<(), BenchError> {
    use underfoot_models::Backend;
    let backends: Vec<Backend> = match backend {
        Some(b) => vec![b],
        None => Backend::ALL.to_vec(),
    };
    writeln!(
        out,
        "Ψ (1,005,184 parameters), batch {batch} x {frames} frames, best of {runs}, threads: {}, gemm kernels: {}",
        std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| "all cores".into()),
        underfoot_models::fused::check::gemm_kernels(),
    )?;
    // PyTorch first, in this process's invocation, at the same sizes.
    let torch_ms = match pytorch {
        Some(t) => {
            let r = time_pytorch(t, batch, frames, runs)?;
            writeln!(
                out,
                "PyTorch {} ({}, {} parameters, {} threads), measured in this run: inference {:.1} ms, training step {:.1} ms",
                r.torch, r.network, r.parameters, r.threads, r.inference_ms, r.train_step_ms
            )?;
            Some((r.inference_ms, r.train_step_ms))
        }
        None => {
            writeln!(
                out,
                "PyTorch: not run (give --pytorch PYTHON for ratios measured in the same run)"
            )?;
            None
        }
    };
    let mut line = |name: &str, inference_s: f64, step_s: f64| -> std::io::Result<()> {
        let (infer_ratio, step_ratio) = match torch_ms {
            Some((i, t)) => (
                format!(" ({:.2}x PyTorch's frames/s)", i / (1e3 * inference_s)),
                format!(" ({:.2}x PyTorch's time)", 1e3 * step_s / t),
            ),
            None => (String::new(), String::new()),
        };
        writeln!(
            out,
            "{name:16} inference {:7.1} ms/batch = {:8.0} frames/s{infer_ratio}; training step {:7.1} ms = {:7.0} frames/s{step_ratio}",
            1e3 * inference_s,
            (batch * frames) as f64 / inference_s,
            1e3 * step_s,
            (batch * frames) as f64 / step_s,
        )
    };
    for b in backends {
        let t = underfoot_models::bench::time_psi(b, batch, frames, runs);
        match t.generic {
            Some((inference_s, step_s)) => {
                line(
                    &format!("{} (fused)", b.name()),
                    t.inference_s,
                    t.train_step_s,
                )?;
                line(&format!("{} (generic)", b.name()), inference_s, step_s)?;
            }
            None => line(b.name(), t.inference_s, t.train_step_s)?,
        }
    }
    Ok(())
}

/// Holds the fused layers to the generic ones at `batch` x `frames`: fails
/// when any output or gradient differs by more than the tolerance.
pub fn check_fused(batch: usize, frames: usize, out: &mut dyn Write) -> Result<(), BenchError> {
    use underfoot_models::fused::check as fused;
    writeln!(
        out,
        "fused layers (flex) against the generic ones (ndarray), batch {batch} x {frames} frames, gemm kernels: {}",
        fused::gemm_kernels()
    )?;
    let compared = fused::compare(batch, frames);
    let mut failed = Vec::new();
    for (name, d) in &compared {
        writeln!(out, "  {name:28} {d:.2e}")?;
        // NaN counts as a failure.
        if d.is_nan() || *d >= fused::TOLERANCE {
            failed.push(name.as_str());
        }
    }
    if !failed.is_empty() {
        return Err(BenchError::Check(format!(
            "the fused layers differ from the generic ones by more than {:e} in: {}",
            fused::TOLERANCE,
            failed.join(", ")
        )));
    }
    writeln!(out, "all {} within {:e}", compared.len(), fused::TOLERANCE)?;
    Ok(())
}
