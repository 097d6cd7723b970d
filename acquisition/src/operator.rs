//! The operator's side of a capture day: a take's live view and stop
//! requests, and a session's takes one after another. A terminal, a log with
//! commands on standard input, or a test's script drives the same loop
//! through [`Console`], so that every path is tested without a terminal.
//!
//! The take runs on a tokio runtime while the calling thread shows its status
//! and reads the operator: a take that fails before it starts ends the loop
//! at once, so a port in use or an existing name never leaves the operator
//! watching an idle take.

use std::collections::VecDeque;
use std::io::{self, Write};
use std::time::{Duration, Instant};

use ratatui::Terminal;
use ratatui::backend::Backend;
use tokio::runtime::Runtime;
use tokio::sync::watch;

use crate::error::AcqError;
use crate::recorder::{Recorder, StopReason, TakeOutcome};
use crate::status::{LiveStatus, TakeState};
use crate::view::{Key, LogView, TerminalView, draw};

/// How long one wait for the operator lasts: the status is redrawn at least
/// this often.
const TICK: Duration = Duration::from_millis(100);
/// Lines kept on the idle screen (take results, why a take did not start).
const TOLD_KEPT: usize = 8;

/// A line the operator typed on standard input (the log form).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Command {
    Start(String),
    Stop,
    Quit,
}

impl Command {
    /// `start NAME`, `stop` or `quit`; `Ok(None)` for a blank line, and the
    /// usage for anything else.
    pub fn parse(line: &str) -> Result<Option<Command>, &'static str> {
        let mut words = line.split_whitespace();
        match (words.next(), words.next()) {
            (None, _) => Ok(None),
            (Some("start"), Some(name)) => Ok(Some(Command::Start(name.to_string()))),
            (Some("stop"), None) => Ok(Some(Command::Stop)),
            (Some("quit"), None) => Ok(Some(Command::Quit)),
            _ => Err("commands: start NAME | stop | quit"),
        }
    }
}

/// What the operator did: a key in the terminal view, a command line in the
/// log form.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Input {
    Key(Key),
    Command(Command),
}

/// Where the operator sees the recorder and answers it.
pub trait Console {
    /// Shows a take's status, or the session's between takes.
    fn show(&mut self, status: &LiveStatus) -> io::Result<()>;
    /// Tells the operator one line outside a take's status: a take's result,
    /// or why it did not start.
    fn tell(&mut self, line: &str) -> io::Result<()>;
    /// Waits up to `timeout` for the operator.
    fn next_input(&mut self, timeout: Duration) -> io::Result<Option<Input>>;
}

/// A full screen: ratatui over any backend (crossterm in a terminal, a test
/// backend in tests), keys from `keys`.
pub struct ScreenConsole<B: Backend, K: FnMut(Duration) -> io::Result<Option<Key>>> {
    terminal: Terminal<B>,
    keys: K,
    told: VecDeque<String>,
}

impl<B: Backend, K: FnMut(Duration) -> io::Result<Option<Key>>> ScreenConsole<B, K> {
    pub fn new(terminal: Terminal<B>, keys: K) -> Self {
        ScreenConsole {
            terminal,
            keys,
            told: VecDeque::new(),
        }
    }

    pub fn terminal(&self) -> &Terminal<B> {
        &self.terminal
    }
}

/// The status as a screen shows it: between takes, with what the operator
/// was told.
fn with_told(status: &LiveStatus, told: &VecDeque<String>) -> LiveStatus {
    let mut shown = status.clone();
    if status.state == TakeState::Idle {
        shown.warnings.extend(told.iter().cloned());
    }
    shown
}

fn keep_told(told: &mut VecDeque<String>, line: &str) {
    if told.len() == TOLD_KEPT {
        told.pop_front();
    }
    told.push_back(line.to_string());
}

impl<B: Backend, K: FnMut(Duration) -> io::Result<Option<Key>>> Console for ScreenConsole<B, K> {
    fn show(&mut self, status: &LiveStatus) -> io::Result<()> {
        let shown = with_told(status, &self.told);
        self.terminal.draw(|f| draw(f, &shown)).map(|_| ())
    }

    fn tell(&mut self, line: &str) -> io::Result<()> {
        keep_told(&mut self.told, line);
        Ok(())
    }

    fn next_input(&mut self, timeout: Duration) -> io::Result<Option<Input>> {
        Ok((self.keys)(timeout)?.map(Input::Key))
    }
}

impl Console for TerminalView {
    fn show(&mut self, status: &LiveStatus) -> io::Result<()> {
        let shown = with_told(status, &self.told);
        self.draw(&shown)
    }

    fn tell(&mut self, line: &str) -> io::Result<()> {
        keep_told(&mut self.told, line);
        Ok(())
    }

    fn next_input(&mut self, timeout: Duration) -> io::Result<Option<Input>> {
        Ok(self.poll_key(timeout)?.map(Input::Key))
    }
}

/// The log form: status lines and what the operator is told on `out`
/// (standard error), commands from `commands` (standard input's lines, or
/// none for `record`).
pub struct LogConsole<W: Write> {
    log: LogView,
    out: W,
    commands: Option<std::sync::mpsc::Receiver<Command>>,
}

impl<W: Write> LogConsole<W> {
    pub fn new(out: W, commands: Option<std::sync::mpsc::Receiver<Command>>) -> Self {
        LogConsole {
            log: LogView::new(Duration::from_secs(1)),
            out,
            commands,
        }
    }

    pub fn out(&self) -> &W {
        &self.out
    }
}

impl<W: Write> Console for LogConsole<W> {
    fn show(&mut self, status: &LiveStatus) -> io::Result<()> {
        // Between takes the log form waits for a command; an idle line a
        // second would only bury the results.
        if status.state == TakeState::Idle && status.take.is_empty() {
            return Ok(());
        }
        self.log.update(status, &mut self.out)
    }

    fn tell(&mut self, line: &str) -> io::Result<()> {
        writeln!(self.out, "{line}")?;
        self.out.flush()
    }

    fn next_input(&mut self, timeout: Duration) -> io::Result<Option<Input>> {
        let Some(rx) = &self.commands else {
            std::thread::sleep(timeout);
            return Ok(None);
        };
        match rx.recv_timeout(timeout) {
            Ok(c) => Ok(Some(Input::Command(c))),
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => Ok(None),
            // Standard input closed: the session is over once its take is.
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                self.commands = None;
                Ok(Some(Input::Command(Command::Quit)))
            }
        }
    }
}

/// How a take is stopped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StopMode {
    /// `q`, Esc or Ctrl-C (or `stop`) stops the take at once (`record`).
    AtOnce,
    /// A stop request (Enter, space, Ctrl-C or `stop`) asks for the END sync
    /// jump and stops once one is confirmed, after `wait`, or at a second
    /// request (`session`). With `prompt` the operator is told which jump to
    /// do.
    AfterEndJump { wait: Duration, prompt: bool },
}

/// A take's result as the operator loop saw it.
#[derive(Debug)]
pub struct TakeRun {
    /// The take's name as asked for.
    pub name: String,
    pub result: Result<(TakeOutcome, StopReason), AcqError>,
    /// The operator asked to end the session during the take.
    pub quit: bool,
    /// The console failed during the take (the take was stopped cleanly).
    pub console_error: Option<io::Error>,
}

impl TakeRun {
    /// One line for the operator: the take's result, or why it failed.
    pub fn line(&self) -> String {
        match &self.result {
            Ok((o, reason)) => {
                let mut line = format!(
                    "take {} {} (stopped by {reason}): {} bytes",
                    o.entry.name, o.entry.status, o.bytes
                );
                if let Some(e) = &o.error {
                    line.push_str(&format!("; stopped early: {e}"));
                }
                line
            }
            Err(e) => format!("take {} not recorded: {e}", self.name),
        }
    }
}

/// What the session prompts for while a take records.
fn jump_prompt(status: &LiveStatus, stopping: bool) -> Option<String> {
    match (status.jumps_confirmed.len(), stopping) {
        (0, false) => Some("do the START sync jump (both feet), then carry on".into()),
        (_, false) => None,
        (_, true) => Some("do the END sync jump (both feet); Enter again stops without it".into()),
    }
}

/// What an input means during a take.
enum TakeInput {
    Stop,
    Quit,
    Ignored,
}

fn during_take(input: Input, mode: StopMode) -> TakeInput {
    match (input, mode) {
        (Input::Command(Command::Stop), _) => TakeInput::Stop,
        (Input::Command(Command::Quit), _) => TakeInput::Quit,
        (Input::Key(Key::Char('q') | Key::Esc | Key::CtrlC), StopMode::AtOnce) => TakeInput::Stop,
        (Input::Key(Key::Enter | Key::Char(' ') | Key::CtrlC), StopMode::AfterEndJump { .. }) => {
            TakeInput::Stop
        }
        _ => TakeInput::Ignored,
    }
}

/// Records one take on `rt` while `console` shows it and reads the operator;
/// returns the recorder (for the next take) and what happened. Only a panic
/// of the take's task is an error here: everything else is in the result.
pub fn run_take(
    rt: &Runtime,
    rec: Recorder,
    name: &str,
    duration: Option<Duration>,
    mode: StopMode,
    console: &mut dyn Console,
) -> Result<(Recorder, TakeRun), AcqError> {
    let (stop_tx, stop_rx) = watch::channel(false);
    let (status_tx, mut status_rx) = watch::channel(LiveStatus {
        take: name.to_string(),
        state: TakeState::Starting,
        ..LiveStatus::idle(&rec.session_name())
    });
    let task_name = name.to_string();
    let mut rec = rec;
    let handle = rt.spawn(async move {
        let r = rec
            .record_take(&task_name, duration, stop_rx, status_tx)
            .await;
        (rec, r)
    });
    // When the operator asked to stop, and how many jumps were confirmed then.
    let mut stop_asked: Option<(Instant, usize)> = None;
    let mut quit = false;
    let mut console_error = None;
    let stop = |why_quit: bool, quit: &mut bool| {
        *quit |= why_quit;
        let _ = stop_tx.send(true);
    };
    while !handle.is_finished() {
        let mut s = status_rx.borrow_and_update().clone();
        if let StopMode::AfterEndJump { wait, prompt } = mode {
            if prompt {
                s.prompt = jump_prompt(&s, stop_asked.is_some());
            }
            if let Some((at, jumps)) = stop_asked {
                let jumped = s.jumps_confirmed.len() > jumps;
                if !prompt || jumped || at.elapsed() > wait {
                    if prompt && !jumped {
                        s.warnings
                            .push("no END jump confirmed: stopping anyway".into());
                    }
                    stop(false, &mut quit);
                }
            }
        }
        if console_error.is_some() {
            std::thread::sleep(TICK);
            continue;
        }
        let input = console.show(&s).and_then(|()| console.next_input(TICK));
        let input = match input {
            Ok(input) => input,
            Err(e) => {
                // A view that cannot draw must not cost the take: it stops
                // cleanly and the error is reported after.
                console_error = Some(e);
                stop(false, &mut quit);
                continue;
            }
        };
        let Some(input) = input else { continue };
        let asked = match during_take(input.clone(), mode) {
            TakeInput::Stop => false,
            TakeInput::Quit => true,
            TakeInput::Ignored => {
                if let Input::Command(Command::Start(_)) = input {
                    let _ = console.tell("a take is recording: stop it first");
                }
                continue;
            }
        };
        quit |= asked;
        match (mode, stop_asked) {
            (StopMode::AfterEndJump { .. }, None) => {
                stop_asked = Some((Instant::now(), s.jumps_confirmed.len()));
            }
            _ => stop(asked, &mut quit),
        }
    }
    let (rec, result) = rt
        .block_on(handle)
        .map_err(|e| AcqError::Other(format!("take `{name}`: the recording task failed: {e}")))?;
    Ok((
        rec,
        TakeRun {
            name: name.to_string(),
            result,
            quit,
            console_error,
        },
    ))
}

/// Runs a capture day: takes are started by name (typed then Enter in the
/// terminal view, `start NAME` in the log form) until `q`, Esc, Ctrl-C,
/// `quit`, the end of standard input or a signal. A take that cannot start
/// is told to the operator and the session goes on; `on_take` sees each
/// take's run (the CLI prints its summary).
pub fn run_session(
    rt: &Runtime,
    mut rec: Recorder,
    mode: StopMode,
    console: &mut dyn Console,
    on_take: &mut dyn FnMut(&TakeRun) -> io::Result<()>,
) -> Result<Recorder, SessionError> {
    let mut typed = String::new();
    let mut idle = LiveStatus::idle(&rec.session_name());
    loop {
        idle.prompt = Some(format!(
            "take name: {typed}_   (Enter starts, q quits when empty)"
        ));
        console.show(&idle)?;
        let name = match console.next_input(TICK)? {
            None => continue,
            Some(Input::Key(Key::Char('q'))) if typed.is_empty() => break,
            Some(Input::Key(Key::CtrlC | Key::Esc)) => break,
            Some(Input::Key(Key::Char(c))) => {
                typed.push(c);
                continue;
            }
            Some(Input::Key(Key::Backspace)) => {
                typed.pop();
                continue;
            }
            Some(Input::Key(Key::Enter)) if !typed.is_empty() => std::mem::take(&mut typed),
            Some(Input::Key(_)) => continue,
            Some(Input::Command(Command::Start(n))) => n,
            Some(Input::Command(Command::Stop)) => {
                console.tell("no take is recording")?;
                continue;
            }
            Some(Input::Command(Command::Quit)) => break,
        };
        let (back, run) = run_take(rt, rec, &name, None, mode, console)?;
        rec = back;
        console.tell(&run.line())?;
        on_take(&run)?;
        if let Some(e) = run.console_error {
            return Err(SessionError::Console(e));
        }
        let signalled = matches!(run.result, Ok((_, StopReason::Signal)));
        if run.quit || signalled {
            break;
        }
    }
    Ok(rec)
}

/// Why a session ended before the operator ended it.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error("the live view failed: {0}")]
    Console(#[from] io::Error),
    #[error(transparent)]
    Take(#[from] AcqError),
}

#[cfg(test)]
mod tests {
    use std::net::UdpSocket;
    use std::path::Path;
    use std::sync::mpsc;

    use ratatui::backend::TestBackend;

    use super::*;
    use crate::SessionConfig;
    use crate::error::OpenError;
    use crate::manifest::{Manifest, TakeStatus};

    /// Every early failure must end the take within this (the bound).
    const EARLY: Duration = Duration::from_secs(2);

    fn runtime() -> Runtime {
        tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .unwrap()
    }

    /// A loopback UDP socket on a port of its own, held by the test: the
    /// recorders get clones of it ([`opengo_recorder`]), so that no other
    /// program can take the port between its choice and a take.
    fn insole_socket() -> UdpSocket {
        UdpSocket::bind("127.0.0.1:0").unwrap()
    }

    fn port_of(socket: &UdpSocket) -> u16 {
        socket.local_addr().unwrap().port()
    }

    /// A recorder in `dir` whose one device is `device` (a `[[device]]` body).
    fn recorder(dir: &Path, device: &str, operator: &str) -> Recorder {
        let text = format!(
            "[subject]\nid = \"S1\"\nweight_kg = 72.5\nheight_m = 1.78\nshoe_length_cm = 27.0\ninsole_size = 7\n\n[output]\ndir = \"{}\"\nflush_ms = 50\n\n[[device]]\n{device}\n{operator}",
            dir.join("day1").display()
        );
        let cfg = SessionConfig::parse(&text, "session.toml").unwrap();
        Recorder::open(cfg, text).unwrap()
    }

    fn opengo(port: u16) -> String {
        format!("name = \"insoles\"\nkind = \"opengo\"\nport = {port}\naddress = \"127.0.0.1\"\n")
    }

    /// A recorder in `dir` whose one device, OpenGo insoles, listens on
    /// `socket` (handed over, not bound again).
    fn opengo_recorder(dir: &Path, socket: &UdpSocket, operator: &str) -> Recorder {
        let mut rec = recorder(dir, &opengo(port_of(socket)), operator);
        rec.set_udp_socket("insoles", socket.try_clone().unwrap());
        rec
    }

    /// A terminal view on a test backend, typing `script` (each key after its
    /// pause) and nothing after.
    fn screen(
        script: Vec<(Duration, Key)>,
    ) -> ScreenConsole<TestBackend, impl FnMut(Duration) -> io::Result<Option<Key>>> {
        let mut script: VecDeque<(Duration, Key)> = script.into();
        let mut due = Instant::now();
        let keys = move |timeout: Duration| {
            let Some(&(pause, key)) = script.front() else {
                std::thread::sleep(timeout);
                return Ok(None);
            };
            if due.elapsed() < pause {
                std::thread::sleep(timeout.min(pause - due.elapsed()));
                return Ok(None);
            }
            script.pop_front();
            due = Instant::now();
            Ok(Some(key))
        };
        ScreenConsole::new(Terminal::new(TestBackend::new(100, 30)).unwrap(), keys)
    }

    fn screen_text(terminal: &Terminal<TestBackend>) -> String {
        crate::view::screen_rows(terminal)
            .into_iter()
            .map(|row| row + "\n")
            .collect()
    }

    /// Runs a capture day on one OpenGo device listening on `socket`, its
    /// files in `dir`, driven from `console`: no jump is prompted and a take
    /// ends a second after its end jump. Returns the recorder and, take by
    /// take, its name and whether it was recorded.
    fn capture_day(
        rt: &Runtime,
        dir: &Path,
        socket: &UdpSocket,
        console: &mut dyn Console,
    ) -> (Recorder, Vec<(String, bool)>) {
        let mut runs = Vec::new();
        let rec = run_session(
            rt,
            opengo_recorder(dir, socket, "[operator]\nprompt_jumps = false\n"),
            StopMode::AfterEndJump {
                wait: Duration::from_secs(1),
                prompt: false,
            },
            console,
            &mut |r| {
                runs.push((r.name.clone(), r.result.is_ok()));
                Ok(())
            },
        )
        .unwrap();
        (rec, runs)
    }

    /// Runs a take that must fail early, in the log form and in the terminal
    /// view; returns the error of each and checks the bound.
    fn fails_early(
        make: impl Fn() -> Recorder,
        names: [&str; 2],
        mut check: impl FnMut(&AcqError),
    ) -> Vec<String> {
        let rt = runtime();
        let mut lines = Vec::new();
        let mut log = LogConsole::new(Vec::new(), None);
        let mut term = screen(Vec::new());
        let consoles: [&mut dyn Console; 2] = [&mut log, &mut term];
        for (console, name) in consoles.into_iter().zip(names) {
            let t = Instant::now();
            let (_, run) = run_take(&rt, make(), name, None, StopMode::AtOnce, console).unwrap();
            assert!(t.elapsed() < EARLY, "took {:?}", t.elapsed());
            let e = run.result.as_ref().expect_err("the take must fail");
            check(e);
            lines.push(run.line());
        }
        lines
    }

    #[test]
    fn a_port_in_use_ends_the_take_at_once_and_says_which() {
        // Held by another socket for the whole test: the recorder's own bind fails.
        let taken = insole_socket();
        let port = port_of(&taken);
        let dir = tempfile::tempdir().unwrap();
        let rt = runtime();
        for (i, console) in [
            &mut LogConsole::new(Vec::new(), None) as &mut dyn Console,
            &mut screen(Vec::new()),
        ]
        .into_iter()
        .enumerate()
        {
            let t = Instant::now();
            let rec = recorder(dir.path(), &opengo(port), "");
            let name = format!("walk_{i}");
            let (rec, run) = run_take(&rt, rec, &name, None, StopMode::AtOnce, console).unwrap();
            assert!(t.elapsed() < EARLY, "took {:?}", t.elapsed());
            match run.result.as_ref().unwrap_err() {
                AcqError::DeviceOpen { device, source } => {
                    assert_eq!(device, "insoles");
                    assert!(source.is_port_in_use(), "{source:?}");
                    assert_eq!(source.io_kind(), Some(io::ErrorKind::AddrInUse));
                }
                other => panic!("expected a device-open error, got {other:?}"),
            }
            let line = run.line();
            assert!(
                line.contains("insoles")
                    && line.contains(&format!("127.0.0.1:{port}"))
                    && line.contains("in use by another program"),
                "{line}"
            );
            // The manifest marks it failed, with the reason.
            let m =
                Manifest::load_or_new(&rec.dir, serde_json::Value::Null, String::new()).unwrap();
            let take = m.take(&name).unwrap();
            assert_eq!(take.status, TakeStatus::Failed);
            assert!(take.notes[0].contains("in use"), "{:?}", take.notes);
        }
    }

    #[test]
    fn a_bad_or_existing_take_name_ends_the_take_at_once() {
        let dir = tempfile::tempdir().unwrap();
        let socket = insole_socket();
        let lines = fails_early(
            || opengo_recorder(dir.path(), &socket, ""),
            ["../escape", "../escape"],
            |e| assert!(matches!(e, AcqError::TakeName { .. }), "{e:?}"),
        );
        assert!(lines[0].contains("take name `../escape`"), "{}", lines[0]);

        // A short real take, then the same name again.
        let rt = runtime();
        let mut log = LogConsole::new(Vec::new(), None);
        let rec = opengo_recorder(dir.path(), &socket, "");
        let (_, run) = run_take(
            &rt,
            rec,
            "walk_1",
            Some(Duration::from_millis(200)),
            StopMode::AtOnce,
            &mut log,
        )
        .unwrap();
        assert!(run.result.is_ok(), "{:?}", run.result);
        let lines = fails_early(
            || opengo_recorder(dir.path(), &socket, ""),
            ["walk_1", "walk_1"],
            |e| assert!(matches!(e, AcqError::TakeExists { .. }), "{e:?}"),
        );
        assert!(
            lines[1].contains("take `walk_1` is already in") && lines[1].contains("session.json"),
            "{}",
            lines[1]
        );
    }

    #[test]
    fn a_missing_serial_port_ends_the_take_at_once() {
        let dir = tempfile::tempdir().unwrap();
        let device = "name = \"tracker\"\nkind = \"xbus\"\npath = \"/dev/underfoot-no-such-tty\"\n";
        let lines = fails_early(
            || recorder(dir.path(), device, ""),
            ["t1x", "t2x"],
            |e| match e {
                AcqError::DeviceOpen {
                    source: OpenError::Serial(_),
                    ..
                } => {}
                other => panic!("expected a serial open error, got {other:?}"),
            },
        );
        for line in &lines {
            assert!(
                line.contains("tracker") && line.contains("/dev/underfoot-no-such-tty"),
                "{line}"
            );
        }
    }

    #[test]
    fn a_manifest_that_cannot_be_saved_ends_the_take_at_once() {
        let dir = tempfile::tempdir().unwrap();
        let socket = insole_socket();
        let make = || {
            let rec = opengo_recorder(dir.path(), &socket, "");
            // The atomic save writes this temporary file first.
            let _ = std::fs::create_dir(rec.dir.join(".session.json.tmp"));
            rec
        };
        let lines = fails_early(make, ["walk_8", "walk_9"], |e| {
            assert!(
                matches!(e, AcqError::Io { .. } | AcqError::Mcap { .. }),
                "{e:?}"
            );
        });
        for line in &lines {
            assert!(line.contains("session.json"), "{line}");
        }
    }

    #[test]
    fn a_session_tells_why_a_take_failed_and_goes_on() {
        let socket = insole_socket();
        let rt = runtime();
        // The log form: commands on a channel.
        let dir = tempfile::tempdir().unwrap();
        let (tx, rx) = mpsc::channel();
        let mut log = LogConsole::new(Vec::new(), Some(rx));
        tx.send(Command::Start("bad/name".into())).unwrap();
        let feeder = std::thread::spawn(move || {
            // Typed once the operator has read why the first one failed (a
            // command during a take is refused, not queued).
            std::thread::sleep(Duration::from_millis(300));
            tx.send(Command::Start("walk_1".into())).unwrap();
            std::thread::sleep(Duration::from_millis(400));
            tx.send(Command::Stop).unwrap();
            std::thread::sleep(Duration::from_millis(200));
            tx.send(Command::Quit).unwrap();
            tx
        });
        let (rec, runs) = capture_day(&rt, dir.path(), &socket, &mut log);
        let _tx = feeder.join().unwrap();
        assert_eq!(
            runs,
            [
                ("bad/name".to_string(), false),
                ("walk_1".to_string(), true)
            ]
        );
        let told = String::from_utf8(log.out().clone()).unwrap();
        assert!(
            told.contains("take bad/name not recorded: take name `bad/name`"),
            "{told}"
        );
        // The manifest's word for the status, not Rust's variant name.
        assert!(told.contains("take walk_1 complete (stopped by "), "{told}");
        assert_eq!(
            rec.manifest.take("walk_1").unwrap().status,
            TakeStatus::Complete
        );

        // The terminal view: the name typed, Enter to start and to stop, q.
        let dir = tempfile::tempdir().unwrap();
        let fast = Duration::from_millis(1);
        let mut script = Vec::new();
        for c in "bad/x".chars() {
            script.push((fast, Key::Char(c)));
        }
        script.push((fast, Key::Enter));
        for c in "run_1".chars() {
            script.push((Duration::from_millis(300), Key::Char(c)));
        }
        script.push((fast, Key::Enter));
        script.push((Duration::from_millis(400), Key::Enter));
        // Typed once the take has stopped: `q` on the idle screen ends the day.
        script.push((Duration::from_millis(1200), Key::Char('q')));
        let mut term = screen(script);
        let (rec, runs) = capture_day(&rt, dir.path(), &socket, &mut term);
        assert_eq!(
            rec.manifest.take("run_1").unwrap().status,
            TakeStatus::Complete
        );
        let screen_now = screen_text(term.terminal());
        assert!(screen_now.contains("not recorded"), "{screen_now}");
        assert_eq!(
            runs,
            [("bad/x".to_string(), false), ("run_1".to_string(), true)]
        );
    }

    #[test]
    fn quit_during_a_take_ends_the_session_after_that_take() {
        let socket = insole_socket();
        let dir = tempfile::tempdir().unwrap();
        let rt = runtime();
        let (tx, rx) = mpsc::channel();
        let mut log = LogConsole::new(Vec::new(), Some(rx));
        tx.send(Command::Start("walk_1".into())).unwrap();
        let feeder = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(300));
            tx.send(Command::Quit).unwrap();
            // Standard input stays open: only `quit` may end the session.
            std::thread::sleep(Duration::from_secs(5));
        });
        let t = Instant::now();
        let (rec, runs) = capture_day(&rt, dir.path(), &socket, &mut log);
        assert!(t.elapsed() < Duration::from_secs(3), "{:?}", t.elapsed());
        assert_eq!(runs, [("walk_1".to_string(), true)]);
        assert_eq!(
            rec.manifest.take("walk_1").unwrap().status,
            TakeStatus::Complete
        );
        drop(feeder);
    }
}
