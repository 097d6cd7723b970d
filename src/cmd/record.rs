//! `underfoot record`: one take from a session config, and what `session`
//! shares with it (the recorder opened from its config, the console).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Args;
use underfoot_acquisition::SessionConfig;
use underfoot_acquisition::operator::{Command, Console, LogConsole, StopMode, run_take};
use underfoot_acquisition::recorder::{Recorder, StopReason, TakeOutcome};
use underfoot_acquisition::take_summary::TakeSummary;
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

/// The take's summary on standard output. A closed output (its reader gone)
/// is no error of the take's, which is finished and on disk: the summary is
/// then lost, not the exit status.
fn print_summary(outcome: &TakeOutcome, reason: StopReason, session: &Path, as_json: bool) {
    let summary = TakeSummary {
        outcome,
        reason,
        session,
    };
    let text = if as_json {
        summary.json().to_string()
    } else {
        summary.to_string()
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
