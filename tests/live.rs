//! The live-device commands end to end: `sim stream` plays a simulated take
//! as device traffic on loopback or a pseudo-terminal, `listen` prints it.

use std::process::{Command, Stdio};
use std::time::Duration;

use serde_json::Value;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_underfoot"))
}

fn run(args: &[&str]) -> (bool, String, String) {
    let out = bin().args(args).output().expect("run underfoot");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// In an emitter's arguments, where the listener's address goes: the
/// listener binds port 0 (any free port, held from the moment it is chosen)
/// and says which it got.
const LISTENER: &str = "<the listener's address>";

/// The port in the listener's "listening for ... on <address>" line.
fn listening_port(line: &str) -> Option<u16> {
    let addr = line.split(" on ").nth(1)?.split_whitespace().next()?;
    Some(addr.parse::<std::net::SocketAddr>().ok()?.port())
}

/// Starts `listen` on port 0, waits until it says where it is listening,
/// runs the emitter with that address in place of [`LISTENER`], and returns
/// the listener's standard output and error and the emitter's output. A
/// listener still running 60 s later fails the test.
fn listen_while(listen: &[&str], emit: &[&str]) -> (String, String, String) {
    use std::io::{BufRead, BufReader, Read};
    let mut child = bin()
        .args(listen)
        .args(["--port", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    // Read standard output as it comes: a full pipe would block the listener.
    let mut stdout = child.stdout.take().unwrap();
    let output = std::thread::spawn(move || {
        let mut out = String::new();
        stdout.read_to_string(&mut out).unwrap();
        out
    });
    let (tx, rx) = std::sync::mpsc::channel();
    let errors = std::thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(stderr).lines() {
            let line = line.unwrap_or_default();
            if line.starts_with("listening") {
                let _ = tx.send(listening_port(&line));
            }
            all.push_str(&line);
            all.push('\n');
        }
        all
    });
    let port = rx
        .recv_timeout(Duration::from_secs(30))
        .expect("the listener did not start")
        .expect("the listener names the address it listens on");
    assert_ne!(port, 0);
    let to = format!("127.0.0.1:{port}");
    let emit: Vec<&str> = emit
        .iter()
        .map(|&a| if a == LISTENER { to.as_str() } else { a })
        .collect();
    let (ok, emitted, err) = run(&emit);
    assert!(ok, "{err}");
    let mut waited = 0;
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        waited += 1;
        if waited > 600 {
            let _ = child.kill();
            panic!("the listener did not finish");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let out = output.join().unwrap();
    let err = errors.join().unwrap();
    assert!(status.success(), "{err}");
    (out, err, emitted)
}

#[test]
fn listen_mvn_prints_pose_samples_as_json_lines_over_udp_and_tcp() {
    for tcp in [false, true] {
        let mut listen = vec!["listen", "mvn", "--count", "50", "--json"];
        let mut emit = vec![
            "sim",
            "stream",
            "mvn",
            "--to",
            LISTENER,
            "--seconds",
            "5",
            "--speed",
            "8",
            "--fingers",
        ];
        if tcp {
            listen.push("--tcp");
            emit.push("--tcp");
        }
        let (out, err, _) = listen_while(&listen, &emit);
        let lines: Vec<Value> = out
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(lines.len(), 50, "tcp {tcp}");
        for (k, v) in lines.iter().enumerate() {
            assert_eq!(v["sample_counter"], k as u64);
            assert_eq!(v["character"], 0);
            let t = v["time_code_ms"].as_u64().unwrap();
            // 240 Hz: frame k at round(k / 240 s).
            assert_eq!(t, (k as f64 * 1000.0 / 240.0).round() as u64);
            assert!(v["host_time_s"].as_f64().unwrap() > 0.0);
            let segs = v["segments"].as_array().unwrap();
            assert_eq!(segs.len(), 63);
            assert_eq!(segs[0]["id"], 1);
            assert_eq!(segs[0]["kind"], "body");
            assert_eq!(segs[40]["kind"], "left_finger");
            assert_eq!(segs[50]["kind"], "right_finger");
            let q: Vec<f64> = serde_json::from_value(segs[0]["orientation"].clone()).unwrap();
            let n: f64 = q.iter().map(|x| x * x).sum::<f64>().sqrt();
            assert!((n - 1.0).abs() < 1e-5);
        }
        let counters: Value = serde_json::from_str(err.lines().last().unwrap()).unwrap();
        assert_eq!(counters["counters"]["lost"], 0, "{err}");
        assert_eq!(counters["counters"]["malformed"], 0, "{err}");
    }
}

#[test]
fn listen_opengo_reads_both_sides_and_counts_injected_loss() {
    let (out, err, emitted) = listen_while(
        &["listen", "opengo", "--count", "300", "--json"],
        &[
            "sim",
            "stream",
            "opengo",
            "--to",
            LISTENER,
            "--seconds",
            "5",
            "--speed",
            "10",
            "--loss",
            "0.05",
            "--seed",
            "4",
            "--json",
        ],
    );
    let lines: Vec<Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 300);
    let v = &lines[299];
    assert_eq!(v["left"]["pressure"].as_array().unwrap().len(), 16);
    assert_eq!(v["right"]["acceleration"].as_array().unwrap().len(), 3);
    assert!(v["right"]["force"].as_f64().is_some());
    // Times on the 100 Hz grid, increasing.
    let times: Vec<f64> = lines.iter().map(|l| l["time"].as_f64().unwrap()).collect();
    assert!(times.windows(2).all(|w| w[1] > w[0]));
    let counters: Value = serde_json::from_str(err.lines().last().unwrap()).unwrap();
    let lost = counters["counters"]["lost"].as_u64().unwrap();
    // The listener stopped after 300 samples: its losses are those among them.
    let steps = ((times[299] - times[0]) * 100.0).round() as u64;
    assert_eq!(lost, steps + 1 - 300, "{err}");
    let report: Value = serde_json::from_str(emitted.lines().last().unwrap()).unwrap();
    assert!(report["injected"]["dropped"].as_u64().unwrap() >= lost);
}

#[test]
fn inspect_xbus_needs_messages() {
    let (ok, _, err) = run(&["inspect", "--format", "xbus", "Cargo.toml"]);
    assert!(!ok);
    assert!(err.contains("--messages"), "{err}");
}

#[test]
fn inspect_xbus_messages_prints_the_golden_hex_and_json() {
    const FILES: [&str; 4] = [
        "xbus/1/output.bin",
        "xbus/1/messages.golden",
        "xbus/2/output.bin",
        "xbus/2/messages.golden",
    ];
    let Some(ext) = FILES
        .iter()
        .fold(underfoot_external::needs!(), |n, f| n.fixture(f))
        .check()
    else {
        return;
    };
    for set in ["1", "2"] {
        let bin_path = ext.fixture(&format!("xbus/{set}/output.bin"));
        let golden =
            std::fs::read_to_string(ext.fixture(&format!("xbus/{set}/messages.golden"))).unwrap();
        let path = bin_path.display().to_string();
        let (ok, out, err) = run(&["inspect", "--format", "xbus", &path, "--messages"]);
        assert!(ok, "{err}");
        assert_eq!(out.trim_end(), golden.trim_end(), "set {set}");
        let (ok, out, err) = run(&["inspect", "--format", "xbus", &path, "--messages", "--json"]);
        assert!(ok, "{err}");
        // One JSON object per MTData2 message (ID 0x36) of the golden list.
        let mtdata2 = golden.lines().filter(|l| l.starts_with("faff36")).count();
        assert_eq!(out.lines().count(), mtdata2, "set {set}");
        let first: Value = serde_json::from_str(out.lines().next().unwrap()).unwrap();
        assert_eq!(
            first["packet_counter"],
            if set == "1" { 0xa986 } else { 0xa9ea }
        );
        assert_eq!(first["utc_time"]["year"], 2019);
    }
}

#[test]
fn listen_xbus_configures_a_simulated_tracker_on_a_pseudo_terminal() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("mti");
    let link_s = link.display().to_string();
    let mut emitter = bin()
        .args([
            "sim",
            "stream",
            "xbus",
            "--pty",
            &link_s,
            "--seconds",
            "3",
            "--speed",
            "5",
            "--start-counter",
            "65500",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    for _ in 0..100 {
        if link.exists() {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let (ok, out, err) = run(&[
        "listen", "xbus", "--serial", &link_s, "--count", "100", "--json",
    ]);
    let _ = emitter.wait();
    assert!(ok, "{err}");
    let lines: Vec<Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 100);
    // The packet counter wraps at 65536.
    let counters: Vec<u64> = lines
        .iter()
        .map(|l| l["packet_counter"].as_u64().unwrap())
        .collect();
    assert_eq!(counters[0], 65500);
    assert_eq!(counters[36], 0);
    assert_eq!(counters[99], 63);
    for l in &lines {
        let q: Vec<f64> = serde_json::from_value(l["quaternion"].clone()).unwrap();
        assert!((q.iter().map(|x| x * x).sum::<f64>().sqrt() - 1.0).abs() < 1e-4);
        assert!(l["acceleration"].as_array().unwrap().len() == 3);
    }
    let counters: Value = serde_json::from_str(err.lines().last().unwrap()).unwrap();
    assert_eq!(counters["counters"]["lost"], 0, "{err}");
    assert_eq!(counters["counters"]["malformed"], 0, "{err}");
}

#[test]
fn ble_without_a_system_bus_is_a_clear_error_and_the_simulated_link_counts_faults() {
    let (ok, _, err) = run(&["listen", "ble", "--count", "1", "--scan-seconds", "1"]);
    if !ok {
        assert!(
            err.contains("D-Bus") || err.contains("adapter") || err.contains("no insole"),
            "{err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
    let (ok, out, err) = run(&[
        "sim",
        "stream",
        "ble",
        "--seconds",
        "3",
        "--speed",
        "0",
        "--loss",
        "0.05",
        "--reorder",
        "0.05",
        "--duplicate",
        "0.05",
        "--garbage",
        "0.02",
        "--drop-after",
        "300",
        "--json",
    ]);
    assert!(ok, "{err}");
    let sides: Vec<Value> = out
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    assert_eq!(sides.len(), 2, "{out}");
    for s in &sides {
        assert_eq!(s["match"], true, "{s}");
    }
}
