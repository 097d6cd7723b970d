//! `underfoot record` and `recover` as a lab uses them: a recorder killed
//! with SIGKILL keeps every sample older than its flush period byte for
//! byte, SIGTERM finishes a take cleanly, and a full disk (a file-size limit)
//! stops the take with a clear error and a readable file.

use std::io::Read;
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use underfoot_acquisition::rawlog::scan;
use underfoot_drivers::opengo::{UdpLayout, UdpSample};

const FLUSH_MS: u64 = 100;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_underfoot"))
}

fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A session config with one OpenGo insole pair on `port`.
fn write_config(dir: &Path, port: u16) -> PathBuf {
    write_session(
        dir,
        "",
        &format!(
            "[[device]]\nname = \"insoles\"\nkind = \"opengo\"\nport = {port}\naddress = \"127.0.0.1\"\n"
        ),
    )
}

/// `session.toml` with the minimal subject (plus `subject_extra` lines) and `devices`.
fn write_session(dir: &Path, subject_extra: &str, devices: &str) -> PathBuf {
    let path = dir.join("session.toml");
    std::fs::write(
        &path,
        format!(
            "[subject]\nid = \"S1\"\nweight_kg = 72.5\nheight_m = 1.78\nshoe_length_cm = 27.0\ninsole_size = 7\n{subject_extra}\n[output]\ndir = \"sessions/day1\"\nflush_ms = {FLUSH_MS}\n\n{devices}"
        ),
    )
    .unwrap();
    path
}

fn manifest(dir: &Path) -> Option<Value> {
    let text = std::fs::read_to_string(dir.join("sessions/day1/session.json")).ok()?;
    serde_json::from_str(&text).ok()
}

/// Starts `record` and waits for its take to be in the manifest.
fn start(dir: &Path, config: &Path, take: &str, wrap: Option<&str>) -> Child {
    let mut cmd = match wrap {
        Some(shell) => {
            let mut c = Command::new("bash");
            c.arg("-c").arg(format!(
                "{shell}; exec \"$0\" record --config \"$1\" --take \"$2\" --plain",
            ));
            c.arg(env!("CARGO_BIN_EXE_underfoot")).arg(config).arg(take);
            c
        }
        None => {
            let mut c = bin();
            c.args(["record", "--config"])
                .arg(config)
                .args(["--take", take, "--plain"]);
            c
        }
    };
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(20) {
        if manifest(dir).is_some_and(|m| m["takes"].as_array().is_some_and(|a| !a.is_empty())) {
            // The devices are bound right after the take enters the manifest.
            std::thread::sleep(Duration::from_millis(300));
            return child;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
    panic!("the recorder did not start its take");
}

/// Distinct datagrams: sample `i` at 100 Hz with values that identify it.
fn datagram(layout: &UdpLayout, i: u64, buf: &mut Vec<u8>) {
    let mut s = UdpSample::missing();
    s.time_s = i as f64 / 100.0;
    for side in [&mut s.left, &mut s.right] {
        for (k, p) in side.pressure_n_cm2.iter_mut().enumerate() {
            *p = ((i * 7 + k as u64) % 80) as f32 * 0.25;
        }
        side.acceleration_g = [0.01, -0.02, 1.0];
        side.angular_rate_dps = [1.5, -2.25, 0.5];
        side.total_force_n = (i % 700) as f32;
        side.cop = [0.125, -0.0625];
    }
    layout.write_datagram(&s, buf);
}

/// Sends datagrams every 5 ms until `until` says stop; returns each with
/// the instant it was sent.
fn send(port: u16, n: u64) -> Vec<(Instant, Vec<u8>)> {
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let layout = UdpLayout::all_channels();
    let mut sent = Vec::new();
    let mut buf = Vec::new();
    for i in 0..n {
        datagram(&layout, i, &mut buf);
        sock.send_to(&buf, ("127.0.0.1", port)).unwrap();
        sent.push((Instant::now(), buf.clone()));
        std::thread::sleep(Duration::from_millis(5));
    }
    sent
}

fn raw_in(path: &Path) -> (Vec<Vec<u8>>, bool) {
    let mut got = Vec::new();
    let s = scan(path, |m| {
        if m.channel.topic == "insoles/raw" {
            got.push(m.data.to_vec());
        }
    })
    .unwrap();
    (got, s.complete)
}

fn output(mut child: Child) -> (Option<i32>, String, String) {
    let mut out = String::new();
    let mut err = String::new();
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let status = child.wait().unwrap();
    (status.code(), out, err)
}

#[test]
fn sigkill_mid_take_keeps_every_sample_older_than_the_flush_period() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let config = write_config(dir.path(), port);
    let mut child = start(dir.path(), &config, "walk_1", None);
    let sent = send(port, 400);
    child.kill().unwrap(); // SIGKILL
    let killed = Instant::now();
    let _ = child.wait();
    let file = dir.path().join("sessions/day1/walk_1.mcap");
    let (before, complete) = raw_in(&file);
    assert!(!complete, "a killed recorder cannot have finished its file");
    let out = bin()
        .arg("recover")
        .arg(dir.path().join("sessions/day1"))
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["recovered"][0]["take"], "walk_1");
    let (got, complete) = raw_in(&file);
    assert!(complete, "recover finishes the file");
    assert_eq!(got, before, "recovery keeps exactly what was readable");
    // What was kept is what was sent, in order, byte for byte.
    assert!(got.len() <= sent.len());
    for (k, g) in got.iter().enumerate() {
        assert_eq!(g, &sent[k].1, "datagram {k}");
    }
    // Everything sent more than a flush period (and a margin for the
    // writer's wake-up) before the kill is there.
    let margin = Duration::from_millis(FLUSH_MS + 150);
    let old = sent
        .iter()
        .filter(|(at, _)| killed.duration_since(*at) > margin)
        .count();
    assert!(
        got.len() >= old,
        "{} datagrams kept, {old} were older than {margin:?}",
        got.len()
    );
    assert!(old > 300, "{old}");
    let m = manifest(dir.path()).unwrap();
    assert_eq!(m["takes"][0]["status"], "recovered");
    assert!(
        m["takes"][0]["notes"][0]
            .as_str()
            .unwrap()
            .contains("recovered")
    );
    assert_eq!(
        m["takes"][0]["devices"][0]["raw_records"].as_u64().unwrap() as usize,
        got.len()
    );
}

/// `underfoot recover` on the session, its exit status and standard output.
fn recover_cli(session: &Path, extra: &[&str]) -> (bool, String) {
    let out = bin()
        .arg("recover")
        .arg(session)
        .args(extra)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr),
    )
}

/// Whether another process holds the lock of a take's log.
fn lock_is_held(take_file: &Path) -> bool {
    let lock = underfoot_acquisition::lock::take_lock_path(take_file);
    let f = std::fs::File::open(&lock).unwrap();
    match f.try_lock() {
        Ok(()) => false,
        Err(std::fs::TryLockError::WouldBlock) => true,
        Err(std::fs::TryLockError::Error(e)) => panic!("{}: {e}", lock.display()),
    }
}

#[test]
fn recover_leaves_a_live_take_alone_and_recovers_it_once_after_its_recorder_is_killed() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let config = write_config(dir.path(), port);
    let session = dir.path().join("sessions/day1");
    let file = session.join("walk_1.mcap");
    let mut child = start(dir.path(), &config, "walk_1", None);
    let sender = std::thread::spawn(move || send(port, 400));
    std::thread::sleep(Duration::from_millis(800));
    // Another process (the recorder) holds the take's lock.
    assert!(lock_is_held(&file));
    let (ok, json) = recover_cli(&session, &["--json"]);
    assert!(ok, "{json}");
    let report: Value = serde_json::from_str(&json).unwrap();
    assert_eq!(report["recovered"].as_array().unwrap().len(), 0, "{json}");
    assert_eq!(report["skipped"][0]["take"], "walk_1");
    assert_eq!(report["skipped"][0]["reason"], "locked");
    let (ok, text) = recover_cli(&session, &["--take", "walk_1"]);
    assert!(ok, "{text}");
    let pid = child.id();
    assert_eq!(
        text.trim(),
        format!(
            "take walk_1: being recorded (locked by a running recorder (pid {pid})): not touched"
        )
    );
    assert!(!session.join("walk_1.mcap.interrupted").exists());
    assert_eq!(
        manifest(dir.path()).unwrap()["takes"][0]["status"],
        "recording"
    );
    let sent = sender.join().unwrap();
    // Several flush periods: everything sent is on disk before the kill.
    std::thread::sleep(Duration::from_millis(6 * FLUSH_MS));
    child.kill().unwrap(); // SIGKILL
    let _ = child.wait();
    // The kernel dropped the lock with the process; its file stays.
    assert!(underfoot_acquisition::lock::take_lock_path(&file).exists());
    assert!(!lock_is_held(&file));
    let (before, complete) = raw_in(&file);
    assert!(!complete);
    assert_eq!(before.len(), sent.len(), "every datagram was flushed");
    let (ok, json) = recover_cli(&session, &["--json"]);
    assert!(ok, "{json}");
    let report: Value = serde_json::from_str(&json).unwrap();
    assert_eq!(report["recovered"][0]["take"], "walk_1", "{json}");
    assert_eq!(
        report["recovered"][0]["recovery"]["per_topic"]["insoles/raw"],
        sent.len() as u64
    );
    let (got, complete) = raw_in(&file);
    assert!(complete);
    assert_eq!(got, before);
    let m = manifest(dir.path()).unwrap();
    assert_eq!(m["takes"][0]["status"], "recovered");
    assert_eq!(m["takes"][0]["file"], "walk_1.mcap");
    assert!(!underfoot_acquisition::lock::take_lock_path(&file).exists());
    // Exactly once: a second run finds nothing, and named, says why.
    let (ok, text) = recover_cli(&session, &[]);
    assert!(ok, "{text}");
    assert_eq!(
        text.trim(),
        format!("{}: no interrupted take", session.display())
    );
    let (ok, text) = recover_cli(&session, &["--take", "walk_1"]);
    assert!(ok, "{text}");
    assert_eq!(
        text.trim(),
        format!(
            "take walk_1: already recovered: {} holds {} messages, {} no more: not recovered again",
            file.display(),
            scan(&file, |_| {}).unwrap().messages,
            session.join("walk_1.mcap.interrupted").display()
        )
    );
    assert_eq!(raw_in(&file).0, before);
}

#[test]
fn sigterm_finishes_the_take_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let config = write_config(dir.path(), port);
    let child = start(dir.path(), &config, "t1", None);
    let sent = send(port, 100);
    std::thread::sleep(Duration::from_millis(200));
    signal(&child, "-TERM");
    let (code, out, err) = output(child);
    assert_eq!(code, Some(0), "{out}\n{err}");
    // In the manifest's words, not Rust's variant names.
    assert!(
        out.contains("take t1 (complete, stopped by a signal)"),
        "{out}"
    );
    // The subject's numbers as the config wrote them, not widened from f32.
    let m = manifest(dir.path()).unwrap();
    assert_eq!(m["subject"]["height_m"].to_string(), "1.78");
    assert_eq!(m["takes"][0]["subject"]["height_m"].to_string(), "1.78");
    let (got, complete) = raw_in(&dir.path().join("sessions/day1/t1.mcap"));
    assert!(complete);
    let sent: Vec<Vec<u8>> = sent.into_iter().map(|s| s.1).collect();
    assert_eq!(got, sent);
    let m = manifest(dir.path()).unwrap();
    assert_eq!(m["takes"][0]["status"], "complete");
    assert_eq!(m["takes"][0]["devices"][0]["received"], 100);
    assert_eq!(m["takes"][0]["devices"][0]["lost"], 0);
}

#[test]
fn a_recorder_whose_output_pipe_closes_finishes_its_take() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let config = write_config(dir.path(), port);
    let mut child = start(dir.path(), &config, "t1", None);
    // The reader of its output goes away (a `| head` that has had its lines):
    // the take goes on, and SIGTERM still finishes it whole.
    drop(child.stdout.take());
    let sent = send(port, 100);
    std::thread::sleep(Duration::from_millis(200));
    signal(&child, "-TERM");
    let status = child.wait().unwrap();
    // Killed by SIGPIPE it would have no exit code; panicking on its summary,
    // 101.
    assert_eq!(status.code(), Some(0), "{status:?}");
    let (got, complete) = raw_in(&dir.path().join("sessions/day1/t1.mcap"));
    assert!(complete);
    let sent: Vec<Vec<u8>> = sent.into_iter().map(|s| s.1).collect();
    assert_eq!(got, sent);
    assert_eq!(
        manifest(dir.path()).unwrap()["takes"][0]["status"],
        "complete"
    );
}

#[test]
fn a_full_disk_stops_the_take_with_a_clear_error_and_a_readable_file() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let config = write_config(dir.path(), port);
    // A 64 KiB file-size limit, with SIGXFSZ ignored so that writes fail
    // with EFBIG as they do with ENOSPC on a full disk.
    let child = start(
        dir.path(),
        &config,
        "big",
        Some("ulimit -f 64; trap '' XFSZ"),
    );
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let layout = UdpLayout::all_channels();
    let mut buf = Vec::new();
    let t = Instant::now();
    let mut i = 0;
    // Incompressible enough data soon passes 64 KiB; stop once the recorder exits.
    let pid = child.id();
    while t.elapsed() < Duration::from_secs(30)
        && Path::new(&format!("/proc/{pid}/stat")).exists()
        && !std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .unwrap_or_default()
            .contains(") Z")
    {
        datagram(&layout, i, &mut buf);
        sock.send_to(&buf, ("127.0.0.1", port)).unwrap();
        i += 1;
        std::thread::sleep(Duration::from_millis(1));
    }
    let (code, _out, err) = output(child);
    assert_ne!(code, Some(0));
    assert!(
        err.contains("disk is full or the file size limit was reached"),
        "{err}"
    );
    assert!(err.contains("big.mcap"), "{err}");
    let file = dir.path().join("sessions/day1/big.mcap");
    let (got, _) = raw_in(&file);
    assert!(!got.is_empty(), "what was flushed before stays readable");
    let m = manifest(dir.path()).unwrap();
    assert_eq!(m["takes"][0]["status"], "failed");
    assert!(m["takes"][0]["notes"][0].as_str().unwrap().contains("disk"));
}

#[test]
fn a_capture_day_off_a_terminal_takes_commands_on_standard_input() {
    use std::io::{BufRead, BufReader, Write};
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let config = write_config(dir.path(), port);
    // The operator's jump prompt waits at most a second for an END jump that
    // this test does not make.
    let mut text = std::fs::read_to_string(&config).unwrap();
    text.push_str("\n[operator]\nname = \"A. Tester\"\njump_wait_s = 1.0\n");
    std::fs::write(&config, text).unwrap();
    let mut child = bin()
        .args(["session", "--plain", "--config"])
        .arg(&config)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let mut takes = Vec::new();
    for (name, n) in [("walk_1", 60), ("run_1", 40)] {
        writeln!(stdin, "start {name}").unwrap();
        let t = Instant::now();
        while !manifest(dir.path()).is_some_and(|m| {
            m["takes"]
                .as_array()
                .is_some_and(|a| a.iter().any(|x| x["name"] == name))
        }) {
            assert!(
                t.elapsed() < Duration::from_secs(20),
                "take {name} did not start"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_millis(300));
        let sent = send(port, n);
        writeln!(stdin, "stop").unwrap();
        let line = lines.next().unwrap().unwrap();
        let v: Value = serde_json::from_str(&line).unwrap();
        assert_eq!(v["take"], name);
        assert_eq!(v["status"], "complete");
        let (got, complete) = raw_in(&dir.path().join(format!("sessions/day1/{name}.mcap")));
        assert!(complete);
        assert_eq!(got.len(), sent.len());
        takes.push(v);
    }
    writeln!(stdin, "quit").unwrap();
    let status = child.wait().unwrap();
    assert!(status.success());
    let m = manifest(dir.path()).unwrap();
    let names: Vec<&str> = m["takes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["walk_1", "run_1"]);
    assert!(m["config"].as_str().unwrap().contains("A. Tester"));
    // The stop waited for the END jump, then went on without it, and said so.
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(err.contains("END sync jump"), "{err}");
}

#[test]
fn a_session_recorded_from_the_simulators_streams_builds_directly() {
    let dir = tempfile::tempdir().unwrap();
    let (suit, insoles) = (free_port(), free_port());
    let device = |name: &str, kind: &str, port: u16| {
        format!(
            "[[device]]\nname = \"{name}\"\nkind = \"{kind}\"\nport = {port}\naddress = \"127.0.0.1\"\n\n"
        )
    };
    let config = write_session(
        dir.path(),
        "sex = \"M\"\nage_years = 30\narm_span_cm = 178.0\n",
        &(device("suit", "mvn", suit) + &device("insoles", "opengo", insoles)),
    );
    let child = start(dir.path(), &config, "walk_1", None);
    let stream = |kind: &str, port: u16| {
        bin()
            .args(["sim", "stream", kind, "--to"])
            .arg(format!("127.0.0.1:{port}"))
            .args(["--activity", "walk", "--seconds", "3", "--seed", "4"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    };
    let (mut a, mut b) = (stream("mvn", suit), stream("opengo", insoles));
    assert!(a.wait().unwrap().success() && b.wait().unwrap().success());
    std::thread::sleep(Duration::from_millis(500));
    signal(&child, "-INT");
    let (code, out, err) = output(child);
    assert_eq!(code, Some(0), "{out}\n{err}");
    let session = dir.path().join("sessions/day1");
    let before = listing(&session);
    let o = build_session(&session, &dir.path().join("dataset"));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(text.contains("exported walk_1"), "{text}");
    assert!(text.contains("1 takes built"), "{text}");
    // The session is read, never written: the export went to a temporary
    // folder, which is gone, and the dataset names the session it came from.
    assert_eq!(listing(&session), before);
    let info: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("dataset/info.json")).unwrap(),
    )
    .unwrap();
    let canonical = std::fs::canonicalize(&session).unwrap();
    assert_eq!(
        info["raw_input"]["session"].as_str(),
        Some(canonical.to_str().unwrap())
    );
    let exported = std::path::PathBuf::from(info["raw_input"]["path"].as_str().unwrap());
    assert!(!exported.starts_with(&canonical), "{exported:?}");
    assert!(!exported.exists(), "{exported:?}");
    // Built again from the session: the same raw input, nothing rebuilt.
    let o = build_session(&session, &dir.path().join("dataset"));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}");
    assert!(text.contains("0 takes built, 1 unchanged"), "{text}");
}

/// Sends `sig` (`-TERM`, `-INT`) to the recorder, as an operator's `kill` would.
fn signal(child: &std::process::Child, sig: &str) {
    let pid = child.id().to_string();
    assert!(
        Command::new("kill")
            .args([sig, &pid])
            .status()
            .unwrap()
            .success()
    );
}

/// `underfoot build SESSION --out DATASET`.
fn build_session(session: &Path, dataset: &Path) -> std::process::Output {
    bin()
        .arg("build")
        .arg(session)
        .arg("--out")
        .arg(dataset)
        .output()
        .unwrap()
}

/// Every file below `dir` with its length and contents' hash, sorted.
fn listing(dir: &Path) -> Vec<(String, u64, u64)> {
    use std::hash::{Hash, Hasher};
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            let bytes = std::fs::read(&p).unwrap();
            let mut h = std::collections::hash_map::DefaultHasher::new();
            bytes.hash(&mut h);
            let name = p.strip_prefix(dir).unwrap().display().to_string();
            out.push((name, bytes.len() as u64, h.finish()));
        }
    }
    out.sort();
    out
}

/// Runs `record --plain` (5 s asked) on `config` in `dir`, killing it after
/// 10 s; returns its exit code, the time it took and its standard error.
fn record_briefly(
    config: &Path,
    take: &str,
    env: &[(&str, &str)],
) -> (Option<i32>, Duration, String) {
    let mut cmd = bin();
    cmd.args(["record", "--config"])
        .arg(config)
        .args(["--take", take, "--duration", "5s", "--plain"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let t = Instant::now();
    let mut child = cmd.spawn().unwrap();
    while child.try_wait().unwrap().is_none() {
        if t.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let took = t.elapsed();
    let (code, _out, err) = output(child);
    (code, took, err)
}

/// Each early failure of a take ends `record` within 2 s, non-zero, with one
/// line naming the device, port or path and the cause.
#[test]
fn every_early_failure_of_a_take_ends_record_at_once_with_one_clear_line() {
    let opengo = |port: u16| {
        format!(
            "[[device]]\nname = \"insoles\"\nkind = \"opengo\"\nport = {port}\naddress = \"127.0.0.1\"\n"
        )
    };
    let port = free_port();
    let _taken = UdpSocket::bind(("127.0.0.1", port)).unwrap();
    let free = free_port();
    // (what, devices, output dir override, take, env, words the line must hold)
    type Case<'a> = (
        &'a str,
        String,
        Option<&'a str>,
        &'a str,
        Vec<(&'a str, &'a str)>,
        Vec<String>,
    );
    let cases: Vec<Case> = vec![
        (
            "port in use",
            opengo(port),
            None,
            "t1",
            vec![],
            vec![
                "insoles".into(),
                format!("127.0.0.1:{port}"),
                "in use by another program".into(),
            ],
        ),
        (
            "bad take name",
            opengo(free),
            None,
            "../t1",
            vec![],
            vec!["take name `../t1`".into()],
        ),
        (
            "missing serial port",
            "[[device]]\nname = \"tracker\"\nkind = \"xbus\"\npath = \"/dev/underfoot-no-such-tty\"\n".into(),
            None,
            "t1",
            vec![],
            vec!["tracker".into(), "/dev/underfoot-no-such-tty".into()],
        ),
        (
            "no BlueZ",
            "[[device]]\nname = \"left\"\nkind = \"ble\"\n".into(),
            None,
            "t1",
            // No system bus at this address, whatever the machine runs.
            vec![("DBUS_SYSTEM_BUS_ADDRESS", "unix:path=/nonexistent/underfoot-bus")],
            vec!["left".into(), "D-Bus system bus".into()],
        ),
        (
            "unwritable output folder",
            opengo(free),
            Some("blocker/day1"),
            "t1",
            vec![],
            vec!["blocker/day1".into()],
        ),
    ];
    for (what, devices, out_dir, take, env, words) in cases {
        let dir = tempfile::tempdir().unwrap();
        let config = write_session(dir.path(), "", &devices);
        if let Some(out) = out_dir {
            // A file where the output folder's parent should be.
            std::fs::write(dir.path().join("blocker"), "not a folder").unwrap();
            let text = std::fs::read_to_string(&config)
                .unwrap()
                .replace("sessions/day1", out);
            std::fs::write(&config, text).unwrap();
        }
        let (code, took, err) = record_briefly(&config, take, &env);
        assert!(
            took < Duration::from_secs(2),
            "{what}: took {took:?}\n{err}"
        );
        assert_eq!(code, Some(1), "{what}: {err}");
        let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
        assert_eq!(lines.len(), 1, "{what}: {err}");
        for w in &words {
            assert!(
                lines[0].contains(w.as_str()),
                "{what}: `{w}` not in {}",
                lines[0]
            );
        }
    }
}

#[test]
fn an_existing_take_name_or_an_unsavable_manifest_ends_record_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let config = write_config(dir.path(), free_port());
    let mut cmd = bin();
    let o = cmd
        .args(["record", "--config"])
        .arg(&config)
        .args(["--take", "walk_1", "--duration", "200ms", "--plain"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (code, took, err) = record_briefly(&config, "walk_1", &[]);
    assert!(took < Duration::from_secs(2), "took {took:?}\n{err}");
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("take `walk_1` is already in") && err.contains("session.json"),
        "{err}"
    );
    // The manifest's atomic save writes this first: a folder in its way.
    std::fs::create_dir(dir.path().join("sessions/day1/.session.json.tmp")).unwrap();
    let (code, took, err) = record_briefly(&config, "walk_2", &[]);
    assert!(took < Duration::from_secs(2), "took {took:?}\n{err}");
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("session.json"), "{err}");
}
