//! `recover` never touches a live take and recovers a dead one exactly once:
//! a take being recorded (its recorder holds `<take>.mcap.lock`) is skipped
//! however `recover` is asked and ends `complete` with every message; a
//! second run does nothing; whatever a crash left halfway through a
//! recovery (or an older `recover` that replaced a live take's log) is
//! resolved to the fuller file.

use std::collections::BTreeMap;
use std::net::UdpSocket;
use std::path::Path;
use std::thread;
use std::time::Duration;

use tokio::sync::watch;
use underfoot_acquisition::SessionConfig;
use underfoot_acquisition::config::Compression;
use underfoot_acquisition::error::AcqError;
use underfoot_acquisition::lock::{TakeLock, take_lock_path};
use underfoot_acquisition::manifest::{Manifest, TakeStatus};
use underfoot_acquisition::rawlog::{
    ChannelSpec, LogOptions, RawLog, Times, interrupted_path, partial_path, recover,
    recovering_path, scan,
};
use underfoot_acquisition::recorder::Recorder;
use underfoot_acquisition::recover::{SkipReason, recover_session};
use underfoot_acquisition::status::LiveStatus;
use underfoot_drivers::opengo::{UdpLayout, UdpSample};

use crate::record::{loopback_socket, runtime};

/// A recorder of a session in `dir` whose one device, OpenGo insoles,
/// listens on a loopback socket bound here and handed over; and its port.
fn recorder(dir: &Path) -> (Recorder, u16) {
    let (socket, port) = loopback_socket();
    let (cfg, text) = config(dir, port);
    let mut rec = Recorder::open(cfg, text).unwrap();
    rec.set_udp_socket("insoles", socket);
    (rec, port)
}

fn config(dir: &Path, port: u16) -> (SessionConfig, String) {
    let text = format!(
        "[subject]\nid = \"S1\"\nweight_kg = 72.5\nheight_m = 1.78\nshoe_length_cm = 27.0\ninsole_size = 7\n\n[output]\ndir = \"{}\"\nflush_ms = 100\n\n[[device]]\nname = \"insoles\"\nkind = \"opengo\"\nport = {port}\naddress = \"127.0.0.1\"\n",
        dir.display()
    );
    (SessionConfig::parse(&text, "test.toml").unwrap(), text)
}

/// Raw messages (`<device>/raw`) in a log, and whether it is finished.
fn raw_messages(path: &Path) -> (Vec<Vec<u8>>, bool) {
    let mut out = Vec::new();
    let s = scan(path, |m| {
        if m.channel.topic.ends_with("/raw") {
            out.push(m.data.to_vec());
        }
    })
    .unwrap();
    (out, s.complete)
}

fn messages(path: &Path) -> u64 {
    scan(path, |_| {}).unwrap().messages
}

#[test]
fn a_take_being_recorded_is_skipped_by_recover_and_ends_complete_with_all_its_messages() {
    let dir = tempfile::tempdir().unwrap();
    let (mut rec, port) = recorder(dir.path());
    let (stop_tx, stop_rx) = watch::channel(false);
    let (status_tx, _status_rx) = watch::channel(LiveStatus::idle("s"));
    let session = dir.path().to_path_buf();
    const SENT: u64 = 300;
    let sender = thread::spawn(move || {
        thread::sleep(Duration::from_millis(300));
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        let layout = UdpLayout::all_channels();
        let mut buf = Vec::new();
        let mut reports = Vec::new();
        for i in 0..SENT {
            let mut s = UdpSample::missing();
            s.time_s = i as f64 / 100.0;
            s.left.total_force_n = i as f32;
            layout.write_datagram(&s, &mut buf);
            sock.send_to(&buf, ("127.0.0.1", port)).unwrap();
            thread::sleep(Duration::from_millis(5));
            if i == SENT / 2 {
                // Mid-take, asked both ways: every take, and this one by name.
                reports.push(recover_session(&session, None).unwrap());
                reports.push(recover_session(&session, Some("live")).unwrap());
                let file = session.join("live.mcap");
                assert!(!interrupted_path(&file).exists());
                assert!(!recovering_path(&file).exists());
                let m = Manifest::load(&session).unwrap();
                assert_eq!(m.take("live").unwrap().status, TakeStatus::Recording);
            }
        }
        // Let the last datagrams reach the log before stopping.
        thread::sleep(Duration::from_millis(300));
        stop_tx.send(true).unwrap();
        reports
    });
    let (outcome, _) = runtime()
        .block_on(rec.record_take("live", None, stop_rx, status_tx))
        .unwrap();
    let reports = sender.join().unwrap();
    for r in &reports {
        assert!(r.recovered.is_empty(), "{r:?}");
        assert_eq!(r.skipped.len(), 1, "{r:?}");
        let s = &r.skipped[0];
        assert_eq!(s.take, "live");
        assert_eq!(s.reason, SkipReason::Locked);
        assert!(
            s.message
                .starts_with("being recorded (locked by a running recorder (pid ")
                && s.message.ends_with("): not touched"),
            "{}",
            s.message
        );
    }
    let file = dir.path().join("live.mcap");
    assert_eq!(outcome.entry.status, TakeStatus::Complete);
    assert_eq!(outcome.file, file);
    let (raw, complete) = raw_messages(&file);
    assert!(complete);
    assert_eq!(raw.len() as u64, SENT, "every datagram is in the log");
    let m = Manifest::load(dir.path()).unwrap();
    let t = m.take("live").unwrap();
    assert_eq!(t.status, TakeStatus::Complete);
    assert_eq!(t.file, "live.mcap");
    assert_eq!(t.devices[0].received, SENT);
    assert_eq!(t.devices[0].raw_records, SENT);
    assert!(t.notes.is_empty(), "{:?}", t.notes);
    assert!(!interrupted_path(&file).exists());
    // The lock went with the take, and the finished take is not recovered.
    assert!(!take_lock_path(&file).exists());
    let after = recover_session(dir.path(), None).unwrap();
    assert!(after.recovered.is_empty() && after.skipped.is_empty());
    let named = recover_session(dir.path(), Some("live")).unwrap();
    assert_eq!(named.skipped[0].reason, SkipReason::Complete);
    assert_eq!(raw_messages(&file).0.len() as u64, SENT);
}

#[test]
fn the_recorder_refuses_a_take_whose_lock_is_held() {
    let dir = tempfile::tempdir().unwrap();
    let (mut rec, _) = recorder(dir.path());
    let file = dir.path().join("t1.mcap");
    let held = TakeLock::try_acquire("t1", &file, "recover (pid 4242)").unwrap();
    let (_stop_tx, stop_rx) = watch::channel(false);
    let (status_tx, _status_rx) = watch::channel(LiveStatus::idle("s"));
    let e = runtime()
        .block_on(rec.record_take("t1", Some(Duration::from_secs(2)), stop_rx, status_tx))
        .unwrap_err();
    match &e {
        AcqError::TakeLocked { take, lock, holder } => {
            assert_eq!(take, "t1");
            assert_eq!(lock, &dir.path().join("t1.mcap.lock"));
            assert_eq!(holder.as_deref(), Some("recover (pid 4242)"));
        }
        other => panic!("expected TakeLocked, got {other:?}"),
    }
    assert_eq!(
        e.to_string(),
        format!(
            "take `t1` is locked by recover (pid 4242) ({}): it is being recorded or recovered",
            dir.path().join("t1.mcap.lock").display()
        )
    );
    // Nothing was started: no log, no entry.
    assert!(!file.exists());
    assert!(
        Manifest::load(dir.path()).map_or(true, |m| m.take("t1").is_none()),
        "the refused take is not in the manifest"
    );
    // Once the lock is free, the same name records.
    drop(held);
    let (_stop_tx, stop_rx) = watch::channel(false);
    let (status_tx, _status_rx) = watch::channel(LiveStatus::idle("s"));
    let (outcome, _) = runtime()
        .block_on(rec.record_take("t1", Some(Duration::from_millis(300)), stop_rx, status_tx))
        .unwrap();
    assert_eq!(outcome.entry.status, TakeStatus::Complete);
}

#[test]
fn a_take_whose_log_another_program_replaced_does_not_end_complete() {
    let dir = tempfile::tempdir().unwrap();
    let (mut rec, port) = recorder(dir.path());
    let (stop_tx, stop_rx) = watch::channel(false);
    let (status_tx, _status_rx) = watch::channel(LiveStatus::idle("s"));
    let file = dir.path().join("live.mcap");
    let moved = dir.path().join("live.mcap.moved");
    let (f, m) = (file.clone(), moved.clone());
    const SENT: u64 = 100;
    let sender = thread::spawn(move || {
        thread::sleep(Duration::from_millis(300));
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        let layout = UdpLayout::all_channels();
        let mut buf = Vec::new();
        for i in 0..SENT {
            let mut s = UdpSample::missing();
            s.time_s = i as f64 / 100.0;
            layout.write_datagram(&s, &mut buf);
            sock.send_to(&buf, ("127.0.0.1", port)).unwrap();
            thread::sleep(Duration::from_millis(5));
            if i == SENT / 2 {
                // What a program ignoring the lock (an older `recover`) does.
                std::fs::rename(&f, &m).unwrap();
                std::fs::write(&f, b"someone else's file").unwrap();
            }
        }
        thread::sleep(Duration::from_millis(300));
        stop_tx.send(true).unwrap();
    });
    let (outcome, reason) = runtime()
        .block_on(rec.record_take("live", None, stop_rx, status_tx))
        .unwrap();
    sender.join().unwrap();
    assert_eq!(reason, underfoot_acquisition::recorder::StopReason::Error);
    assert_eq!(outcome.entry.status, TakeStatus::Failed);
    let e = outcome.error.unwrap().to_string();
    assert!(e.contains("moved or replaced by another program"), "{e}");
    let t = take_entry_of(dir.path(), "live");
    assert_eq!(t.status, TakeStatus::Failed);
    assert!(
        t.notes.iter().any(|n| n.contains("moved or replaced")),
        "{:?}",
        t.notes
    );
    // The recorder's data went on into the file that was moved, whole.
    let (raw, complete) = raw_messages(&moved);
    assert!(complete);
    assert_eq!(raw.len() as u64, SENT);
    assert_eq!(std::fs::read(&file).unwrap(), b"someone else's file");
}

fn take_entry_of(dir: &Path, name: &str) -> underfoot_acquisition::manifest::TakeEntry {
    Manifest::load(dir).unwrap().take(name).unwrap().clone()
}

fn spec(name: &str) -> ChannelSpec {
    ChannelSpec {
        device: name.into(),
        kind: "opengo".into(),
        raw_encoding: "opengo-udp-text".into(),
        schema_name: "underfoot.Test".into(),
        schema_json: r#"{"type":"object"}"#.into(),
        metadata: BTreeMap::new(),
    }
}

/// A log of `n` raw messages on device `insoles`, flushed every 100;
/// `finish` false is a crash (what followed the last flush is lost).
fn write_log(path: &Path, n: u64, finish: bool) {
    let opts = LogOptions {
        compression: Compression::Zstd,
        chunk_bytes: 1 << 20,
        flush_period: Duration::from_secs(3600),
    };
    let meta = BTreeMap::from([("take".to_string(), "t1".to_string())]);
    let mut log = RawLog::create(path, opts, &[spec("insoles")], meta).unwrap();
    for i in 0..n {
        let t = Times {
            log_ns: 1_700_000_000_000_000_000 + i * 1_000_000,
            publish_ns: i * 10_000_000,
        };
        let bytes: Vec<u8> = (0..(i % 37 + 1)).map(|k| (i * 31 + k * 7) as u8).collect();
        log.write_raw(0, t, &bytes).unwrap();
        if (i + 1) % 100 == 0 {
            log.flush().unwrap();
        }
    }
    if finish {
        log.finish().unwrap();
    } else {
        std::mem::forget(log);
    }
}

/// A session whose manifest lists take `t1` (`t1.mcap`) with `status`.
fn session(dir: &Path, status: &str) {
    let text = format!(
        r#"{{"format":"underfoot-session/1","subject":{{"id":"S1"}},"config":"","takes":[{{"name":"t1","file":"t1.mcap","start_utc":"2026-12-19T10:00:00.000Z","stop_utc":null,"status":"{status}","devices":[{{"name":"insoles","kind":"opengo","received":0,"lost":0,"malformed":0,"gaps":[]}}]}}]}}"#
    );
    std::fs::write(dir.join("session.json"), text).unwrap();
}

fn take_entry(dir: &Path) -> underfoot_acquisition::manifest::TakeEntry {
    take_entry_of(dir, "t1")
}

#[test]
fn a_dead_take_is_recovered_once_and_a_second_run_leaves_it_alone() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("t1.mcap");
    write_log(&file, 1050, false);
    session(dir.path(), "recording");
    let (torn, complete) = raw_messages(&file);
    assert!(!complete);
    assert_eq!(torn.len(), 1000, "ten flushes of 100 are on disk");
    let first = recover_session(dir.path(), None).unwrap();
    assert_eq!(first.recovered.len(), 1);
    assert!(first.skipped.is_empty());
    let r = &first.recovered[0];
    assert_eq!(r.take, "t1");
    assert_eq!(r.recovery.scan.messages, 1000);
    assert!(r.resolved.is_empty(), "{:?}", r.resolved);
    assert_eq!(
        r.recovery.original.as_deref(),
        Some(interrupted_path(&file).as_path())
    );
    let (kept, complete) = raw_messages(&file);
    assert!(complete);
    assert_eq!(kept, torn);
    let t = take_entry(dir.path());
    assert_eq!(t.status, TakeStatus::Recovered);
    assert_eq!(t.devices[0].raw_records, 1000);
    assert_eq!(t.notes.len(), 1);
    assert!(!take_lock_path(&file).exists());
    let log_bytes = std::fs::read(&file).unwrap();
    let original_bytes = std::fs::read(interrupted_path(&file)).unwrap();
    let manifest_bytes = std::fs::read(dir.path().join("session.json")).unwrap();

    // Again, as a habit would: nothing to do, nothing said.
    let again = recover_session(dir.path(), None).unwrap();
    assert!(again.recovered.is_empty() && again.skipped.is_empty());
    // Named: told, not done.
    let named = recover_session(dir.path(), Some("t1")).unwrap();
    assert!(named.recovered.is_empty());
    assert_eq!(named.skipped.len(), 1);
    assert_eq!(named.skipped[0].reason, SkipReason::AlreadyRecovered);
    assert!(
        named.skipped[0].message.starts_with("already recovered: "),
        "{}",
        named.skipped[0].message
    );
    assert_eq!(std::fs::read(&file).unwrap(), log_bytes);
    assert_eq!(
        std::fs::read(interrupted_path(&file)).unwrap(),
        original_bytes
    );
    assert_eq!(
        std::fs::read(dir.path().join("session.json")).unwrap(),
        manifest_bytes
    );
}

#[test]
fn a_recovery_that_crashed_before_its_manifest_save_is_finished_not_redone() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("t1.mcap");
    write_log(&file, 750, false);
    session(dir.path(), "recording");
    // The files of a recovery, then the crash: the manifest still says
    // `recording`.
    let r = recover(&file, Compression::Zstd).unwrap();
    assert_eq!(r.scan.messages, 700);
    let log_bytes = std::fs::read(&file).unwrap();
    assert_eq!(take_entry(dir.path()).status, TakeStatus::Recording);

    let report = recover_session(dir.path(), None).unwrap();
    assert_eq!(report.recovered.len(), 1, "{report:?}");
    let done = &report.recovered[0];
    assert_eq!(done.recovery.scan.messages, 700);
    assert_eq!(done.resolved.len(), 1, "{:?}", done.resolved);
    assert!(
        done.resolved[0].contains("was already recovered from")
            && done.resolved[0].contains("(700 messages)")
            && done.resolved[0].contains("it now says `recovered`"),
        "{}",
        done.resolved[0]
    );
    // Not rewritten: the same bytes, the original beside them.
    assert_eq!(std::fs::read(&file).unwrap(), log_bytes);
    assert_eq!(messages(&interrupted_path(&file)), 700);
    let t = take_entry(dir.path());
    assert_eq!(t.status, TakeStatus::Recovered);
    assert_eq!(t.devices[0].raw_records, 700);
    // And once only.
    let again = recover_session(dir.path(), None).unwrap();
    assert!(again.recovered.is_empty() && again.skipped.is_empty());
}

#[test]
fn a_recovery_that_crashed_between_its_renames_is_redone_from_the_original() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("t1.mcap");
    write_log(&file, 520, false);
    session(dir.path(), "recording");
    let (torn, _) = raw_messages(&file);
    assert_eq!(torn.len(), 500);
    // Where the file system has no hard links the original is renamed:
    // a crash then leaves no log, the original and half a copy.
    std::fs::rename(&file, interrupted_path(&file)).unwrap();
    std::fs::write(recovering_path(&file), b"\x89MCAP0\r\n half a copy").unwrap();

    let report = recover_session(dir.path(), None).unwrap();
    assert_eq!(report.recovered.len(), 1, "{report:?}");
    let done = &report.recovered[0];
    assert_eq!(done.resolved.len(), 2, "{:?}", done.resolved);
    assert!(
        done.resolved[0].starts_with("removed ") && done.resolved[0].contains("t1.mcap.recovering"),
        "{}",
        done.resolved[0]
    );
    assert!(
        done.resolved[1].contains("is missing: recovered again from")
            && done.resolved[1].contains("(500 messages)"),
        "{}",
        done.resolved[1]
    );
    let (kept, complete) = raw_messages(&file);
    assert!(complete);
    assert_eq!(kept, torn);
    assert!(!recovering_path(&file).exists());
    assert_eq!(raw_messages(&interrupted_path(&file)).0, torn);
    let t = take_entry(dir.path());
    assert_eq!(t.status, TakeStatus::Recovered);
    assert_eq!(t.devices[0].raw_records, 500);
}

#[test]
fn a_copy_left_before_the_original_was_kept_is_discarded_and_the_take_recovered() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("t1.mcap");
    write_log(&file, 330, false);
    session(dir.path(), "recording");
    std::fs::write(recovering_path(&file), b"\x89MCAP0\r\n half a copy").unwrap();
    let report = recover_session(dir.path(), None).unwrap();
    let done = &report.recovered[0];
    assert_eq!(done.recovery.scan.messages, 300);
    assert_eq!(done.resolved.len(), 1, "{:?}", done.resolved);
    assert!(done.resolved[0].starts_with("removed "));
    assert!(raw_messages(&file).1);
    assert_eq!(messages(&interrupted_path(&file)), 300);
    assert_eq!(take_entry(dir.path()).status, TakeStatus::Recovered);
}

#[test]
fn a_log_shorter_than_the_interrupted_file_beside_it_is_resolved_to_the_fuller() {
    // What an older `recover` left when run during a take: the log replaced
    // by a truncated copy, and the recorder's finished file, with every
    // message, renamed `.interrupted` under it; the manifest says complete.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("t1.mcap");
    write_log(&interrupted_path(&file), 8117, true);
    write_log(&file, 3382, true);
    session(dir.path(), "complete");
    let (full, _) = raw_messages(&interrupted_path(&file));

    let report = recover_session(dir.path(), None).unwrap();
    assert_eq!(report.recovered.len(), 1, "{report:?}");
    let done = &report.recovered[0];
    assert_eq!(done.recovery.scan.messages, 8117);
    assert_eq!(done.resolved.len(), 1);
    assert!(
        done.resolved[0].contains("holds 8117 messages")
            && done.resolved[0].contains("only 3382 messages")
            && done.resolved[0].contains("it is the take's log again")
            && done.resolved[0].contains("t1.mcap.partial"),
        "{}",
        done.resolved[0]
    );
    let (kept, complete) = raw_messages(&file);
    assert!(complete);
    assert_eq!(kept, full);
    assert!(!interrupted_path(&file).exists());
    assert_eq!(messages(&partial_path(&file)), 3382);
    let t = take_entry(dir.path());
    // Its recorder finished it: it stays complete, with the right count.
    assert_eq!(t.status, TakeStatus::Complete);
    assert_eq!(t.devices[0].raw_records, 8117);
    let again = recover_session(dir.path(), Some("t1")).unwrap();
    assert_eq!(again.skipped[0].reason, SkipReason::Complete);
    assert!(again.recovered.is_empty());
}

#[test]
fn a_named_take_that_is_complete_or_missing_is_told_not_touched() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("t1.mcap");
    write_log(&file, 200, true);
    session(dir.path(), "complete");
    let bytes = std::fs::read(&file).unwrap();
    let r = recover_session(dir.path(), Some("t1")).unwrap();
    assert_eq!(r.skipped[0].reason, SkipReason::Complete);
    assert_eq!(
        r.skipped[0].message,
        "finished by its recorder: nothing to recover"
    );
    assert_eq!(std::fs::read(&file).unwrap(), bytes);
    assert!(!interrupted_path(&file).exists());
    let e = recover_session(dir.path(), Some("t9")).unwrap_err();
    assert!(e.to_string().contains("take `t9` is not in"), "{e}");
}
