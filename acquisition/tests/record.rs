//! A take recorded from the simulator's emitters on loopback: one suit (MVN
//! UDP), an insole pair (OpenGo UDP), a BLE insole through the simulated
//! link, an Xbus tracker on a pseudo-terminal. Nothing is lost, every byte
//! sent is in the log, the manifest says so, and a stalled emitter leaves a
//! gap.

use std::net::{SocketAddr, UdpSocket};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::Duration;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tokio::sync::watch;
use underfoot_acquisition::SessionConfig;
use underfoot_acquisition::export::{ExportOptions, export_take};
use underfoot_acquisition::manifest::{Manifest, TakeStatus};
use underfoot_acquisition::rawlog::scan;
use underfoot_acquisition::recorder::{Recorder, StopReason};
use underfoot_acquisition::status::LiveStatus;
use underfoot_dataset::build::{BuildOptions, Outcome, build};
use underfoot_dataset::vgrf::vgrf;
use underfoot_drivers::Side;
use underfoot_sim::stream::ble::{SimBleConfig, SimBleTransport, take_samples};
use underfoot_sim::stream::xbus::{MtiConfig, MtiEmitter, PtyPair};
use underfoot_sim::stream::{MvnEmitterConfig, OpenGoEmitterConfig, emit_mvn, emit_opengo};
use underfoot_sim::{Activity, Take, TakeConfig, random_subject};
use underfoot_sync::{SyncOptions, open_take, read_take, sync_take};

pub fn take(seconds: f64, seed: u64) -> Take {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let subject = random_subject(&mut rng, "S1");
    Take::new(
        &subject,
        "walk_1",
        &TakeConfig::new(Activity::Walk, seconds),
        seed,
    )
}

/// A UDP socket on loopback, any free port, and that port: handed to the
/// recorder as it is ([`Recorder::set_udp_socket`]), so that no other
/// program can take the port between its choice and the take.
pub fn loopback_socket() -> (UdpSocket, u16) {
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = socket.local_addr().unwrap().port();
    (socket, port)
}

fn config(dir: &Path, take: &Take, devices: &str) -> SessionConfig {
    let s = &take.subject.subject;
    // The subject's optional keys, only those known (the config refuses an
    // empty sex).
    let known: String = [
        s.sex.map(|x| format!("sex = \"{}\"\n", x.code())),
        s.age_years.map(|a| format!("age_years = {a}\n")),
        s.arm_span_cm.map(|a| format!("arm_span_cm = {a}\n")),
    ]
    .into_iter()
    .flatten()
    .collect();
    let text = format!(
        r#"
[subject]
id = "{}"
weight_kg = {}
height_m = {}
shoe_length_cm = {}
insole_size = {}
{known}
[output]
dir = "{}"
flush_ms = 100
{devices}
"#,
        s.id,
        s.weight_kg,
        s.height_cm / 100.0,
        s.shoe_length_cm,
        s.insole_size,
        dir.display()
    );
    SessionConfig::parse(&text, "test.toml").unwrap()
}

/// The runtime each test's take records on.
pub fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

/// Raw messages per topic in a take's log.
fn raw_counts(path: &Path) -> std::collections::BTreeMap<String, u64> {
    let mut n = std::collections::BTreeMap::new();
    scan(path, |m| {
        *n.entry(m.channel.topic.clone()).or_insert(0) += 1
    })
    .unwrap();
    n
}

#[test]
fn four_devices_lose_nothing_every_byte_is_logged_and_the_take_exports_syncs_and_builds() {
    let take = take(4.0, 7);
    let seconds = take.duration_s();
    let dir = tempfile::tempdir().unwrap();
    let ((mvn_socket, mvn_port), (og_socket, og_port)) = (loopback_socket(), loopback_socket());
    let pty = PtyPair::open().unwrap();
    let devices = format!(
        r#"
[[device]]
name = "suit"
kind = "mvn"
transport = "udp"
port = {mvn_port}
address = "127.0.0.1"

[[device]]
name = "insoles"
kind = "opengo"
port = {og_port}
address = "127.0.0.1"

[[device]]
name = "left_ble"
kind = "ble"

[[device]]
name = "pelvis"
kind = "xbus"
path = "{}"
"#,
        pty.slave_path()
    );
    let cfg = config(dir.path(), &take, &devices);
    let mut rec = Recorder::open(cfg, devices.clone()).unwrap();
    rec.set_udp_socket("suit", mvn_socket);
    rec.set_udp_socket("insoles", og_socket);
    let ble_take = take_samples(&take, Side::Left);
    let ble_played = Arc::new(std::sync::Mutex::new(None));
    let played = ble_played.clone();
    let setter = ble_played.clone();
    rec.set_ble_transport(
        "left_ble",
        Box::new(move || {
            let t = SimBleTransport::new(ble_take.clone(), Side::Left, &SimBleConfig::default());
            *setter.lock().unwrap() = Some(t.report_handle());
            Box::new(t)
        }),
    );
    // The tracker answers the configuration, then streams in real time.
    let mti_take = self::take(4.0, 7);
    let mut pty = pty;
    let mti = thread::spawn(move || {
        let cfg = MtiConfig {
            duration_s: Some(seconds),
            wall_limit: Some(Duration::from_secs_f64(seconds + 20.0)),
            ..MtiConfig::default()
        };
        let r = MtiEmitter::new(mti_take, cfg).run_pty(&mut pty);
        (r, pty)
    });
    let stop = Arc::new(AtomicBool::new(false));
    let (suit_take, og_take) = (self::take(4.0, 7), self::take(4.0, 7));
    let (s1, s2) = (stop.clone(), stop.clone());
    let suit = thread::spawn(move || {
        thread::sleep(Duration::from_millis(400));
        let to: SocketAddr = format!("127.0.0.1:{mvn_port}").parse().unwrap();
        emit_mvn(&suit_take, &MvnEmitterConfig::new(to), &s1).unwrap()
    });
    let insoles = thread::spawn(move || {
        thread::sleep(Duration::from_millis(400));
        let to: SocketAddr = format!("127.0.0.1:{og_port}").parse().unwrap();
        emit_opengo(&og_take, &OpenGoEmitterConfig::new(to), &s2).unwrap()
    });
    let (stop_tx, stop_rx) = watch::channel(false);
    let (status_tx, status_rx) = watch::channel(LiveStatus::idle("s"));
    // The take ends half a second after every device has sent its last.
    let watcher = thread::spawn(move || {
        let suit = suit.join().unwrap();
        let insoles = insoles.join().unwrap();
        let (mti, pty) = mti.join().unwrap();
        let ble_done = || {
            played
                .lock()
                .unwrap()
                .as_ref()
                .is_some_and(|h| h.report().finished)
        };
        for _ in 0..200 {
            if ble_done() {
                break;
            }
            thread::sleep(Duration::from_millis(50));
        }
        thread::sleep(Duration::from_millis(500));
        stop_tx.send(true).unwrap();
        (suit, insoles, mti.unwrap(), pty)
    });
    let (outcome, reason) = runtime()
        .block_on(rec.record_take(
            "walk_1",
            Some(Duration::from_secs_f64(seconds + 30.0)),
            stop_rx,
            status_tx,
        ))
        .unwrap();
    stop.store(true, Ordering::Relaxed);
    let (suit, insoles, mti, _pty) = watcher.join().unwrap();
    assert_eq!(reason, StopReason::Requested);
    assert!(outcome.error.is_none(), "{:?}", outcome.error);
    let e = &outcome.entry;
    assert_eq!(e.status, TakeStatus::Complete);
    // The app's export skips a time stamp now and then (the simulator plays
    // that as a real app does): those rows never left the sender, and only
    // they count as lost.
    let export = self::take(4.0, 7).opengo();
    let (t0, t1) = (export.time_s[0], *export.time_s.last().unwrap());
    let skipped = ((t1 - t0) * 100.0).round() as u64 + 1 - export.rows() as u64;
    for d in &e.devices {
        let expected = if d.name == "insoles" { skipped } else { 0 };
        assert_eq!((d.lost, d.malformed), (expected, 0), "{d:?}");
    }
    // Every datagram, notification and frame sent is a raw record.
    let n = raw_counts(&outcome.file);
    assert_eq!(n["suit/raw"], suit.datagrams, "{n:?}");
    assert_eq!(n["insoles/raw"], insoles.datagrams, "{n:?}");
    assert_eq!(n["pelvis/raw"], mti.samples_sent, "{n:?}");
    let ble = ble_played.lock().unwrap().as_ref().unwrap().report();
    assert_eq!(n["left_ble/raw"], ble.played, "{n:?}");
    assert_eq!(n["insoles/samples"], insoles.datagrams);
    // An insole datagram's publish time is its own time stamp, as the app sent it.
    let mut publish_s = Vec::new();
    scan(&outcome.file, |m| {
        if m.channel.topic == "insoles/raw" {
            publish_s.push(m.publish_time_ns as f64 / 1e9);
        }
    })
    .unwrap();
    let sent_s = &self::take(4.0, 7).opengo().time_s;
    assert_eq!(publish_s.len(), sent_s.len());
    for (p, t) in publish_s.iter().zip(sent_s) {
        assert!((p - t).abs() < 1e-6, "{p} vs {t}");
    }
    // The manifest on disk is the outcome's.
    let m = Manifest::load(dir.path()).unwrap();
    assert_eq!(m.take("walk_1").unwrap(), e);
    // The live status saw the devices, and the start and end jumps were
    // seen by each whole-body device and confirmed.
    let last = status_rx.borrow().clone();
    assert_eq!(last.devices.len(), 4);
    for d in ["suit", "insoles", "pelvis"] {
        let n = e.jumps.iter().filter(|j| j.device == d).count();
        assert_eq!(n, 2, "{d}: {:?}", e.jumps);
    }
    assert_eq!(last.jumps_confirmed.len(), 2, "{:?}", e.jumps);

    // The exported take syncs, and its vGRFs match the simulator's truth as
    // closely as the same pipeline does on the simulator's own files.
    let raw = dir.path().join("raw");
    let x = export_take(dir.path(), "walk_1", &raw, &ExportOptions::default()).unwrap();
    assert_eq!(x.suit_frames_missing, 0);
    assert_eq!(x.insole_devices, vec!["insoles".to_string()]);
    let (motion, insoles) = open_take(&x.mvnx, &x.opengo).unwrap();
    let truth = self::take(4.0, 7);
    let recorded = vgrf_error(&truth, &motion, &insoles);
    let (mvnx, text) = truth.file_bytes().unwrap();
    let (m2, i2) = read_take(&mvnx[..], "sim.mvnx", &text[..], "sim.txt").unwrap();
    let direct = vgrf_error(&truth, &m2, &i2);
    println!(
        "per-foot vGRF RMSE against the truth: recorded {recorded:.4} BW, files {direct:.4} BW"
    );
    assert!(recorded < 0.05, "{recorded}");
    assert!(
        recorded <= direct * 1.1 + 0.002,
        "recorded {recorded}, files {direct}"
    );
    // And it builds into a dataset like any vendor export: the 4 s of
    // walking, trimmed of the jumps, at 100 Hz.
    let reports = build(
        &raw,
        &dir.path().join("dataset"),
        &BuildOptions::default(),
        &mut |_, _, _| {},
    )
    .unwrap();
    assert_eq!(reports.len(), 1);
    assert!(
        matches!(reports[0].outcome, Outcome::Built { frames } if frames >= 380),
        "{:?}",
        reports[0].outcome
    );
}

/// RMSE of the per-foot total vGRF (body weights) of a synchronised take
/// against the simulator's truth, over frames where both insoles have data.
fn vgrf_error(
    take: &Take,
    motion: &underfoot_sync::MotionTrack,
    insoles: &[underfoot_sync::InsoleTrack; 2],
) -> f64 {
    let r = sync_take(
        "walk_1",
        motion,
        [&insoles[0], &insoles[1]],
        &SyncOptions::default(),
    )
    .unwrap();
    let truth = take.truth_frames();
    let s = &take.subject.subject;
    let a = &r.take;
    let (mut sum, mut n) = (0.0, 0);
    for k in 0..a.frames() {
        let Some(t) = truth.get((a.time_s[k] * 100.0).round() as usize) else {
            continue;
        };
        for side in 0..2 {
            let ins = &a.insoles[side];
            if !ins.present[k] {
                continue;
            }
            let v = vgrf(&ins.pressure_n_cm2[k], s.insole_size, s.weight_kg).unwrap();
            let total: f32 = v.iter().filter(|x| x.is_finite()).sum();
            sum += f64::from(total - t.force_bw[side]).powi(2);
            n += 1;
        }
    }
    (sum / n as f64).sqrt()
}

#[test]
fn a_device_silent_for_two_seconds_is_reported_within_one_and_leaves_a_gap() {
    use underfoot_drivers::opengo::{UdpLayout, UdpSample};
    let take = take(4.0, 7);
    let dir = tempfile::tempdir().unwrap();
    let (socket, port) = loopback_socket();
    let devices = format!(
        "[[device]]\nname = \"insoles\"\nkind = \"opengo\"\nport = {port}\naddress = \"127.0.0.1\"\n"
    );
    let cfg = config(dir.path(), &take, &devices);
    let mut rec = Recorder::open(cfg, devices).unwrap();
    rec.set_udp_socket("insoles", socket);
    let (stop_tx, stop_rx) = watch::channel(false);
    let (status_tx, mut status_rx) = watch::channel(LiveStatus::idle("s"));
    let start = std::time::Instant::now();
    // 1 s of samples, 2 s of silence (the emitter stopped), 1 s again from a
    // restarted emitter (a new socket, its clock going on).
    let sender = thread::spawn(move || {
        thread::sleep(Duration::from_millis(300));
        let layout = UdpLayout::all_channels();
        let mut buf = Vec::new();
        let mut pause = (0.0, 0.0);
        for (from, to) in [(0u64, 100u64), (300, 400)] {
            let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
            if from > 0 {
                pause.1 = start.elapsed().as_secs_f64();
            }
            for i in from..to {
                let mut s = UdpSample::missing();
                s.time_s = i as f64 / 100.0;
                s.left.total_force_n = 350.0;
                s.right.total_force_n = 360.0;
                layout.write_datagram(&s, &mut buf);
                sock.send_to(&buf, ("127.0.0.1", port)).unwrap();
                thread::sleep(Duration::from_millis(10));
            }
            if from == 0 {
                pause.0 = start.elapsed().as_secs_f64();
                thread::sleep(Duration::from_secs(2));
            }
        }
        thread::sleep(Duration::from_millis(300));
        stop_tx.send(true).unwrap();
        pause
    });
    // When did the live status first say "stalled"?
    let watcher = thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async {
            let mut first = None;
            while status_rx.changed().await.is_ok() {
                let s = status_rx.borrow().clone();
                if first.is_none()
                    && s.devices.first().is_some_and(|d| d.stalled)
                    && s.elapsed_s > 0.5
                {
                    first = Some(s.elapsed_s);
                }
            }
            first
        })
    });
    let (outcome, _) = runtime()
        .block_on(rec.record_take("gap", None, stop_rx, status_tx))
        .unwrap();
    let (paused_at, resumed_at) = sender.join().unwrap();
    let stalled_seen = watcher.join().unwrap().expect("the stall was shown");
    let d = &outcome.entry.devices[0];
    assert_eq!(outcome.entry.status, TakeStatus::Complete);
    assert_eq!(d.received, 200);
    // The restarted emitter is a new sender, tracked afresh: the pause is
    // not sequence loss but a gap.
    assert_eq!(d.lost, 0);
    assert!(
        stalled_seen - paused_at < 1.0,
        "paused at {paused_at:.2} s, stall shown at {stalled_seen:.2} s"
    );
    // One gap: from the last sample before the pause to the first after,
    // on the take's clock, within 0.1 s.
    assert_eq!(d.gaps.len(), 1, "{:?}", d.gaps);
    let g = d.gaps[0];
    assert!((g.start_s - paused_at).abs() < 0.1, "{g:?} vs {paused_at}");
    let stop = g.stop_s.unwrap();
    assert!((stop - resumed_at).abs() < 0.1, "{g:?} vs {resumed_at}");
    assert!(stop - g.start_s > 1.9 && stop - g.start_s < 2.3, "{g:?}");
    let m = Manifest::load(dir.path()).unwrap();
    assert_eq!(m.take("gap").unwrap().devices[0].gaps, d.gaps);
}

#[test]
fn a_device_that_cannot_be_opened_fails_the_take_cleanly() {
    let take = take(4.0, 7);
    let dir = tempfile::tempdir().unwrap();
    let ((insoles, free), (taken, busy)) = (loopback_socket(), loopback_socket());
    let devices = format!(
        "[[device]]\nname = \"insoles\"\nkind = \"opengo\"\nport = {free}\naddress = \"127.0.0.1\"\n\n[[device]]\nname = \"suit\"\nkind = \"mvn\"\nport = {busy}\naddress = \"127.0.0.1\"\n"
    );
    let cfg = config(dir.path(), &take, &devices);
    let mut rec = Recorder::open(cfg, devices).unwrap();
    // The insoles listen on a socket handed over (opened before the suit
    // fails); the suit's port is held by another socket.
    rec.set_udp_socket("insoles", insoles);
    let (_stop_tx, stop_rx) = watch::channel(false);
    let (status_tx, _status_rx) = watch::channel(LiveStatus::idle("s"));
    let e = runtime()
        .block_on(rec.record_take("t1", Some(Duration::from_secs(5)), stop_rx, status_tx))
        .unwrap_err()
        .to_string();
    assert!(e.contains("suit") && e.contains(&busy.to_string()), "{e}");
    let m = Manifest::load(dir.path()).unwrap();
    let t = m.take("t1").unwrap();
    assert_eq!(t.status, TakeStatus::Failed);
    assert!(t.notes[0].contains("not started"), "{:?}", t.notes);
    // The file is a valid, finished, empty log.
    let s = scan(&dir.path().join("t1.mcap"), |_| {}).unwrap();
    assert!(s.complete);
    assert_eq!(s.messages, 0);
    // The insoles' port was given back: no copy of their socket outlives
    // the failed take and its recorder, so another program can bind it.
    drop(rec);
    UdpSocket::bind(("127.0.0.1", free)).unwrap();
    drop(taken);
}
