//! End-to-end tests of the `underfoot` program.

use std::process::Command;

use serde_json::Value;

use crate::common;

use common::run_underfoot as underfoot;

/// The fixture `rel` of the running test, or None where it skips (see `underfoot_external`).
fn fixture(rel: &str) -> Option<String> {
    underfoot_external::needs!()
        .fixture(rel)
        .check()
        .map(|ext| ext.fixture(rel).display().to_string())
}

#[test]
fn inspect_mvnx_json() {
    let Some(path) = fixture("mvnx/Meri-020.mvnx") else {
        return;
    };
    let (ok, out, err) = underfoot(&["inspect", &path, "--json"]);
    assert!(ok, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["format"], "mvnx");
    assert_eq!(v["version"], 3);
    assert_eq!(v["frame_rate_hz"], 240.0);
    assert_eq!(v["frames"], 4);
    assert_eq!(v["duration_s"].as_f64().unwrap(), 4.0 / 240.0);
    assert_eq!(v["segments"].as_array().unwrap().len(), 23);
    assert_eq!(v["segments"][22], "LeftToe");
    assert_eq!(v["sensors"].as_array().unwrap().len(), 17);
    assert_eq!(v["joints"].as_array().unwrap().len(), 22);
    assert_eq!(
        v["calibration_frames"],
        serde_json::json!(["npose", "tpose"])
    );
}

#[test]
fn inspect_opengo_json() {
    let Some(path) = fixture("moticon/opengo_230927_102114.txt") else {
        return;
    };
    let (ok, out, err) = underfoot(&["inspect", &path, "--json"]);
    assert!(ok, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["format"], "opengo-txt");
    assert_eq!(v["version"], "current");
    assert_eq!(v["frame_rate_hz"], 100.0);
    assert_eq!(v["frames"], 1750);
    assert_eq!(v["insole_size"], 7);
    assert_eq!(v["sides"], serde_json::json!(["left", "right"]));
    assert_eq!(
        v["serial_numbers"],
        serde_json::json!({"left": "SN5968", "right": "SN9171"})
    );
    assert_eq!(
        v["missing_rows"],
        serde_json::json!({"left": 63, "right": 13})
    );
}

#[test]
fn inspect_bad_input_fails_with_the_position() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.txt");
    // A one-insole export: the left side's 16 cells, the second row's first
    // cell not a number.
    let header: Vec<String> = (1..=16)
        .map(|c| format!("left pressure {c}[N/cm²]"))
        .collect();
    let cells = |first: &str| {
        std::iter::once(first.to_string())
            .chain((2..=16).map(|c| format!("{c}.5")))
            .collect::<Vec<_>>()
            .join("\t")
    };
    std::fs::write(
        &bad,
        format!(
            "# Size: 6\n# time\t{}\n0.00\t{}\n0.01\t{}\n",
            header.join("\t"),
            cells("1.25"),
            cells("abc")
        ),
    )
    .unwrap();
    let (ok, _, err) = underfoot(&["inspect", bad.to_str().unwrap()]);
    assert!(!ok);
    assert!(
        err.contains("bad.txt: line 4: column 2 `left pressure 1[N/cm²]`: `abc` is not a number"),
        "{err}"
    );

    let cut = dir.path().join("cut.mvnx");
    std::fs::write(&cut, "<?xml version=\"1.0\"?>\n<mvnx version=\"4\"><subject frameRate=\"240\" segmentCount=\"1\"><segments>").unwrap();
    let (ok, _, err) = underfoot(&["inspect", cut.to_str().unwrap(), "--json"]);
    assert!(!ok);
    assert!(
        err.contains("cut.mvnx: byte") && err.contains("truncated"),
        "{err}"
    );

    let (ok, _, err) = underfoot(&["inspect", dir.path().join("absent.mvnx").to_str().unwrap()]);
    assert!(!ok);
    assert!(err.contains("absent.mvnx"), "{err}");

    // A cell's column left out: the export is refused at its header line,
    // naming the column, not summarised as a sensor that measured nothing.
    let partial = dir.path().join("partial.txt");
    let without_5: Vec<&String> = header.iter().filter(|h| !h.contains(" 5[")).collect();
    let row: Vec<String> = (0..15).map(|c| format!("{c}.5")).collect();
    std::fs::write(
        &partial,
        format!(
            "# Size: 6\n# time\t{}\n0.00\t{}\n",
            without_5
                .iter()
                .map(|h| h.as_str())
                .collect::<Vec<_>>()
                .join("\t"),
            row.join("\t")
        ),
    )
    .unwrap();
    for json in [false, true] {
        let mut args = vec!["inspect", partial.to_str().unwrap()];
        if json {
            args.push("--json");
        }
        let (ok, out, err) = underfoot(&args);
        assert!(!ok, "{out}");
        assert!(
            err.contains("partial.txt: line 2: no column `left pressure 5[N/cm²]`"),
            "{err}"
        );
    }
}

#[test]
fn json_numbers_keep_the_value_that_was_written() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("subjects.csv");
    std::fs::write(
        &csv,
        "Id,Gender,Age,Height,Shoe Length,Arm Length,Weight,Insoles Size\nS1,F,31,178.3,26.7,,61.9,5\n",
    )
    .unwrap();
    let (ok, out, err) = underfoot(&["inspect", csv.to_str().unwrap(), "--json"]);
    assert!(ok, "{err}");
    assert!(
        out.contains(
            r#""height_cm":178.3,"shoe_length_cm":26.7,"arm_span_cm":null,"weight_kg":61.9"#
        ),
        "{out}"
    );
}

#[test]
fn negative_times_are_told_they_are_negative() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    let (ok, _, err) = underfoot(&["sim", "--out", out.to_str().unwrap(), "--seconds", "-5"]);
    assert!(!ok);
    assert!(
        err.contains("`-5`: a number of seconds cannot be negative"),
        "{err}"
    );
    assert!(!err.contains("unexpected argument"), "{err}");
    let config = dir.path().join("session.toml");
    std::fs::write(&config, "").unwrap();
    let (ok, _, err) = underfoot(&[
        "record",
        "--config",
        config.to_str().unwrap(),
        "--take",
        "t1",
        "--duration",
        "-5s",
    ]);
    assert!(!ok);
    assert!(
        err.contains("`-5s`: a duration cannot be negative"),
        "{err}"
    );
    let (ok, _, err) = underfoot(&["sim", "stream", "mvn", "--seconds", "-1"]);
    assert!(!ok);
    assert!(err.contains("cannot be negative"), "{err}");
}

/// A stream's bad option is refused before its take is simulated: asked for
/// a day of activity, the command must still answer at once. (Without the
/// order, it would simulate the day first; the child is killed at the bound.)
#[test]
fn a_stream_s_bad_option_is_refused_before_its_take_is_simulated() {
    for (args, expected) in [
        (&["ble", "--loss", "2"][..], "--loss 2 is not in 0..=1"),
        (&["mvn", "--speed=-1"][..], "--speed must not be negative"),
    ] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_underfoot"))
            .args(["sim", "stream"])
            .args(args)
            .args(["--seconds", "86400"])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
        let status = loop {
            if let Some(status) = child.try_wait().unwrap() {
                break status;
            }
            if std::time::Instant::now() > deadline {
                child.kill().unwrap();
                panic!("sim stream {args:?} simulated its take before checking its options");
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        };
        let mut err = String::new();
        std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
        assert!(!status.success());
        assert!(err.contains(expected), "{err}");
    }
}

#[test]
fn a_closed_output_pipe_ends_the_program_without_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let (ok, _, err) = underfoot(&[
        "sim",
        "--out",
        dir.path().to_str().unwrap(),
        "--activities",
        "walk",
        "--seconds",
        "5",
    ]);
    assert!(ok, "{err}");
    let mvnx = dir.path().join("S1/xsens.mvnx/walk_1.mvnx");
    // The read end is closed before the file is parsed, so the summary's
    // write meets a pipe without a reader (as `underfoot inspect F | head`
    // does once `head` has its lines).
    let mut child = Command::new(env!("CARGO_BIN_EXE_underfoot"))
        .args(["inspect", mvnx.to_str().unwrap(), "--json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn sim_writes_the_requested_session_and_refuses_bad_arguments() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let (ok, text, err) = underfoot(&[
        "sim",
        "--out",
        out,
        "--subjects",
        "2",
        "--activities",
        "hop,idle",
        "--seconds",
        "6",
        "--seed",
        "3",
        "--no-derivatives",
    ]);
    assert!(ok, "{err}");
    assert!(text.contains("wrote 4 takes of 2 subject(s)"), "{text}");
    let (ok, json, err) = underfoot(&[
        "inspect",
        dir.path()
            .join("S2/xsens.mvnx/idle_1.mvnx")
            .to_str()
            .unwrap(),
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: Value = serde_json::from_str(&json).unwrap();
    // Without derivatives: orientation, position, foot contacts, centre of mass.
    assert_eq!(v["elements"].as_array().unwrap().len(), 4, "{json}");
    let truth: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("S1/truth/hop_1.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(truth["activity"], "hop");
    assert_eq!(truth["jumps"].as_array().unwrap().len(), 2);

    let (ok, _, err) = underfoot(&["sim", "--out", out, "--activities", "moonwalk"]);
    assert!(!ok);
    assert!(err.contains("unknown activity \"moonwalk\""), "{err}");
    let (ok, _, err) = underfoot(&["sim", "--out", out, "--seconds", "1"]);
    assert!(!ok);
    assert!(err.contains("--seconds must be at least 5"), "{err}");
}

#[test]
fn random_sensor_models_reach_the_files_and_the_sync_reports_them() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let (ok, _, err) = underfoot(&[
        "sim",
        "--out",
        out,
        "--activities",
        "walk,run,idle",
        "--seconds",
        "8",
        "--seed",
        "12",
        "--sensor-models",
        "random",
    ]);
    assert!(ok, "{err}");
    for take in ["walk_1", "run_1", "idle_1"] {
        let truth: Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join(format!("S1/truth/{take}.json"))).unwrap(),
        )
        .unwrap();
        let model = &truth["sensor_model"];
        assert_eq!(model["models"], "random");
        let mvnx = dir.path().join(format!("S1/xsens.mvnx/{take}.mvnx"));
        let text = dir.path().join(format!("S1/moticon.txt/{take}.txt"));
        let (ok, json, err) = underfoot(&["inspect", mvnx.to_str().unwrap(), "--json"]);
        assert!(ok, "{err}");
        let v: Value = serde_json::from_str(&json).unwrap();
        assert_eq!(v["frame_rate_hz"], model["suit"]["rate_hz"], "{json}");
        let (ok, json, err) = underfoot(&[
            "sync",
            mvnx.to_str().unwrap(),
            text.to_str().unwrap(),
            "--json",
        ]);
        assert!(ok, "{take}: {err}");
        let r: Value = serde_json::from_str(&json).unwrap();
        let suit = &model["suit"];
        let source = match (
            suit["centre_of_mass"].as_bool(),
            suit["derivatives"].as_bool(),
        ) {
            (Some(true), _) => "centre-of-mass",
            (_, Some(true)) => "segments",
            _ => "positions",
        };
        assert_eq!(r["suit_acceleration"], source, "{take}");
        for side in ["left_insole", "right_insole"] {
            let fit = &r[side];
            assert!(fit["expected_error_ms"].as_f64().unwrap() > 0.0, "{json}");
            assert!(["jumps", "whole-take"].contains(&fit["source"].as_str().unwrap()));
            assert_eq!(fit["gyro"], model["insoles"][0]["gyro"], "{take} {side}");
            let got = fit["offset_s"].as_f64().unwrap();
            let want = truth[side]["clock"]["offset_s"].as_f64().unwrap();
            assert!((got - want).abs() < 0.002, "{take} {side}: {got} vs {want}");
        }
        assert!(r["good"].is_boolean());
    }
    let (ok, _, err) = underfoot(&["sim", "--out", out, "--sensor-models", "some"]);
    assert!(!ok);
    assert!(err.contains("expected fixed or random"), "{err}");
}

#[test]
fn sync_aligns_a_simulated_take_and_reports_json() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let (ok, _, err) = underfoot(&[
        "sim",
        "--out",
        out,
        "--activities",
        "walk",
        "--seconds",
        "10",
        "--seed",
        "8",
        "--sync-csv",
    ]);
    assert!(ok, "{err}");
    let mvnx = dir.path().join("S1/xsens.mvnx/walk_1.mvnx");
    let text = dir.path().join("S1/moticon.txt/walk_1.txt");
    let aligned = dir.path().join("aligned.csv");
    let review = dir.path().join("review.csv");
    let (ok, json, err) = underfoot(&[
        "sync",
        mvnx.to_str().unwrap(),
        text.to_str().unwrap(),
        "--json",
        "--out",
        aligned.to_str().unwrap(),
        "--write-sync-csv",
        review.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let v: Value = serde_json::from_str(&json).unwrap();
    let truth: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("S1/truth/walk_1.json")).unwrap(),
    )
    .unwrap();
    for side in ["left_insole", "right_insole"] {
        let got = v[side]["offset_s"].as_f64().unwrap();
        let want = truth[side]["clock"]["offset_s"].as_f64().unwrap();
        // Offsets are referred to the insole's time 0, seconds before the jumps:
        // a drift error of tens of ppm there is well under a millisecond.
        assert!((got - want).abs() < 0.002, "{side}: {got} vs {want}");
        assert!(v[side]["drift_ppm"].is_number());
    }
    assert_eq!(v["jumps"]["suit"].as_array().unwrap().len(), 2);
    assert!(v["quality"].as_f64().unwrap() > 0.0);
    let frames = v["frames"].as_u64().unwrap() as usize;
    let csv = std::fs::read_to_string(&aligned).unwrap();
    assert_eq!(csv.lines().count(), frames + 1);
    assert!(
        csv.lines()
            .next()
            .unwrap()
            .starts_with("time_s,Pelvis_x,Pelvis_y,Pelvis_z")
    );
    // The detected alignment reads back as a sync.csv and aligns the take again.
    let (ok, _, err) = underfoot(&["inspect", review.to_str().unwrap()]);
    assert!(ok, "{err}");
    let (ok, text_out, err) = underfoot(&[
        "sync",
        mvnx.to_str().unwrap(),
        text.to_str().unwrap(),
        "--sync-csv",
        review.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(text_out.contains("aligned by sync.csv"), "{text_out}");

    let plot = dir.path().join("jumps.png");
    let (ok, _, err) = underfoot(&[
        "sync",
        mvnx.to_str().unwrap(),
        text.to_str().unwrap(),
        "--plot",
        plot.to_str().unwrap(),
    ]);
    // The plot's labels need a TrueType font (.ci/run installs fonts-dejavu-core).
    let no_font = !ok && err.contains("needs a TrueType font");
    if underfoot_external::Needs::named(
        "cli::sync_aligns_a_simulated_take_and_reports_json (--plot)",
    )
    .that(!no_font, err.trim())
    .check()
    .is_some()
    {
        assert!(ok, "{err}");
        let png = std::fs::read(&plot).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }

    // A file that is not an MVNX fails with its name.
    let (ok, _, err) = underfoot(&["sync", text.to_str().unwrap(), text.to_str().unwrap()]);
    assert!(!ok);
    assert!(err.contains("walk_1.txt"), "{err}");
}

#[test]
fn sync_of_two_takes_files_fails_on_its_quality() {
    let dir = tempfile::tempdir().unwrap();
    let (ok, _, err) = underfoot(&[
        "sim",
        "--out",
        dir.path().to_str().unwrap(),
        "--activities",
        "walk,run",
        "--seconds",
        "15",
    ]);
    assert!(ok, "{err}");
    let mvnx = dir.path().join("S1/xsens.mvnx/walk_1.mvnx");
    let own = dir.path().join("S1/moticon.txt/walk_1.txt");
    let other = dir.path().join("S1/moticon.txt/run_1.txt");
    let aligned = dir.path().join("aligned.csv");
    let (ok, out, err) = underfoot(&[
        "sync",
        mvnx.to_str().unwrap(),
        other.to_str().unwrap(),
        "--out",
        aligned.to_str().unwrap(),
    ]);
    assert!(!ok, "{out}");
    // The report is printed for review, then the refusal with its reasons.
    assert!(
        out.contains("take walk_1 aligned by detected (quality 0.00"),
        "{out}"
    );
    assert!(
        err.contains("sync quality 0.00, below the 0.20 a dataset accepts"),
        "{err}"
    );
    assert!(err.contains("matched 1 sync jump(s)"), "{err}");
    assert!(err.contains("same take"), "{err}");
    assert!(!aligned.exists(), "a refused alignment was written");
    // Asked to accept any quality, it writes the alignment.
    let (ok, _, err) = underfoot(&[
        "sync",
        mvnx.to_str().unwrap(),
        other.to_str().unwrap(),
        "--min-quality",
        "0",
        "--out",
        aligned.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(aligned.exists());
    // The take's own files: good, and the words of the docs, not Rust's.
    let (ok, out, err) = underfoot(&["sync", mvnx.to_str().unwrap(), own.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("suit force from centre-of-mass"), "{out}");
    assert!(out.contains("ppm; from "), "{out}");
    for rust in ["CentreOfMass", "WholeTake", "Jumps:", "SyncCsv"] {
        assert!(!out.contains(rust), "{rust} in {out}");
    }
}

#[test]
fn build_stats_validate_on_a_simulated_session() {
    let raw = tempfile::tempdir().unwrap();
    let ds = tempfile::tempdir().unwrap();
    let (raw_s, ds_s) = (raw.path().to_str().unwrap(), ds.path().to_str().unwrap());
    let (ok, _, err) = underfoot(&[
        "sim",
        "--out",
        raw_s,
        "--subjects",
        "2",
        "--activities",
        "walk",
        "--seconds",
        "6",
        "--seed",
        "4",
    ]);
    assert!(ok, "{err}");
    let (ok, out, err) = underfoot(&["build", raw_s, "--out", ds_s]);
    assert!(ok, "{err}");
    assert!(
        out.contains("2 takes built, 0 unchanged, 0 failed"),
        "{out}"
    );
    let (ok, out, err) = underfoot(&["validate", ds_s]);
    assert!(ok, "{err}");
    assert!(out.contains("sound"), "{out}");
    // A split chosen by the curator: S1 for testing, recorded and checked.
    let (ok, out, err) = underfoot(&["split", ds_s, "--test", "S1", "--seed", "2"]);
    assert!(ok, "{err}");
    assert!(out.contains("test:  S1 ("), "{out}");
    let splits: Value =
        serde_json::from_str(&std::fs::read_to_string(ds.path().join("splits.json")).unwrap())
            .unwrap();
    assert_eq!(splits["train_subjects"], serde_json::json!(["S2"]));
    assert_eq!(splits["plan"]["seed"], 2);
    let (ok, _, err) = underfoot(&["validate", ds_s]);
    assert!(ok, "{err}");
    let (ok, _, err) = underfoot(&["split", ds_s, "--test", "S9"]);
    assert!(!ok);
    assert!(
        err.contains("test subject \"S9\" is not in the dataset"),
        "{err}"
    );
    // A rebuild keeps the curator's split.
    let (ok, _, err) = underfoot(&["build", raw_s, "--out", ds_s]);
    assert!(ok, "{err}");
    let again: Value =
        serde_json::from_str(&std::fs::read_to_string(ds.path().join("splits.json")).unwrap())
            .unwrap();
    assert_eq!(again, splits);
    let (ok, json, err) = underfoot(&["stats", ds_s, "--json"]);
    assert!(ok, "{err}");
    let v: Value = serde_json::from_str(&json).unwrap();
    assert!(v["minutes"]["walk"]["S1"].as_f64().unwrap() > 0.05);
    assert_eq!(v["contact_ratio"].as_object().unwrap().len(), 4);
    // The figure: a PNG of 1200 x 500 (its IHDR's width and height).
    let png_path = ds.path().join("stats.png");
    let (ok, _, err) = underfoot(&["stats", ds_s, "--plot", png_path.to_str().unwrap()]);
    let no_font = !ok && err.contains("needs a TrueType font");
    if underfoot_external::Needs::named("cli::build_stats_validate_on_a_simulated_session (--plot)")
        .that(!no_font, err.trim())
        .check()
        .is_some()
    {
        assert!(ok, "{err}");
        let png = std::fs::read(&png_path).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        assert_eq!(&png[16..24], &[0, 0, 4, 176, 0, 0, 1, 244]);
    }
    // A broken dataset: non-zero exit naming the problem.
    std::fs::remove_file(ds.path().join("data/subject=S1/walk_1.parquet")).unwrap();
    let (ok, out, _) = underfoot(&["validate", ds_s]);
    assert!(!ok);
    assert!(out.contains("walk_1.parquet: missing"), "{out}");
}
