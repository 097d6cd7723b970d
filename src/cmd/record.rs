//! `underfoot record`: one take from a session config, and what `session`
//! shares with it (the recorder opened from its config, the console, the
//! take's JSON summary).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde_json::json;
use underfoot_acquisition::SessionConfig;
use underfoot_acquisition::operator::{Command, Console, LogConsole, StopMode, run_take};
use underfoot_acquisition::recorder::{Recorder, StopReason, TakeOutcome};
use underfoot_acquisition::view::{TerminalView, ViewMode};

#[derive(Args)]
pub struct RecordArgs {
    /// The session config (TOML).
    #[arg(long)]
    pub config: PathBuf,
    /// The take's name: `<output dir>/<take>.mcap`.
    #[arg(long)]
    pub take: String,
    /// Stop after this long (`60s`, `2m`, `90`); otherwise at Ctrl-C, SIGTERM or `q`.
    // Hyphen values reach the parser, so that `-5s` is told it is negative
    // rather than taken for an option.
    #[arg(long, value_parser = crate::arg_value::duration, allow_hyphen_values = true)]
    pub duration: Option<Duration>,
    /// Print the take's summary as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Log lines instead of the terminal view, even in a terminal.
    #[arg(long)]
    pub plain: bool,
}

pub fn open(config: &Path) -> Result<Recorder> {
    let text = std::fs::read_to_string(config)
        .with_context(|| format!("reading the session config {}", config.display()))?;
    let cfg = SessionConfig::load(config)?;
    Ok(Recorder::open(cfg, text)?)
}

pub fn summary_json(o: &TakeOutcome, reason: StopReason, dir: &Path) -> serde_json::Value {
    json!({
        "take": o.entry.name,
        "file": o.file,
        "session": dir,
        "status": o.entry.status,
        "stop": reason.as_str(),
        "start_utc": o.entry.start_utc,
        "stop_utc": o.entry.stop_utc,
        "bytes": o.bytes,
        "flushes": o.flushes,
        "latency_p50_ms": o.latency.quantile(0.5),
        "latency_p99_ms": o.latency.quantile(0.99),
        "devices": o.entry.devices,
        "jumps": o.entry.jumps,
        "notes": o.entry.notes,
        "error": o.error.as_ref().map(|e| e.to_string()),
    })
}

/// The take's summary on standard output. A closed output (its reader gone)
/// is no error of the take's, which is finished and on disk: the summary is
/// then lost, not the exit status.
fn print_summary(o: &TakeOutcome, reason: StopReason, dir: &Path, as_json: bool) {
    let text = if as_json {
        summary_json(o, reason, dir).to_string()
    } else {
        let mut t = format!(
            "take {} ({}, stopped by {reason}): {} bytes in {} flushes; receive-to-disk p99 {:.1} ms",
            o.entry.name,
            o.entry.status,
            o.bytes,
            o.flushes,
            o.latency.quantile(0.99).unwrap_or(f64::NAN)
        );
        for d in &o.entry.devices {
            t.push_str(&format!(
                "\n  {:<12} {:<7} received {:>8} lost {:>5} malformed {:>4} gaps {}",
                d.name,
                d.kind,
                d.received,
                d.lost,
                d.malformed,
                d.gaps.len()
            ));
        }
        t.push_str(&format!("\n  sync jumps seen: {}", o.entry.jumps.len()));
        t
    };
    let _ = writeln!(std::io::stdout(), "{text}");
}

/// The console `record` and `session` run on: the full-screen view in a
/// terminal (unless `--plain`), else log lines on standard error with
/// `commands` (standard input's, for `session`).
pub fn console(
    plain: bool,
    commands: Option<std::sync::mpsc::Receiver<Command>>,
) -> Result<Box<dyn Console>> {
    if !plain && ViewMode::detect() == ViewMode::Terminal {
        Ok(Box::new(TerminalView::enter()?))
    } else {
        Ok(Box::new(LogConsole::new(std::io::stderr(), commands)))
    }
}

pub fn run(args: RecordArgs) -> Result<()> {
    let rec = open(&args.config)?;
    let dir = rec.dir.clone();
    let rt = crate::listen::runtime()?;
    let mut view = console(args.plain, None)?;
    let run = run_take(
        &rt,
        rec,
        &args.take,
        args.duration,
        StopMode::AtOnce,
        view.as_mut(),
    );
    // The terminal is given back before anything is printed.
    drop(view);
    let (_, run) = run?;
    if let Some(e) = &run.console_error {
        eprintln!("live view: {e}");
    }
    let (outcome, reason) = run
        .result
        .with_context(|| format!("take {} not recorded", args.take))?;
    print_summary(&outcome, reason, &dir, args.json);
    if let Some(e) = outcome.error {
        bail!("take {} stopped early: {e}", outcome.entry.name);
    }
    Ok(())
}
