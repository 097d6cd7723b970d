//! `underfoot cleanup` and `underfoot footskate` as a user runs them: a
//! simulated 240 Hz MVNX in, MVNX 4 at 100 Hz and Parquet out, the JSON
//! report's keys, the measure read back from the output, and clear errors.
//! Ψ is freshly initialised here (its weights do not matter to the file
//! handling); the cleanup's behaviour is tested in `models::cleanup` and with
//! the demo's trained Ψ in `tests/demo.rs`.

use std::path::Path;

use underfoot_models::model::{CheckpointMeta, ModelKind, Network, save_checkpoint};
use underfoot_models::{Backend, InputConvention};

use crate::common;

use common::run_underfoot as underfoot;

/// A fresh Ψ drawn from a fixed seed: the same network, and so the same
/// contacts and cleanup, on every run.
fn fresh_psi(path: &Path) {
    let device = Backend::Flex.device();
    device.seed(7);
    let meta = CheckpointMeta::untrained(
        ModelKind::Vgrf,
        "freshly initialised (test)".into(),
        InputConvention::Raw,
    );
    let net = Network::new(ModelKind::Vgrf, &device).unwrap();
    save_checkpoint(path, &meta, Some(&net)).unwrap();
}

#[test]
fn cleanup_writes_mvnx_and_parquet_that_footskate_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let p = |s: &str| dir.path().join(s).display().to_string();
    fresh_psi(&dir.path().join("psi.bpk"));
    let (ok, _, err) = underfoot(&[
        "sim",
        "--out",
        &p("raw"),
        "--subjects",
        "1",
        "--activities",
        "walk",
        "--seconds",
        "5",
        "--seed",
        "3",
    ]);
    assert!(ok, "{err}");
    let mvnx = p("raw/S1/xsens.mvnx/walk_1.mvnx");
    let (ok, out, err) = underfoot(&[
        "cleanup",
        &p("psi.bpk"),
        &mvnx,
        "--out",
        &p("clean.mvnx"),
        "--iterations",
        "3",
        "--json",
        // A fresh Ψ's contacts make any motion worse: that is tested below.
        "--allow-worse",
    ]);
    assert!(ok, "{err}");
    let r: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    for k in [
        "footskate_before_m_s",
        "footskate_after_m_s",
        "vgrf_msle",
        "max_joint_displacement_m",
        "contact_frames",
        "iterations",
        "seconds",
    ] {
        assert!(r.get(k).is_some(), "no {k} in {r}");
    }
    assert_eq!(r["iterations"], 3);
    // MVNX 4 at 100 Hz with the input's 23 segments, frames spanning the input's time.
    let file = underfoot_drivers::mvnx::read_mvnx(p("clean.mvnx")).unwrap();
    let input = underfoot_drivers::mvnx::read_mvnx(&mvnx).unwrap();
    assert_eq!(file.header.version, 4);
    assert_eq!(file.header.frame_rate_hz, 100.0);
    let labels = |f: &underfoot_drivers::mvnx::MvnxFile| {
        f.header
            .segments
            .iter()
            .map(|s| s.label.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(labels(&file), labels(&input));
    let expected = ((input.frames.len() - 1) as f64 / 2.4).floor() as usize + 1;
    assert_eq!(file.frames.len(), expected);
    assert!(
        file.header
            .comment
            .as_deref()
            .unwrap()
            .contains("footskate cleanup")
    );
    assert_eq!(
        file.frames[0]
            .get(underfoot_drivers::mvnx::Element::FootContacts)
            .unwrap()
            .len(),
        4
    );
    // The output's skeleton is the input's (its identity frame).
    let (a, b) = (file.skeleton().unwrap(), input.skeleton().unwrap());
    for (x, y) in a.offsets_m.iter().zip(&b.offsets_m) {
        assert!((*x - *y).length() < 1e-5, "{x} vs {y}");
    }
    // Parquet output, then the measure on it with its own contact columns.
    let (ok, _, err) = underfoot(&[
        "cleanup",
        &p("psi.bpk"),
        &mvnx,
        "--out",
        &p("clean.parquet"),
        "--iterations",
        "2",
        "--no-smoothing",
        "--no-vgrf-loss",
        "--allow-worse",
    ]);
    assert!(ok, "{err}");
    let (ok, out, err) = underfoot(&[
        "footskate",
        &p("clean.parquet"),
        "--contacts-from",
        "dataset",
        "--json",
    ]);
    assert!(ok, "{err}");
    let f: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(f["frames"], expected);
    assert!(
        f["per_location"]["left_heel_m_s"].is_number()
            || f["per_location"]["left_heel_m_s"].is_null()
    );
    let (ok, out, err) = underfoot(&["footskate", &p("clean.mvnx"), "--checkpoint", &p("psi.bpk")]);
    assert!(ok, "{err}");
    assert!(
        out.contains("footskate") && out.contains("left_heel"),
        "{out}"
    );
}

#[test]
fn cleanup_refuses_what_it_cannot_use() {
    let dir = tempfile::tempdir().unwrap();
    let p = |s: &str| dir.path().join(s).display().to_string();
    fresh_psi(&dir.path().join("psi.bpk"));
    std::fs::write(p("motion.txt"), "not a motion").unwrap();
    let (ok, _, err) = underfoot(&[
        "cleanup",
        &p("psi.bpk"),
        &p("motion.txt"),
        "--out",
        &p("o.mvnx"),
    ]);
    assert!(!ok);
    assert!(
        err.contains("motion.txt: expected an .mvnx or .parquet file"),
        "{err}"
    );
    let (ok, _, err) = underfoot(&["footskate", &p("motion.txt")]);
    assert!(!ok);
    assert!(err.contains("expected an .mvnx or .parquet file"), "{err}");
    std::fs::write(p("bad.mvnx"), "<mvnx version=\"4\"><subject").unwrap();
    let (ok, _, err) = underfoot(&[
        "cleanup",
        &p("psi.bpk"),
        &p("bad.mvnx"),
        "--out",
        &p("o.mvnx"),
    ]);
    assert!(!ok);
    assert!(err.contains("bad.mvnx"), "{err}");
}

#[test]
fn a_cleanup_that_leaves_more_footskate_says_so_and_fails_unless_allowed() {
    // A clean simulated walk, built into a dataset so that the cleanup runs
    // under its true contact labels (the footskate measured before is then
    // the walk's own, near 0). Measured: 0.0014 -> 0.172 m/s with this
    // fresh Ψ in 20 iterations, 0.0014 -> 0.165 with the published one.
    let dir = tempfile::tempdir().unwrap();
    let p = |s: &str| dir.path().join(s).display().to_string();
    fresh_psi(&dir.path().join("psi.bpk"));
    let (ok, _, err) = underfoot(&[
        "sim",
        "--out",
        &p("raw"),
        "--subjects",
        "1",
        "--activities",
        "walk",
        "--seconds",
        "5",
        "--seed",
        "3",
    ]);
    assert!(ok, "{err}");
    let (ok, _, err) = underfoot(&["build", &p("raw"), "--out", &p("ds")]);
    assert!(ok, "{err}");
    let take = dir
        .path()
        .join("ds")
        .join(underfoot_dataset::layout::take_file("S1", "walk_1"))
        .display()
        .to_string();
    let (psi, out) = (p("psi.bpk"), p("clean.parquet"));
    let clean = |extra: &[&str]| {
        let mut args = vec![
            "cleanup",
            psi.as_str(),
            take.as_str(),
            "--out",
            out.as_str(),
            "--contacts-from",
            "dataset",
            "--iterations",
            "20",
        ];
        args.extend_from_slice(extra);
        underfoot(&args)
    };
    let (ok, stdout, err) = clean(&["--json"]);
    let r: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let (before, after) = (
        r["footskate_before_m_s"].as_f64().unwrap(),
        r["footskate_after_m_s"].as_f64().unwrap(),
    );
    assert!(before < 0.01, "the clean walk skates at {before} m/s");
    assert!(after > 10.0 * before, "{r}");
    assert_eq!(r["worse"], true, "{r}");
    assert!(!ok, "a worse cleanup exited 0: {stdout}");
    assert!(
        err.contains(&format!(
            "with more footskate than it had ({before:.4} -> {after:.4} m/s); {out} was written anyway; --allow-worse accepts it"
        )),
        "{err}"
    );
    // The output is there to be looked at, and says what it is.
    assert!(dir.path().join("clean.parquet").exists());
    // Told to accept it: exit 0, the summary line still says so.
    let (ok, stdout, err) = clean(&["--allow-worse"]);
    assert!(ok, "{err}");
    assert!(
        stdout.contains(&format!(
            "footskate {before:.4} -> {after:.4} m/s (worse: more footskate than the input)"
        )),
        "{stdout}"
    );
}
