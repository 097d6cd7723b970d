//! `underfoot bench all`: every benchmark at its defaults, one after another,
//! each in a child process of the program (so that one's threads and memory
//! do not colour the next), and with `--markdown`, their output as
//! BENCHMARKS.md with the commit, the machine and the date: the one place the
//! project's measured figures live.

use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::error::{BenchError, check};

/// Where to write BENCHMARKS.md, at which sizes, with which PyTorch.
#[derive(clap::Args, Clone, Debug)]
pub struct Options {
    #[arg(long, value_name = "FILE")]
    pub markdown: Option<PathBuf>,
    /// Small sizes: a check that every benchmark runs, not figures to report.
    #[arg(long)]
    pub quick: bool,
    /// Passed to `bench models`: PyTorch timed in the same run, for the
    /// ratios (without it, `models` prints none).
    #[arg(long, value_name = "PYTHON")]
    pub pytorch: Option<PathBuf>,
}

/// A benchmark: its subcommand, and the arguments of `--quick` (sizes that
/// only show that it runs).
const BENCHES: [(&str, &[&str]); 9] = [
    (
        "formats",
        &["--mvnx-mb", "2", "--text-mb", "1", "--runs", "1"],
    ),
    ("sim", &["--minutes", "0.5"]),
    ("build", &["--minutes", "0.5"]),
    (
        "sync",
        &["--seeds", "4", "--seconds", "5", "--long-takes", "1"],
    ),
    (
        "live",
        &[
            "--suits",
            "2",
            "--pairs",
            "2",
            "--seconds",
            "1",
            "--datagrams",
            "20000",
        ],
    ),
    (
        "record",
        &["--suits", "2", "--pairs", "2", "--seconds", "2"],
    ),
    (
        "cleanup",
        &["--frames", "100", "--iterations", "5", "--runs", "1"],
    ),
    ("models", &["--batch", "2", "--frames", "16", "--runs", "1"]),
    ("recover", &["--minutes", "0.5", "--devices", "6"]),
];

/// The output of a child `git`, trimmed, when git and a repository are there.
fn git(args: &[&str]) -> Option<String> {
    let o = Command::new("git").args(args).output().ok()?;
    o.status
        .success()
        .then(|| String::from_utf8_lossy(&o.stdout).trim().to_string())
}

/// CPU model, cores and memory, from /proc (Linux) where it can be read.
fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let memory = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| {
            let line = t.lines().find(|l| l.starts_with("MemTotal:"))?;
            let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
            Some(format!(", {:.0} GiB memory", kb / (1024.0 * 1024.0)))
        })
        .unwrap_or_default();
    format!(
        "{cpu}, {cores} cores available{memory}, {} {}",
        std::env::consts::OS,
        std::env::consts::ARCH
    )
}

/// BENCHMARKS.md's header: the commit, the date, the machine, the command
/// and the build.
fn header(quick: bool, pytorch: bool) -> String {
    let commit = git(&["rev-parse", "--short=12", "HEAD"]).unwrap_or_else(|| "unknown".into());
    let dirty =
        git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
    let mut md = String::from(
        "# Benchmarks\n\nWritten by `underfoot bench all --markdown BENCHMARKS.md` (release build); \
         rerun it rather than editing this file. Each section is one benchmark's output, \
         verbatim; docs/benchmarks.md says what each measures.\n\n",
    );
    let _ = writeln!(
        md,
        "- commit: `{commit}`{}",
        if dirty {
            " with uncommitted changes"
        } else {
            ""
        }
    );
    let _ = writeln!(
        md,
        "- date: {}",
        chrono::Utc::now().format("%Y-%m-%d %H:%M UTC")
    );
    let _ = writeln!(md, "- machine: {}", machine());
    let _ = writeln!(
        md,
        "- command: `underfoot bench all{}{}`",
        if quick { " --quick" } else { "" },
        if pytorch { " --pytorch PYTHON" } else { "" }
    );
    let _ = writeln!(
        md,
        "- build: {}",
        if cfg!(debug_assertions) {
            "debug (figures not representative)"
        } else {
            "release"
        }
    );
    if quick {
        md.push_str(
            "- sizes: `--quick` (a check that every benchmark runs; not figures to report)\n",
        );
    }
    md
}

/// Runs `underfoot bench NAME` of every bench with `program` (underfoot),
/// each child's output copied to `out` as it ends, and with `markdown`,
/// writes them there as BENCHMARKS.md; `log` gets which runs and what a
/// failed one said. With `pytorch`, `bench models` also times PyTorch with
/// that interpreter.
pub fn run(
    options: &Options,
    program: &Path,
    out: &mut dyn Write,
    log: &mut dyn Write,
) -> Result<(), BenchError> {
    let quick = options.quick;
    let markdown = options.markdown.as_deref();
    let pytorch = options.pytorch.as_deref();
    let mut md = header(quick, pytorch.is_some());
    let mut failed = Vec::new();
    for (name, small) in BENCHES {
        let mut args: Vec<String> = if quick {
            small.iter().map(|a| a.to_string()).collect()
        } else {
            Vec::new()
        };
        if let (Some(python), "models") = (pytorch, name) {
            args.push("--pytorch".into());
            args.push(python.display().to_string());
        }
        let shown = std::iter::once(format!("underfoot bench {name}"))
            .chain(args.iter().cloned())
            .collect::<Vec<_>>()
            .join(" ");
        writeln!(log, "running {shown}")?;
        let started = std::time::Instant::now();
        let o = Command::new(program)
            .arg("bench")
            .arg(name)
            .args(&args)
            .output()
            .map_err(|e| BenchError::Child {
                command: shown.clone(),
                what: format!("cannot run {}: {e}", program.display()),
            })?;
        let stdout = String::from_utf8_lossy(&o.stdout);
        write!(out, "{stdout}")?;
        let _ = write!(
            md,
            "\n## {name}\n\n`{shown}` ({:.0} s)\n\n```text\n{}",
            started.elapsed().as_secs_f64(),
            stdout
        );
        if !stdout.ends_with('\n') {
            md.push('\n');
        }
        md.push_str("```\n");
        if !o.status.success() {
            let stderr = String::from_utf8_lossy(&o.stderr);
            let _ = write!(md, "\nFailed ({}):\n\n```text\n{stderr}\n```\n", o.status);
            write!(log, "{stderr}")?;
            failed.push(name);
        }
    }
    if let Some(path) = markdown {
        std::fs::write(path, &md).map_err(BenchError::file(path))?;
        writeln!(out, "wrote {}", path.display())?;
    }
    check(failed.is_empty(), || {
        format!("failed: {}", failed.join(", "))
    })
}

#[cfg(test)]
mod tests {
    use clap::{Args, Command, FromArgMatches};

    use super::*;

    /// The options of bench `name` read from `args`, as `underfoot bench
    /// name args...` reads them.
    fn parse<O: Args + FromArgMatches>(
        name: &'static str,
        args: &[&str],
    ) -> Result<O, clap::Error> {
        let matches = O::augment_args(Command::new(name))
            .try_get_matches_from(std::iter::once(name).chain(args.iter().copied()))?;
        O::from_arg_matches(&matches)
    }

    fn quick(name: &str) -> &'static [&'static str] {
        BENCHES.iter().find(|(n, _)| *n == name).unwrap().1
    }

    #[test]
    fn every_quick_command_line_parses_as_its_bench_reads_it() {
        let names: Vec<&str> = BENCHES.iter().map(|(n, _)| *n).collect();
        assert_eq!(
            names,
            [
                "formats", "sim", "build", "sync", "live", "record", "cleanup", "models", "recover"
            ]
        );
        let f: crate::formats::Options = parse("formats", quick("formats")).unwrap();
        assert_eq!((f.mvnx_mb, f.text_mb, f.runs), (2, 1, 1));
        let s: crate::simulation::Options = parse("sim", quick("sim")).unwrap();
        assert_eq!((s.minutes, s.jobs, s.out), (0.5, 0, None));
        let b: crate::build::Options = parse("build", quick("build")).unwrap();
        assert_eq!((b.minutes, b.jobs), (0.5, 0));
        let y: crate::sync::Options = parse("sync", quick("sync")).unwrap();
        assert_eq!((y.seeds, y.seconds, y.long_takes), (4, 5.0, 1));
        assert_eq!(y.sensor_models, underfoot_sim::SensorModels::Random);
        let l: crate::live::Options = parse("live", quick("live")).unwrap();
        assert_eq!(
            (l.suits, l.pairs, l.seconds, l.datagrams, l.json),
            (2, 2, 1.0, 20_000, false)
        );
        let r: crate::record::Options = parse("record", quick("record")).unwrap();
        assert_eq!((r.suits, r.pairs, r.seconds), (2, 2, 2.0));
        let c: crate::cleanup::Options = parse("cleanup", quick("cleanup")).unwrap();
        assert_eq!((c.frames, c.iterations, c.runs), (100, 5, 1));
        assert_eq!(c.checkpoint, None);
        let m: crate::models::Options = parse("models", quick("models")).unwrap();
        assert_eq!((m.batch, m.frames, m.runs, m.check), (2, 16, 1, false));
        assert_eq!((m.backend, m.pytorch), (None, None));
        let v: crate::recover::Options = parse("recover", quick("recover")).unwrap();
        assert_eq!((v.minutes, v.devices), (0.5, 6));
        assert_eq!((v.child_scan, v.child_recover), (None, None));
    }

    #[test]
    fn the_benches_defaults_and_refusals() {
        let y: crate::sync::Options = parse("sync", &[]).unwrap();
        assert_eq!((y.seeds, y.seconds, y.long_takes), (240, 15.0, 12));
        let l: crate::live::Options = parse("live", &[]).unwrap();
        assert_eq!(
            (l.suits, l.pairs, l.seconds, l.datagrams),
            (50, 100, 30.0, 4_000_000)
        );
        let r: crate::recover::Options = parse("recover", &["--child-scan", "t1.mcap"]).unwrap();
        assert_eq!(r.child_scan, Some(PathBuf::from("t1.mcap")));
        assert_eq!((r.minutes, r.devices), (60.0, 60));
        let a: Options = parse("all", &["--quick", "--pytorch", "python3"]).unwrap();
        assert!(a.quick);
        assert_eq!(a.pytorch, Some(PathBuf::from("python3")));
        assert_eq!(a.markdown, None);
        let e = parse::<crate::record::Options>("record", &["--seconds", "-5"]).unwrap_err();
        assert!(
            e.to_string()
                .contains("`-5`: a number of seconds cannot be negative"),
            "{e}"
        );
        let e = parse::<crate::models::Options>("models", &["--underpressure", "up"]).unwrap_err();
        assert_eq!(e.kind(), clap::error::ErrorKind::MissingRequiredArgument);
    }
}
