//! The benchmarks' figures are measurements taken in the run that prints
//! them: `bench live`'s latencies run from each datagram's send to its
//! receive stamp, and `bench models` prints ratios to PyTorch only from a
//! PyTorch run of the same invocation (`bench/pytorch_psi.py`).

use std::path::Path;
use std::process::Command;

use serde_json::Value;

/// One benchmark at a time: a model timing beside the loopback one would
/// measure the CPU contention, not the path.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn underfoot() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_underfoot"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

#[test]
fn live_latency_runs_from_each_datagram_send_on_loopback() {
    let _one_at_a_time = serial();
    let o = underfoot()
        .args(["bench", "live", "--suits", "2", "--pairs", "3"])
        .args(["--seconds", "2", "--datagrams", "1000", "--json"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let r: Value = serde_json::from_str(stdout.trim()).unwrap();
    for protocol in ["mvn", "opengo"] {
        let p = &r[protocol];
        let received = p["received"].as_u64().unwrap();
        assert!(received > 0, "{protocol}: {p}");
        assert_eq!(received, p["expected"].as_u64().unwrap(), "{protocol}: {p}");
        let l = &p["latency"];
        assert_eq!(l["samples"].as_u64().unwrap(), received, "{protocol}: {l}");
        // One monotonic clock on both sides: never negative. On loopback a
        // datagram takes microseconds; a few ms allow a loaded 2-core
        // machine and a debug build (the simulated app clock's offset, which
        // this figure used to be, is 737 ms).
        let (min, p50, p99) = (
            l["min_ms"].as_f64().unwrap(),
            l["p50_ms"].as_f64().unwrap(),
            l["p99_ms"].as_f64().unwrap(),
        );
        assert!(min >= 0.0, "{protocol}: {l}");
        assert!(p50 < 5.0, "{protocol}: {l}");
        assert!(p99 < 50.0, "{protocol}: {l}");
    }
}

/// A stand-in for a Python interpreter with PyTorch: it keeps the script and
/// the arguments it was given and prints a result line.
fn fake_python(dir: &Path, result: &str, status: i32) -> std::path::PathBuf {
    let path = dir.join("python");
    std::fs::write(
        &path,
        format!(
            "#!/bin/sh\ncp \"$1\" '{d}/script.py'\nshift\necho \"$@\" > '{d}/args'\necho 'PyTorch warming up'\necho '{result}'\nexit {status}\n",
            d = dir.display()
        ),
    )
    .unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    path
}

const MODELS: [&str; 9] = [
    "bench",
    "models",
    "--batch",
    "2",
    "--frames",
    "16",
    "--runs",
    "1",
    "--backend=flex",
];

#[test]
fn models_prints_no_ratio_without_a_pytorch_run() {
    let _one_at_a_time = serial();
    let o = underfoot().args(MODELS).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}{o:?}");
    assert!(stdout.contains("flex (fused)"), "{stdout}");
    assert!(stdout.contains("PyTorch: not run"), "{stdout}");
    assert!(!stdout.contains("x PyTorch"), "{stdout}");
    assert!(!stdout.contains("anchor"), "{stdout}");
}

#[test]
fn models_ratios_come_from_the_pytorch_run_of_the_same_invocation() {
    let _one_at_a_time = serial();
    let dir = tempfile::tempdir().unwrap();
    let python = fake_python(
        dir.path(),
        r#"{"torch": "0.test", "threads": 2, "network": "stand-in", "parameters": 1005184, "batch": 2, "frames": 16, "runs": 1, "inference_ms": 1000.0, "train_step_ms": 2000.0}"#,
        0,
    );
    let o = underfoot()
        .args(MODELS)
        .arg("--pytorch")
        .arg(&python)
        .env("RAYON_NUM_THREADS", "2")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}{o:?}");
    // It ran the repository's script, at the bench's sizes and threads.
    assert_eq!(
        std::fs::read_to_string(dir.path().join("script.py")).unwrap(),
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/bench/pytorch_psi.py"))
            .unwrap()
    );
    assert_eq!(
        std::fs::read_to_string(dir.path().join("args"))
            .unwrap()
            .trim(),
        "--batch 2 --frames 16 --runs 1 --threads 2"
    );
    assert!(
        stdout.contains("PyTorch 0.test (stand-in, 1005184 parameters, 2 threads), measured in this run: inference 1000.0 ms, training step 2000.0 ms"),
        "{stdout}"
    );
    // The ratios are to those numbers.
    let line = stdout
        .lines()
        .find(|l| l.starts_with("flex (fused)"))
        .unwrap();
    let number_before = |marker: &str| -> f64 {
        let head = &line[..line.find(marker).unwrap()];
        let last = head.split_whitespace().last().unwrap();
        last.trim_start_matches('(').parse().unwrap()
    };
    let ms = |marker: &str| -> f64 {
        let tail = &line[line.find(marker).unwrap() + marker.len()..];
        tail.split_whitespace().next().unwrap().parse().unwrap()
    };
    let (inference_ms, step_ms) = (ms("inference"), ms("training step"));
    let infer_ratio = number_before("x PyTorch's frames/s");
    let step_ratio = number_before("x PyTorch's time");
    // Within the rounding of the printed milliseconds (0.05) and ratios (0.005).
    let expected = 1000.0 / inference_ms;
    assert!(
        (infer_ratio - expected).abs() <= expected * 0.05 / inference_ms + 0.006,
        "{line}"
    );
    let expected = step_ms / 2000.0;
    assert!(
        (step_ratio - expected).abs() <= 0.05 / 2000.0 + 0.006,
        "{line}"
    );

    // A PyTorch run that fails fails the benchmark, loudly: no ratio to
    // anything else.
    let broken = tempfile::tempdir().unwrap();
    let python = fake_python(broken.path(), "Traceback: no module named torch", 1);
    let o = underfoot()
        .args(MODELS)
        .arg("--pytorch")
        .arg(&python)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{o:?}");
    assert!(stderr.contains("no module named torch"), "{stderr}");
    assert!(!String::from_utf8_lossy(&o.stdout).contains("x PyTorch"));
}

/// The script is valid Python and reads its arguments without PyTorch (which
/// CI does not install). With `UNDERFOOT_TORCH_PYTHON` naming an interpreter
/// that has PyTorch, it also times a tiny batch there and counts Ψ's
/// parameters.
#[test]
fn the_pytorch_script_compiles_and_reads_its_arguments() {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/bench/pytorch_psi.py");
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new("python3")
        .args([
            "-c",
            "import py_compile, sys; py_compile.compile(sys.argv[1], cfile=sys.argv[2], doraise=True)",
            script,
        ])
        .arg(dir.path().join("pytorch_psi.pyc"))
        .output()
        .expect("python3 runs");
    assert!(o.status.success(), "{o:?}");
    let o = Command::new("python3")
        .args([script, "--help"])
        .output()
        .unwrap();
    let help = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{o:?}");
    for option in [
        "--batch",
        "--frames",
        "--runs",
        "--threads",
        "--underpressure",
    ] {
        assert!(help.contains(option), "{help}");
    }
    if let Some(python) = std::env::var_os("UNDERFOOT_TORCH_PYTHON") {
        let o = Command::new(python)
            .args([script, "--batch", "2", "--frames", "16", "--runs", "1"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{o:?}");
        let r: Value = serde_json::from_str(String::from_utf8_lossy(&o.stdout).trim()).unwrap();
        assert_eq!(r["parameters"], 1_005_184, "{r}");
        assert!(r["inference_ms"].as_f64().unwrap() > 0.0, "{r}");
        assert!(r["train_step_ms"].as_f64().unwrap() > 0.0, "{r}");
    }
}
