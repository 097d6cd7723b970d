//! `underfoot record`, `session` and `recover`: the capture day.

use std::io::{BufRead, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use serde_json::json;
use tokio::sync::watch;
use underfoot_acquisition::SessionConfig;
use underfoot_acquisition::export::ExportOptions;
use underfoot_acquisition::recorder::{Recorder, StopReason, TakeOutcome};
use underfoot_acquisition::recover::recover_session;
use underfoot_acquisition::status::{LiveStatus, TakeState};
use underfoot_acquisition::view::{Key, LogView, TerminalView, ViewMode};

#[derive(Args)]
pub struct RecordArgs {
    /// The session config (TOML).
    #[arg(long)]
    pub config: PathBuf,
    /// The take's name: `<output dir>/<take>.mcap`.
    #[arg(long)]
    pub take: String,
    /// Stop after this long (`60s`, `2m`, `90`); otherwise at Ctrl-C, SIGTERM or `q`.
    #[arg(long, value_parser = parse_duration)]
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
        "stop": format!("{reason:?}").to_lowercase(),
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

fn print_summary(o: &TakeOutcome, reason: StopReason, dir: &Path, as_json: bool) {
    if as_json {
        println!("{}", summary_json(o, reason, dir));
        return;
    }
    println!(
        "take {} ({:?}, stopped: {reason:?}): {} bytes in {} flushes; receive-to-disk p99 {:.1} ms",
        o.entry.name,
        o.entry.status,
        o.bytes,
        o.flushes,
        o.latency.quantile(0.99).unwrap_or(f64::NAN)
    );
    for d in &o.entry.devices {
        println!(
            "  {:<12} {:<7} received {:>8} lost {:>5} malformed {:>4} gaps {}",
            d.name,
            d.kind,
            d.received,
            d.lost,
            d.malformed,
            d.gaps.len()
        );
    }
    println!("  sync jumps seen: {}", o.entry.jumps.len());
}

/// Draws status snapshots until the take finishes; in a terminal, `q`, Esc
/// or Ctrl-C ask to stop.
fn show(
    mut status: watch::Receiver<LiveStatus>,
    stop: watch::Sender<bool>,
    plain: bool,
) -> Result<()> {
    let terminal = !plain && ViewMode::detect() == ViewMode::Terminal;
    if terminal {
        let mut view = TerminalView::enter()?;
        loop {
            let s = status.borrow_and_update().clone();
            view.draw(&s)?;
            if s.state == TakeState::Finished {
                return Ok(());
            }
            if let Some(k) = view.poll_key(Duration::from_millis(100))?
                && matches!(k, Key::Char('q') | Key::Esc | Key::CtrlC)
            {
                let _ = stop.send(true);
            }
        }
    }
    let mut log = LogView::new(Duration::from_secs(1));
    let mut err = std::io::stderr();
    loop {
        let s = status.borrow_and_update().clone();
        log.update(&s, &mut err)?;
        if s.state == TakeState::Finished {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

pub fn record(args: RecordArgs) -> Result<()> {
    let mut rec = open(&args.config)?;
    let dir = rec.dir.clone();
    let rt = crate::listen::runtime()?;
    let (stop_tx, stop_rx) = watch::channel(false);
    let (status_tx, status_rx) = watch::channel(LiveStatus::idle(&rec.session_name()));
    let plain = args.plain;
    let viewer = std::thread::spawn(move || show(status_rx, stop_tx, plain));
    let result = rt.block_on(rec.record_take(&args.take, args.duration, stop_rx, status_tx));
    let shown = viewer.join();
    let (outcome, reason) = result?;
    if let Ok(Err(e)) = shown {
        eprintln!("live view: {e:#}");
    }
    print_summary(&outcome, reason, &dir, args.json);
    if let Some(e) = outcome.error {
        bail!("take {} stopped early: {e}", outcome.entry.name);
    }
    Ok(())
}

/// What the operator asks for in session mode.
enum Command {
    Start(String),
    Stop,
    Quit,
}

/// The start jump, the end jump: what the operator is asked to do.
fn prompt_for(status: &LiveStatus, stopping: bool) -> Option<String> {
    match (status.jumps_confirmed.len(), stopping) {
        (0, false) => Some("do the START sync jump (both feet), then carry on".into()),
        (_, false) => None,
        (_, true) => Some("do the END sync jump (both feet); Enter again stops without it".into()),
    }
}

pub fn session(args: SessionArgs) -> Result<()> {
    let mut rec = open(&args.config)?;
    let plain =
        args.plain || ViewMode::detect() == ViewMode::Log || !std::io::stdin().is_terminal();
    let rt = crate::listen::runtime()?;
    let wait_jump = Duration::try_from_secs_f64(rec.config.operator.jump_wait_s.max(0.0))
        .unwrap_or(Duration::from_secs(15));
    let prompt_jumps = rec.config.operator.prompt_jumps;
    // Commands come from the keyboard (terminal) or from standard input lines.
    let (cmd_tx, cmd_rx) = std::sync::mpsc::channel::<Command>();
    let mut view = if plain {
        std::thread::spawn(move || {
            for line in std::io::stdin().lock().lines() {
                let Ok(line) = line else { break };
                let mut words = line.split_whitespace();
                let c = match (words.next(), words.next()) {
                    (Some("start"), Some(name)) => Command::Start(name.to_string()),
                    (Some("stop"), _) => Command::Stop,
                    (Some("quit"), _) => Command::Quit,
                    (None, _) => continue,
                    _ => {
                        eprintln!("commands: start NAME | stop | quit");
                        continue;
                    }
                };
                if cmd_tx.send(c).is_err() {
                    break;
                }
            }
            let _ = cmd_tx.send(Command::Quit);
        });
        None
    } else {
        drop(cmd_tx);
        Some(TerminalView::enter()?)
    };
    let mut log = LogView::new(Duration::from_secs(1));
    let mut typed = String::new();
    let mut idle = LiveStatus::idle(&rec.session_name());
    loop {
        // Between takes: a name, then Enter.
        let name = if let Some(v) = view.as_mut() {
            idle.prompt = Some(format!(
                "take name: {typed}_   (Enter starts, q quits when empty)"
            ));
            v.draw(&idle)?;
            match v.poll_key(Duration::from_millis(100))? {
                Some(Key::Char('q')) if typed.is_empty() => break,
                Some(Key::CtrlC) | Some(Key::Esc) => break,
                Some(Key::Char(c)) => {
                    typed.push(c);
                    continue;
                }
                Some(Key::Backspace) => {
                    typed.pop();
                    continue;
                }
                Some(Key::Enter) if !typed.is_empty() => std::mem::take(&mut typed),
                _ => continue,
            }
        } else {
            match cmd_rx.recv() {
                Ok(Command::Start(n)) => n,
                Ok(Command::Stop) => {
                    eprintln!("no take is recording");
                    continue;
                }
                Ok(Command::Quit) | Err(_) => break,
            }
        };
        let (stop_tx, stop_rx) = watch::channel(false);
        let (status_tx, mut status_rx) = watch::channel(LiveStatus::idle(&rec.session_name()));
        let (done_tx, done_rx) = std::sync::mpsc::channel();
        let dir = rec.dir.clone();
        // The take runs on the runtime while this thread draws and listens.
        let handle = rt.spawn(async move {
            let r = rec.record_take(&name, None, stop_rx, status_tx).await;
            let _ = done_tx.send(());
            (rec, r)
        });
        let mut stop_asked: Option<Instant> = None;
        let mut jumps_at_stop = 0;
        loop {
            let mut s = status_rx.borrow_and_update().clone();
            if s.state == TakeState::Finished || done_rx.try_recv().is_ok() {
                break;
            }
            let stopping = stop_asked.is_some();
            s.prompt = if prompt_jumps {
                prompt_for(&s, stopping)
            } else {
                None
            };
            if let Some(at) = stop_asked
                && (!prompt_jumps
                    || s.jumps_confirmed.len() > jumps_at_stop
                    || at.elapsed() > wait_jump)
            {
                if prompt_jumps && s.jumps_confirmed.len() <= jumps_at_stop {
                    s.warnings
                        .push("no END jump confirmed: stopping anyway".into());
                }
                let _ = stop_tx.send(true);
            }
            let mut request_stop = false;
            if let Some(v) = view.as_mut() {
                v.draw(&s)?;
                if let Some(k) = v.poll_key(Duration::from_millis(100))? {
                    request_stop = matches!(k, Key::Enter | Key::Char(' ') | Key::CtrlC);
                }
            } else {
                log.update(&s, &mut std::io::stderr())?;
                match cmd_rx.recv_timeout(Duration::from_millis(100)) {
                    Ok(Command::Stop) | Ok(Command::Quit) => request_stop = true,
                    Ok(Command::Start(_)) => eprintln!("a take is recording: stop it first"),
                    Err(_) => {}
                }
            }
            if request_stop {
                if stop_asked.is_some() {
                    let _ = stop_tx.send(true);
                } else {
                    stop_asked = Some(Instant::now());
                    jumps_at_stop = s.jumps_confirmed.len();
                }
            }
        }
        let (back, result) = rt.block_on(handle)?;
        rec = back;
        match result {
            Ok((outcome, reason)) => {
                let line = serde_json::to_string(&summary_json(&outcome, reason, &dir))?;
                if view.is_some() {
                    idle.warnings.push(format!(
                        "take {} {:?}: {} bytes",
                        outcome.entry.name, outcome.entry.status, outcome.bytes
                    ));
                } else {
                    println!("{line}");
                    std::io::stdout().flush()?;
                }
                if reason == StopReason::Signal {
                    break;
                }
            }
            Err(e) => {
                if view.is_some() {
                    idle.warnings.push(format!("{e}"));
                } else {
                    eprintln!("error: {e}");
                }
            }
        }
    }
    drop(view);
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
    if done.is_empty() {
        println!("{}: no interrupted take", args.session.display());
    }
    for t in &done {
        let s = &t.recovery.scan;
        println!(
            "{}: kept {} messages in {} chunks ({} of {} bytes readable); the original is {}",
            t.take,
            s.messages,
            s.chunks,
            s.readable_bytes,
            s.file_bytes,
            t.recovery.original.display()
        );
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
    }
}
