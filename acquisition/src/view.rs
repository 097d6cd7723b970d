//! The recorder's live view: a full-screen table when stdout is a terminal,
//! and plain log lines when it is not (a pipe, a file, `systemd`), so a take
//! recorded headless still leaves a readable trace of stalls and jumps.
//!
//! Everything here reads a [`LiveStatus`] snapshot and nothing else, so the
//! recorder can refresh the view at its own pace and the drawing can be
//! tested against ratatui's in-memory backend.

use std::io::{self, IsTerminal, Stdout, Write};
use std::sync::Once;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use ratatui::backend::CrosstermBackend;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use ratatui::crossterm::{cursor, execute, terminal};
use ratatui::layout::{Constraint, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Cell, Paragraph, Row, Table};
use ratatui::{Frame, Terminal};

use crate::status::{DeviceStatus, KeyValue, LiveStatus, TakeState};

/// How many of the newest warnings the terminal view keeps on screen: enough
/// to see a burst, few enough that the device table keeps the room.
const WARNINGS_SHOWN: usize = 3;

/// Bytes per megabyte in the header (decimal, as disk sizes are quoted).
const BYTES_PER_MB: f64 = 1_000_000.0;

// ---------------------------------------------------------------------------
// Formatting shared by both views.

/// `v` with `decimals` places, or "-" where it is NaN or infinite: a missing
/// value must read as missing, not as "NaN" the operator has to decode.
fn num(v: f64, decimals: usize) -> String {
    if v.is_finite() {
        format!("{v:.decimals$}")
    } else {
        "-".to_string()
    }
}

/// A force in newtons, "412 N", or "-" when the side is missing.
fn force(newtons: f32) -> String {
    if newtons.is_finite() {
        format!("{newtons:.0} N")
    } else {
        "-".to_string()
    }
}

/// `v` with two places and its unit, or a bare "-" (a unit after nothing
/// would suggest a value).
fn with_unit(v: f32, unit: &str) -> String {
    if v.is_finite() {
        format!("{v:.2} {unit}")
    } else {
        "-".to_string()
    }
}

/// Take time as m:ss.s. Rounded to tenths first so 59.96 s reads 1:00.0,
/// not 0:60.0; negative or NaN times (a clock not started) read 0:00.0.
fn clock(seconds: f64) -> String {
    let tenths = if seconds.is_finite() && seconds > 0.0 {
        (seconds * 10.0).round() as u64
    } else {
        0
    };
    let minutes = tenths / 600;
    let rest = tenths % 600;
    format!("{minutes}:{:02}.{}", rest / 10, rest % 10)
}

fn state_name(state: TakeState) -> &'static str {
    match state {
        TakeState::Idle => "idle",
        TakeState::Starting => "starting",
        TakeState::Recording => "recording",
        TakeState::Stopping => "stopping",
        TakeState::Finished => "finished",
    }
}

/// The last value of a device's key channel, with its unit.
pub fn key_text(key: &KeyValue) -> String {
    match *key {
        KeyValue::InsoleForce { left_n, right_n } => {
            format!("L {}  R {}", force(left_n), force(right_n))
        }
        KeyValue::SideForce { left, force_n } => {
            format!("{} {}", if left { "L" } else { "R" }, force(force_n))
        }
        KeyValue::PelvisHeight { metres } => format!("pelvis {}", with_unit(metres, "m")),
        KeyValue::Acceleration { m_s2 } => format!("|a| {}", with_unit(m_s2, "m/s²")),
        KeyValue::None => "-".to_string(),
    }
}

/// How a device is doing, worst first: a stall hides everything else, and a
/// device that has never sent is waiting rather than fine.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Health {
    Stalled { silent_s: Option<f64> },
    Waiting,
    ClockJump { step_s: f64 },
    Ok,
}

fn health(device: &DeviceStatus) -> Health {
    if device.stalled {
        Health::Stalled {
            silent_s: device.silent_s,
        }
    } else if device.silent_s.is_none() {
        Health::Waiting
    } else if let Some(step_s) = device.clock_jump_s {
        Health::ClockJump { step_s }
    } else {
        Health::Ok
    }
}

fn health_text(health: Health) -> String {
    match health {
        Health::Stalled { silent_s: Some(s) } if s.is_finite() => format!("STALLED {s:.1} s"),
        Health::Stalled { .. } => "STALLED".to_string(),
        Health::Waiting => "waiting".to_string(),
        Health::ClockJump { step_s } if step_s.is_finite() => {
            format!("clock jump {step_s:+.3} s")
        }
        Health::ClockJump { .. } => "clock jump".to_string(),
        Health::Ok => "ok".to_string(),
    }
}

fn latency_text(device: &DeviceStatus) -> String {
    match (device.latency_p50_ms, device.latency_p99_ms) {
        (None, None) => "-".to_string(),
        (p50, p99) => format!(
            "{}/{}",
            p50.map_or_else(|| "-".to_string(), |v| num(v, 1)),
            p99.map_or_else(|| "-".to_string(), |v| num(v, 1)),
        ),
    }
}

fn jumps_text(jumps_s: &[f64]) -> String {
    if jumps_s.is_empty() {
        "sync jumps: none yet".to_string()
    } else {
        let times: Vec<String> = jumps_s
            .iter()
            .map(|&t| format!("{} s", num(t, 1)))
            .collect();
        format!("sync jumps: {}", times.join(", "))
    }
}

// ---------------------------------------------------------------------------
// The terminal view.

/// Renders the whole live view into `frame`. Any area is accepted: rows that
/// do not fit are cut, never a panic, since the operator may shrink the
/// window mid-take.
pub fn draw(frame: &mut Frame, status: &LiveStatus) {
    let area = frame.area();
    let warnings = &status.warnings[status.warnings.len().saturating_sub(WARNINGS_SHOWN)..];
    // Rows are handed out by importance, so a cramped screen still shows the
    // header, the prompt and the jumps, then the devices, and only then the
    // warnings; the table also takes any room left over.
    let mut left = area.height;
    let mut take = |want: usize| {
        let got = u16::try_from(want).unwrap_or(u16::MAX).min(left);
        left -= got;
        got
    };
    let header_h = take(1);
    let prompt_h = take(usize::from(status.prompt.is_some()));
    let jumps_h = take(1);
    let table_need_h = take(status.devices.len() + 1);
    let warnings_h = take(warnings.len());
    let table_h = table_need_h + left;

    // Top to bottom in reading order, whatever the priorities were.
    let mut rest = area;
    let mut rows = |h: u16| {
        let h = h.min(rest.height);
        let top = Rect { height: h, ..rest };
        rest = Rect {
            y: rest.y.saturating_add(h),
            height: rest.height - h,
            ..rest
        };
        top
    };
    let header_a = rows(header_h);
    let table_a = rows(table_h);
    let jumps_a = rows(jumps_h);
    let prompt_a = rows(prompt_h);
    let warnings_a = rows(warnings_h);

    frame.render_widget(Paragraph::new(header_line(status)), header_a);
    frame.render_widget(device_table(&status.devices), table_a);
    frame.render_widget(Paragraph::new(jumps_text(&status.jumps_confirmed)), jumps_a);
    if let Some(prompt) = &status.prompt {
        let style = Style::new().add_modifier(Modifier::BOLD | Modifier::REVERSED);
        frame.render_widget(
            Paragraph::new(Line::from(Span::styled(format!(" {prompt} "), style))),
            prompt_a,
        );
    }
    let lines: Vec<Line> = warnings
        .iter()
        .map(|w| Line::styled(format!("! {w}"), Style::new().fg(Color::Yellow)))
        .collect();
    frame.render_widget(Paragraph::new(lines), warnings_a);
}

fn header_line(status: &LiveStatus) -> Line<'static> {
    let take = if status.take.is_empty() {
        "-"
    } else {
        status.take.as_str()
    };
    let mut state_style = Style::new().add_modifier(Modifier::BOLD);
    if status.state == TakeState::Recording {
        state_style = state_style.add_modifier(Modifier::REVERSED);
    }
    let mb = status.bytes_written as f64 / BYTES_PER_MB;
    Line::from(vec![
        Span::styled(
            status.session.clone(),
            Style::new().add_modifier(Modifier::BOLD),
        ),
        Span::raw(format!("  take {take}  ")),
        Span::styled(format!(" {} ", state_name(status.state)), state_style),
        Span::raw(format!("  {}  {mb:.1} MB", clock(status.elapsed_s))),
    ])
}

fn device_table(devices: &[DeviceStatus]) -> Table<'static> {
    let header = Row::new([
        "device",
        "kind",
        "Hz",
        "rx",
        "lost",
        "bad",
        "p50/p99 ms",
        "value",
        "state",
        "gaps",
        "jumps",
    ])
    .style(Style::new().add_modifier(Modifier::BOLD));
    let rows = devices.iter().map(|d| {
        let health = health(d);
        let state_style = match health {
            Health::Stalled { .. } => Style::new().fg(Color::Red).add_modifier(Modifier::BOLD),
            Health::ClockJump { .. } => Style::new().fg(Color::Yellow),
            Health::Waiting | Health::Ok => Style::new(),
        };
        Row::new([
            Cell::from(d.name.clone()),
            Cell::from(d.kind.clone()),
            Cell::from(num(d.rate_hz, 0)),
            Cell::from(d.received.to_string()),
            Cell::from(d.lost.to_string()),
            Cell::from(d.malformed.to_string()),
            Cell::from(latency_text(d)),
            Cell::from(key_text(&d.key)),
            Cell::from(health_text(health)).style(state_style),
            Cell::from(d.gaps.to_string()),
            Cell::from(d.jumps.to_string()),
        ])
    });
    // Sized for the widest usual content ("L 1234 N  R 1234 N",
    // "clock jump +0.250 s") so the table fits 100 columns; the name takes
    // what is left.
    let widths = [
        Constraint::Min(8),
        Constraint::Length(6),
        Constraint::Length(4),
        Constraint::Length(8),
        Constraint::Length(5),
        Constraint::Length(3),
        Constraint::Length(10),
        Constraint::Length(18),
        Constraint::Length(19),
        Constraint::Length(4),
        Constraint::Length(5),
    ];
    Table::new(rows, widths).header(header)
}

// ---------------------------------------------------------------------------
// The log view.

/// One line summing up the take, for when stdout is not a terminal, e.g.
/// `take walk_1 recording 12.3 s | suit mvn 240 Hz rx 2952 lost 0 | jumps 1`.
/// Malformed counts and the device state appear only when not zero / not ok,
/// so a healthy take's lines stay short.
pub fn log_line(status: &LiveStatus) -> String {
    let take = if status.take.is_empty() {
        "-"
    } else {
        status.take.as_str()
    };
    let mut line = format!(
        "take {take} {} {} s",
        state_name(status.state),
        num(status.elapsed_s, 1)
    );
    for d in &status.devices {
        line.push_str(&format!(
            " | {} {} {} Hz rx {} lost {}",
            d.name,
            d.kind,
            num(d.rate_hz, 0),
            d.received,
            d.lost
        ));
        if d.malformed > 0 {
            line.push_str(&format!(" bad {}", d.malformed));
        }
        let health = health(d);
        if health != Health::Ok {
            line.push(' ');
            line.push_str(&health_text(health));
        }
    }
    line.push_str(&format!(" | jumps {}", status.jumps_confirmed.len()));
    if let Some(prompt) = &status.prompt {
        line.push_str(&format!(" | prompt: {prompt}"));
    }
    line
}

/// The events between two snapshots, each reported once: warnings added to
/// the rolling list, devices that stalled, recovered or saw their clock step,
/// and newly confirmed sync jumps.
pub fn warning_lines(prev: &LiveStatus, now: &LiveStatus) -> Vec<String> {
    let mut lines = Vec::new();

    // `warnings` is a rolling window, newest last: what `now` shares with
    // `prev` is the longest tail of `prev` that starts `now`.
    let max_overlap = prev.warnings.len().min(now.warnings.len());
    let overlap = (0..=max_overlap)
        .rev()
        .find(|&k| prev.warnings[prev.warnings.len() - k..] == now.warnings[..k])
        .unwrap_or(0);
    for w in &now.warnings[overlap..] {
        lines.push(format!("warning: {w}"));
    }

    for d in &now.devices {
        let before = prev.devices.iter().find(|p| p.name == d.name);
        let was_stalled = before.is_some_and(|p| p.stalled);
        if d.stalled && !was_stalled {
            lines.push(format!("{}: {}", d.name, health_text(health(d))));
        } else if !d.stalled && was_stalled {
            lines.push(format!("{}: recovered", d.name));
        }
        let had_step = before.is_some_and(|p| p.clock_jump_s.is_some());
        if let (Some(step_s), false) = (d.clock_jump_s, had_step) {
            lines.push(format!(
                "{}: {}",
                d.name,
                health_text(Health::ClockJump { step_s })
            ));
        }
    }

    // A new take starts its jump list afresh.
    let known = if prev.take == now.take {
        prev.jumps_confirmed.len()
    } else {
        0
    };
    for &t in now.jumps_confirmed.iter().skip(known) {
        lines.push(format!("sync jump confirmed at {} s", num(t, 1)));
    }
    lines
}

/// Prints the log form: events at once, and a summary line at most once per
/// `every`, or sooner when the take's state, name or prompt changes (the
/// operator must not wait for "jump now").
pub struct LogView {
    last: Option<LiveStatus>,
    every: Duration,
    last_line: Option<Instant>,
}

impl LogView {
    /// A log view printing a summary line at most once per `every`.
    pub fn new(every: Duration) -> LogView {
        LogView {
            last: None,
            every,
            last_line: None,
        }
    }

    pub fn update(&mut self, status: &LiveStatus, out: &mut impl Write) -> io::Result<()> {
        self.update_at(status, Instant::now(), out)
    }

    /// [`LogView::update`] at a given time, so the rate limit can be tested
    /// without sleeping.
    fn update_at(
        &mut self,
        status: &LiveStatus,
        now: Instant,
        out: &mut impl Write,
    ) -> io::Result<()> {
        // Before the first snapshot, everything notable in it is news.
        let empty;
        let prev = match &self.last {
            Some(prev) => prev,
            None => {
                empty = LiveStatus::idle(&status.session);
                &empty
            }
        };
        for line in warning_lines(prev, status) {
            writeln!(out, "{line}")?;
        }
        let changed = self.last.is_none()
            || prev.state != status.state
            || prev.take != status.take
            || prev.prompt != status.prompt;
        let due = self
            .last_line
            .is_none_or(|at| now.saturating_duration_since(at) >= self.every);
        if changed || due {
            writeln!(out, "{}", log_line(status))?;
            self.last_line = Some(now);
        }
        self.last = Some(status.clone());
        Ok(())
    }
}

// ---------------------------------------------------------------------------
// Choosing and running a view.

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ViewMode {
    Terminal,
    Log,
}

impl ViewMode {
    /// Terminal when stdout is a terminal that can take escape codes.
    pub fn detect() -> ViewMode {
        // TERM unset is not "dumb": Windows consoles do not set it.
        let dumb = std::env::var_os("TERM").is_some_and(|t| t == "dumb");
        if io::stdout().is_terminal() && !dumb {
            ViewMode::Terminal
        } else {
            ViewMode::Log
        }
    }
}

/// A key the operator pressed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Key {
    Char(char),
    Enter,
    Backspace,
    Esc,
    /// Raw mode turns Ctrl-C into a key rather than SIGINT, so the recorder
    /// must stop on it itself.
    CtrlC,
}

/// Key presses only: Windows also reports releases and repeats, which would
/// type every character twice.
fn key_from_event(ev: &Event) -> Option<Key> {
    let Event::Key(k) = ev else {
        return None;
    };
    if k.kind != KeyEventKind::Press {
        return None;
    }
    let chord = k.modifiers - KeyModifiers::SHIFT;
    match k.code {
        KeyCode::Char('c' | 'C') if chord == KeyModifiers::CONTROL => Some(Key::CtrlC),
        KeyCode::Char(c) if chord.is_empty() => Some(Key::Char(c)),
        KeyCode::Enter if chord.is_empty() => Some(Key::Enter),
        KeyCode::Backspace if chord.is_empty() => Some(Key::Backspace),
        KeyCode::Esc => Some(Key::Esc),
        _ => None,
    }
}

/// Whether a [`TerminalView`] holds the terminal, so the panic hook restores
/// it only then and prints nothing stray otherwise.
static TERMINAL_HELD: AtomicBool = AtomicBool::new(false);
static PANIC_HOOK: Once = Once::new();

/// Puts the terminal back the way the shell expects it. Errors are ignored:
/// this runs on the way out, where there is no one left to tell.
fn restore_terminal() {
    if TERMINAL_HELD.swap(false, Ordering::SeqCst) {
        // Raw mode first: it has the wider effect if the rest fails.
        let _ = terminal::disable_raw_mode();
        let _ = execute!(io::stdout(), terminal::LeaveAlternateScreen, cursor::Show);
    }
}

/// The full-screen view: raw mode and the alternate screen while it lives,
/// the terminal restored when it drops.
pub struct TerminalView {
    terminal: Terminal<CrosstermBackend<Stdout>>,
    /// Lines told to the operator, shown on the idle screen.
    pub(crate) told: std::collections::VecDeque<String>,
}

impl TerminalView {
    pub fn enter() -> io::Result<TerminalView> {
        // Drop restores on unwind, but the panic message is printed before
        // unwinding starts and would vanish with the alternate screen; the
        // hook restores first so it stays readable.
        PANIC_HOOK.call_once(|| {
            let hook = std::panic::take_hook();
            std::panic::set_hook(Box::new(move |info| {
                restore_terminal();
                hook(info);
            }));
        });
        terminal::enable_raw_mode()?;
        TERMINAL_HELD.store(true, Ordering::SeqCst);
        let entered = execute!(io::stdout(), terminal::EnterAlternateScreen, cursor::Hide)
            .and_then(|()| Terminal::new(CrosstermBackend::new(io::stdout())));
        match entered {
            Ok(terminal) => Ok(TerminalView {
                terminal,
                told: std::collections::VecDeque::new(),
            }),
            Err(e) => {
                restore_terminal();
                Err(e)
            }
        }
    }

    pub fn draw(&mut self, status: &LiveStatus) -> io::Result<()> {
        self.terminal.draw(|f| draw(f, status)).map(|_| ())
    }

    /// Waits up to `timeout` for an event and returns it if it was a key
    /// press the recorder understands; `None` on timeout or anything else
    /// (resizes are picked up by the next draw).
    pub fn poll_key(&mut self, timeout: Duration) -> io::Result<Option<Key>> {
        if event::poll(timeout)? {
            Ok(key_from_event(&event::read()?))
        } else {
            Ok(None)
        }
    }
}

impl Drop for TerminalView {
    fn drop(&mut self) {
        restore_terminal();
    }
}

/// What a test backend shows, one string a row.
#[cfg(test)]
pub(crate) fn screen_rows(terminal: &Terminal<ratatui::backend::TestBackend>) -> Vec<String> {
    let buffer = terminal.backend().buffer();
    (0..buffer.area.height)
        .map(|y| {
            (0..buffer.area.width)
                .map(|x| buffer[(x, y)].symbol())
                .collect::<String>()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use ratatui::backend::TestBackend;
    use ratatui::crossterm::event::KeyEvent;

    fn device(name: &str, kind: &str, rate_hz: f64, received: u64, key: KeyValue) -> DeviceStatus {
        DeviceStatus {
            name: name.to_string(),
            kind: kind.to_string(),
            rate_hz,
            received,
            lost: 0,
            malformed: 0,
            latency_p50_ms: Some(1.2),
            latency_p99_ms: Some(3.4),
            key,
            silent_s: Some(0.004),
            stalled: false,
            gaps: 0,
            jumps: 1,
            clock_jump_s: None,
        }
    }

    fn walking() -> LiveStatus {
        let suit = device(
            "suit",
            "mvn",
            240.0,
            2952,
            KeyValue::PelvisHeight { metres: 0.97 },
        );
        let mut insoles = device(
            "insoles",
            "opengo",
            100.0,
            1230,
            KeyValue::InsoleForce {
                left_n: 412.0,
                right_n: 398.0,
            },
        );
        insoles.silent_s = Some(1.2);
        insoles.stalled = true;
        LiveStatus {
            session: "lab_2024".to_string(),
            take: "walk_1".to_string(),
            state: TakeState::Recording,
            elapsed_s: 12.3,
            bytes_written: 4_500_000,
            devices: vec![suit, insoles],
            jumps_confirmed: vec![2.1],
            prompt: None,
            warnings: Vec::new(),
        }
    }

    fn render(status: &LiveStatus, width: u16, height: u16) -> Vec<String> {
        let mut terminal = Terminal::new(TestBackend::new(width, height)).expect("test backend");
        terminal.draw(|f| draw(f, status)).expect("draw");
        screen_rows(&terminal)
    }

    fn screen_has(lines: &[String], needle: &str) -> bool {
        lines.iter().any(|l| l.contains(needle))
    }

    #[test]
    fn view_draw_shows_devices_values_and_state() {
        let mut status = walking();
        status.prompt = Some("jump now".to_string());
        status.jumps_confirmed = vec![2.1, 58.3];
        status.warnings = vec!["old".into(), "disk slow".into(), "b".into(), "c".into()];
        let lines = render(&status, 100, 20);
        let screen = lines.join("\n");
        for needle in [
            "lab_2024",
            "walk_1",
            "recording",
            "0:12.3",
            "4.5 MB",
            "suit",
            "insoles",
            "240",
            "2952",
            "1.2/3.4",
            "pelvis 0.97 m",
            "L 412 N  R 398 N",
            "STALLED 1.2 s",
            "ok",
            "jump now",
            "sync jumps: 2.1 s, 58.3 s",
            "! disk slow",
            "! c",
        ] {
            assert!(
                screen_has(&lines, needle),
                "{needle:?} missing from\n{screen}"
            );
        }
        // Only the newest few warnings keep their place.
        assert!(!screen_has(&lines, "! old"), "{screen}");
    }

    #[test]
    fn view_draw_other_states_and_values() {
        let mut status = walking();
        status.jumps_confirmed.clear();
        status.devices[0].clock_jump_s = Some(0.25);
        status.devices[1] = device(
            "left",
            "ble",
            f64::NAN,
            0,
            KeyValue::SideForce {
                left: true,
                force_n: 412.0,
            },
        );
        status.devices[1].silent_s = None;
        status.devices[1].latency_p50_ms = None;
        status.devices[1].latency_p99_ms = None;
        status.devices.push(device(
            "imu",
            "xbus",
            100.0,
            5,
            KeyValue::Acceleration { m_s2: 9.81 },
        ));
        status.devices.push(device(
            "half",
            "opengo",
            100.0,
            5,
            KeyValue::InsoleForce {
                left_n: f32::NAN,
                right_n: 398.0,
            },
        ));
        status
            .devices
            .push(device("none", "mvn", 60.0, 5, KeyValue::None));
        let lines = render(&status, 100, 20);
        let screen = lines.join("\n");
        for needle in [
            "clock jump +0.250 s",
            "waiting",
            "L 412 N",
            "|a| 9.81 m/s²",
            "L -  R 398 N",
            "sync jumps: none yet",
        ] {
            assert!(
                screen_has(&lines, needle),
                "{needle:?} missing from\n{screen}"
            );
        }
        assert!(!screen.contains("NaN"), "{screen}");
    }

    #[test]
    fn view_draw_small_and_empty_areas_do_not_panic() {
        let mut status = walking();
        status.prompt = Some("jump now".to_string());
        status.warnings = vec!["a".into(), "b".into(), "c".into()];
        render(&status, 20, 5);
        render(&status, 1, 1);
        render(&status, 0, 0);
        let idle = LiveStatus::idle("lab");
        let lines = render(&idle, 100, 20);
        assert!(screen_has(&lines, "sync jumps: none yet"));
        render(&idle, 20, 5);
    }

    #[test]
    fn view_prompt_survives_a_short_screen() {
        let mut status = walking();
        status.prompt = Some("jump now".to_string());
        let lines = render(&status, 100, 4);
        assert!(screen_has(&lines, "jump now"), "{}", lines.join("\n"));
    }

    #[test]
    fn view_clock_format() {
        assert_eq!(clock(12.34), "0:12.3");
        assert_eq!(clock(59.96), "1:00.0");
        assert_eq!(clock(125.0), "2:05.0");
        assert_eq!(clock(f64::NAN), "0:00.0");
        assert_eq!(clock(-3.0), "0:00.0");
    }

    #[test]
    fn view_key_text_nan_is_dash() {
        assert_eq!(
            key_text(&KeyValue::PelvisHeight { metres: f32::NAN }),
            "pelvis -"
        );
        assert_eq!(
            key_text(&KeyValue::Acceleration { m_s2: f32::NAN }),
            "|a| -"
        );
        assert_eq!(
            key_text(&KeyValue::SideForce {
                left: false,
                force_n: 398.4
            }),
            "R 398 N"
        );
    }

    #[test]
    fn view_log_line_exact() {
        assert_eq!(
            log_line(&walking()),
            "take walk_1 recording 12.3 s | suit mvn 240 Hz rx 2952 lost 0 \
             | insoles opengo 100 Hz rx 1230 lost 0 STALLED 1.2 s | jumps 1"
        );
        let mut idle = LiveStatus::idle("lab");
        idle.prompt = Some("stand still".into());
        assert_eq!(
            log_line(&idle),
            "take - idle 0.0 s | jumps 0 | prompt: stand still"
        );
    }

    #[test]
    fn view_warning_lines_stall_once_and_recovery() {
        let mut before = walking();
        before.devices[1].stalled = false;
        before.devices[1].silent_s = Some(0.01);
        let stalled = walking();
        assert_eq!(
            warning_lines(&before, &stalled),
            vec!["insoles: STALLED 1.2 s".to_string()]
        );
        assert!(warning_lines(&stalled, &stalled).is_empty());
        let mut later = stalled.clone();
        later.devices[1].silent_s = Some(2.5);
        assert!(warning_lines(&stalled, &later).is_empty());
        assert_eq!(
            warning_lines(&stalled, &before),
            vec!["insoles: recovered".to_string()]
        );
    }

    #[test]
    fn view_warning_lines_rolling_warnings_jumps_and_clock() {
        let mut prev = walking();
        prev.warnings = vec!["a".into(), "b".into(), "c".into()];
        let mut now = prev.clone();
        // The window dropped "a" and gained "d" and a repeat of "c".
        now.warnings = vec!["b".into(), "c".into(), "d".into(), "c".into()];
        now.jumps_confirmed.push(58.3);
        now.devices[0].clock_jump_s = Some(-0.25);
        assert_eq!(
            warning_lines(&prev, &now),
            vec![
                "warning: d".to_string(),
                "warning: c".to_string(),
                "suit: clock jump -0.250 s".to_string(),
                "sync jump confirmed at 58.3 s".to_string(),
            ]
        );
        assert!(warning_lines(&now, &now).is_empty());
        // A new take's first jump is news even if the old take had more.
        let mut next = now.clone();
        next.take = "walk_2".into();
        next.jumps_confirmed = vec![1.5];
        assert_eq!(
            warning_lines(&now, &next),
            vec!["sync jump confirmed at 1.5 s".to_string()]
        );
    }

    fn printed(out: &mut Vec<u8>) -> Vec<String> {
        let text = String::from_utf8(std::mem::take(out)).expect("utf-8");
        text.lines().map(str::to_string).collect()
    }

    #[test]
    fn view_log_view_rate_limits() {
        let mut view = LogView::new(Duration::from_secs(1));
        let t0 = Instant::now();
        let mut out = Vec::new();
        let mut status = walking();
        status.devices[1].stalled = false;

        view.update_at(&status, t0, &mut out).expect("write");
        assert_eq!(
            printed(&mut out),
            vec![
                "sync jump confirmed at 2.1 s".to_string(),
                log_line(&status)
            ]
        );

        // Refreshes within the second print nothing...
        status.elapsed_s = 12.5;
        view.update_at(&status, t0 + Duration::from_millis(300), &mut out)
            .expect("write");
        view.update_at(&status, t0 + Duration::from_millis(600), &mut out)
            .expect("write");
        assert!(printed(&mut out).is_empty());

        // ...except an event, which prints at once, and alone.
        status.devices[1].stalled = true;
        view.update_at(&status, t0 + Duration::from_millis(700), &mut out)
            .expect("write");
        assert_eq!(
            printed(&mut out),
            vec!["insoles: STALLED 1.2 s".to_string()]
        );

        // A second later the summary is due again.
        view.update_at(&status, t0 + Duration::from_millis(1000), &mut out)
            .expect("write");
        assert_eq!(printed(&mut out), vec![log_line(&status)]);

        // A state change does not wait for the second.
        status.state = TakeState::Stopping;
        view.update_at(&status, t0 + Duration::from_millis(1100), &mut out)
            .expect("write");
        assert_eq!(printed(&mut out), vec![log_line(&status)]);
    }

    #[test]
    fn view_log_view_first_update_reports_existing_events() {
        let mut view = LogView::new(Duration::from_secs(1));
        let mut status = walking();
        status.warnings = vec!["disk slow".into()];
        let mut out = Vec::new();
        view.update_at(&status, Instant::now(), &mut out)
            .expect("write");
        assert_eq!(
            printed(&mut out),
            vec![
                "warning: disk slow".to_string(),
                "insoles: STALLED 1.2 s".to_string(),
                "sync jump confirmed at 2.1 s".to_string(),
                log_line(&status),
            ]
        );
    }

    #[test]
    fn view_keys_presses_only() {
        let press = |code, modifiers| Event::Key(KeyEvent::new(code, modifiers));
        let none = KeyModifiers::NONE;
        assert_eq!(
            key_from_event(&press(KeyCode::Char('j'), none)),
            Some(Key::Char('j'))
        );
        assert_eq!(
            key_from_event(&press(KeyCode::Char('J'), KeyModifiers::SHIFT)),
            Some(Key::Char('J'))
        );
        assert_eq!(
            key_from_event(&press(KeyCode::Char('c'), KeyModifiers::CONTROL)),
            Some(Key::CtrlC)
        );
        assert_eq!(
            key_from_event(&press(KeyCode::Char('x'), KeyModifiers::CONTROL)),
            None
        );
        assert_eq!(
            key_from_event(&press(KeyCode::Enter, none)),
            Some(Key::Enter)
        );
        assert_eq!(
            key_from_event(&press(KeyCode::Backspace, none)),
            Some(Key::Backspace)
        );
        assert_eq!(key_from_event(&press(KeyCode::Esc, none)), Some(Key::Esc));
        let mut release = KeyEvent::new(KeyCode::Char('j'), none);
        release.kind = KeyEventKind::Release;
        assert_eq!(key_from_event(&Event::Key(release)), None);
        assert_eq!(key_from_event(&Event::Resize(80, 24)), None);
    }
}
