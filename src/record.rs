//! `underfoot record`, `session` and `recover`: the capture day.

use std::io::{BufRead, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde_json::json;
use underfoot_acquisition::SessionConfig;
use underfoot_acquisition::export::ExportOptions;
use underfoot_acquisition::operator::{
    Command, Console, LogConsole, StopMode, TakeRun, run_session, run_take,
};
use underfoot_acquisition::recorder::{Recorder, StopReason, TakeOutcome};
use underfoot_acquisition::recover::recover_session;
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
    #[arg(long, value_parser = parse_duration, allow_hyphen_values = true)]
    pub duration: Option<Duration>,
    /// Print the take's summary as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Log lines instead of the terminal view, even in a terminal.
    #[arg(long)]
    pub plain: bool,
}

#[derive(Args)]
pub struct SessionArgs {
    /// The session config (TOML).
    #[arg(long)]
    pub config: PathBuf,
    /// Log lines and commands on standard input (`start NAME`, `stop`,
    /// `quit`) instead of the terminal view; the default off a terminal.
    #[arg(long)]
    pub plain: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Layout {
    /// `subjects.csv` and `<subject>/{xsens.mvnx,moticon.txt}/<take>`, as `build` reads.
    Underpressure,
}

#[derive(Args)]
pub struct ExportTakeArgs {
    /// The session folder (with session.json).
    pub session: PathBuf,
    /// The take's name.
    pub take: String,
    #[arg(long, value_enum, default_value = "underpressure")]
    pub layout: Layout,
    /// The raw folder to write into (subjects.csv is merged).
    #[arg(long)]
    pub out: PathBuf,
    /// The suit device (by name) when the session has several.
    #[arg(long)]
    pub suit: Option<String>,
    /// The insole devices: one OpenGo device, or two BLE devices (left and right).
    #[arg(long, value_delimiter = ',')]
    pub insoles: Vec<String>,
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct RecoverArgs {
    /// The session folder (with session.json).
    pub session: PathBuf,
    /// Only this take (by default every take still marked `recording`).
    #[arg(long)]
    pub take: Option<String>,
    #[arg(long)]
    pub json: bool,
}

/// `60s`, `2m`, `1.5m`, `500ms`, `1h` or plain seconds.
pub fn parse_duration(s: &str) -> Result<Duration, String> {
    let s = s.trim();
    let (num, unit) = match s.find(|c: char| c.is_ascii_alphabetic()) {
        Some(i) => s.split_at(i),
        None => (s, "s"),
    };
    let v: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: expected a duration such as 60s, 2m or 90"))?;
    if v < 0.0 {
        return Err(format!("`{s}`: a duration cannot be negative"));
    }
    let scale = match unit {
        "ms" => 1e-3,
        "s" => 1.0,
        "m" | "min" => 60.0,
        "h" => 3600.0,
        other => return Err(format!("`{s}`: unknown unit `{other}` (ms, s, m, h)")),
    };
    Duration::try_from_secs_f64(v * scale).map_err(|e| format!("`{s}`: {e}"))
}

fn open(config: &Path) -> Result<Recorder> {
    let text = std::fs::read_to_string(config)
        .with_context(|| format!("reading the session config {}", config.display()))?;
    let cfg = SessionConfig::load(config)?;
    Ok(Recorder::open(cfg, text)?)
}

fn summary_json(o: &TakeOutcome, reason: StopReason, dir: &Path) -> serde_json::Value {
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
fn console(
    plain: bool,
    commands: Option<std::sync::mpsc::Receiver<Command>>,
) -> Result<Box<dyn Console>> {
    if !plain && ViewMode::detect() == ViewMode::Terminal {
        Ok(Box::new(TerminalView::enter()?))
    } else {
        Ok(Box::new(LogConsole::new(std::io::stderr(), commands)))
    }
}

pub fn record(args: RecordArgs) -> Result<()> {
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

/// Standard input's lines as commands, on their own thread.
fn stdin_commands() -> std::sync::mpsc::Receiver<Command> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::stdin().lock().lines() {
            let Ok(line) = line else { break };
            match Command::parse(&line) {
                Ok(Some(c)) => {
                    if tx.send(c).is_err() {
                        return;
                    }
                }
                Ok(None) => {}
                Err(usage) => eprintln!("{usage}"),
            }
        }
        // Dropping the sender tells the session that input has ended.
    });
    rx
}

pub fn session(args: SessionArgs) -> Result<()> {
    let rec = open(&args.config)?;
    let plain =
        args.plain || ViewMode::detect() == ViewMode::Log || !std::io::stdin().is_terminal();
    let rt = crate::listen::runtime()?;
    // The config check holds jump_wait_s to 0-3600 s.
    let wait = Duration::from_secs_f64(rec.config.operator.jump_wait_s);
    let mode = StopMode::AfterEndJump {
        wait,
        prompt: rec.config.operator.prompt_jumps,
    };
    let dir = rec.dir.clone();
    let mut view = console(plain, plain.then(stdin_commands))?;
    let mut print = |run: &TakeRun| -> std::io::Result<()> {
        // The log form's standard output carries one JSON summary per take.
        if plain && let Ok((outcome, reason)) = &run.result {
            let line = summary_json(outcome, *reason, &dir).to_string();
            let mut out = std::io::stdout().lock();
            writeln!(out, "{line}")?;
            out.flush()?;
        }
        Ok(())
    };
    let ended = run_session(&rt, rec, mode, view.as_mut(), &mut print);
    drop(view);
    ended?;
    Ok(())
}

pub fn export_take(args: ExportTakeArgs) -> Result<()> {
    let Layout::Underpressure = args.layout;
    let opts = ExportOptions {
        suit: args.suit,
        insoles: args.insoles,
        ..ExportOptions::default()
    };
    let s =
        underfoot_acquisition::export::export_take(&args.session, &args.take, &args.out, &opts)?;
    if args.json {
        println!("{}", serde_json::to_string(&s)?);
        return Ok(());
    }
    println!(
        "{} ({}): {} suit frames at {:.0} Hz ({} missing), {} insole rows ({} and {} missing)",
        s.take,
        s.subject,
        s.suit_frames,
        s.suit_rate_hz,
        s.suit_frames_missing,
        s.insole_rows,
        s.insole_rows_missing[0],
        s.insole_rows_missing[1]
    );
    for p in [&s.mvnx, &s.opengo, &s.subjects_csv] {
        println!("  {}", p.display());
    }
    for n in &s.notes {
        println!("  note: {n}");
    }
    Ok(())
}

pub fn recover(args: RecoverArgs) -> Result<()> {
    let done = recover_session(&args.session, args.take.as_deref())?;
    if args.json {
        println!("{}", serde_json::to_string(&done)?);
        return Ok(());
    }
    if done.recovered.is_empty() && done.skipped.is_empty() {
        println!("{}: no interrupted take", args.session.display());
    }
    for s in &done.skipped {
        println!("take {}: {}", s.take, s.message);
    }
    for t in &done.recovered {
        let s = &t.recovery.scan;
        let original = match &t.recovery.original {
            Some(o) => format!("; the original is {}", o.display()),
            None => String::new(),
        };
        println!(
            "take {}: kept {} messages in {} chunks ({} of {} bytes readable){original}",
            t.take, s.messages, s.chunks, s.readable_bytes, s.file_bytes,
        );
        for r in &t.resolved {
            println!("  {r}");
        }
        for (topic, n) in &t.recovery.per_topic {
            println!("  {topic}: {n}");
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_in_the_units_an_operator_types() {
        assert_eq!(parse_duration("60s").unwrap(), Duration::from_secs(60));
        assert_eq!(parse_duration("2m").unwrap(), Duration::from_secs(120));
        assert_eq!(parse_duration("90").unwrap(), Duration::from_secs(90));
        assert_eq!(parse_duration("500ms").unwrap(), Duration::from_millis(500));
        assert!(parse_duration("abc").is_err());
        assert!(parse_duration("3 parsecs").is_err());
        assert_eq!(
            parse_duration("-5s").unwrap_err(),
            "`-5s`: a duration cannot be negative"
        );
    }
}
