//! `underfoot eval` as a user runs it on checkpoints of `underfoot train`:
//! it refuses a checkpoint on subjects it trained on, labels each row by its
//! run, carries each row's provenance into `report.json`, and evaluates a
//! checkpoint that does not say what it trained on with a note. The
//! thresholds baseline keeps it quick: its checkpoints are written by the
//! same code as the networks'.

use std::path::Path;

use crate::common;

use common::run_underfoot as underfoot;

fn ok(args: &[&str]) -> (String, String) {
    let (ok, out, err) = underfoot(args);
    assert!(ok, "underfoot {}: {err}", args.join(" "));
    (out, err)
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn eval_refuses_a_leak_labels_rows_by_run_and_notes_an_unrecorded_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let p = |s: &str| dir.path().join(s).display().to_string();
    ok(&[
        "sim",
        "--out",
        &p("raw"),
        "--subjects",
        "3",
        "--activities",
        "walk",
        "--seconds",
        "8",
        "--seed",
        "21",
    ]);
    ok(&["build", &p("raw"), "--out", &p("ds")]);
    ok(&["split", &p("ds"), "--test", "S3", "--val-fraction", "0.2"]);
    for run in ["runs/ot-a", "runs/ot-b"] {
        ok(&["train", &p("ds"), "--model", "thresholds", "--out", &p(run)]);
    }

    // On the training split: refused before anything is evaluated, naming
    // the subjects it trained on.
    let (refused, _, err) = underfoot(&[
        "eval",
        &p("runs/ot-a"),
        &p("ds"),
        "--split",
        "train",
        "--out",
        &p("leak"),
    ]);
    assert!(!refused, "a leak was evaluated");
    assert!(
        err.contains(&format!(
            "checkpoint {} (run ot-a) trained or validated on subject(s) S1, S2 of split train of {}",
            p("runs/ot-a"),
            p("ds")
        )) && err.contains("--allow-leak"),
        "{err}"
    );
    assert!(!dir.path().join("leak/report.json").exists());
    // Told to: evaluated, the row marked.
    let (_, err) = ok(&[
        "eval",
        &p("runs/ot-a"),
        &p("ds"),
        "--split",
        "train",
        "--allow-leak",
        "--out",
        &p("leak"),
    ]);
    assert!(err.contains("evaluated anyway (--allow-leak)"), "{err}");
    let r = json(&dir.path().join("leak/report.json"));
    assert_eq!(
        r["models"][0]["leaked_subjects"],
        serde_json::json!(["S1", "S2"])
    );
    let md = std::fs::read_to_string(dir.path().join("leak/report.md")).unwrap();
    assert!(
        md.contains("**OT (thresholds) — run ot-a** was evaluated on subject(s) it trained or validated on (S1, S2)"),
        "{md}"
    );

    // A checkpoint as `import-torch` or an older version writes it: no
    // provenance. Evaluated with a note, labelled by its folder.
    let old = dir.path().join("old");
    std::fs::create_dir(&old).unwrap();
    let mut meta = json(&dir.path().join("runs/ot-a/best.json"));
    meta.as_object_mut().unwrap().remove("provenance");
    std::fs::write(old.join("best.json"), meta.to_string()).unwrap();

    // The test split: two runs of the same model are two rows, each with
    // its run and provenance.
    let (out, err) = ok(&[
        "eval",
        &p("runs/ot-a"),
        &p("runs/ot-b"),
        &p("old"),
        &p("ds"),
        "--out",
        &p("report"),
    ]);
    assert!(
        err.contains(&format!(
            "note: {} does not record what it was trained on",
            p("old")
        )),
        "{err}"
    );
    for label in ["ot-a", "ot-b", "old"] {
        assert!(
            out.contains(&format!("| OT (thresholds) — run {label} |")),
            "{out}"
        );
    }
    let r = json(&dir.path().join("report/report.json"));
    let rows = r["models"].as_array().unwrap();
    assert_eq!(rows.len(), 3);
    let takes = &r["dataset_origin"]["takes_sha256"];
    assert_eq!(takes.as_str().unwrap().len(), 64);
    for (row, run) in rows.iter().zip(["ot-a", "ot-b"]) {
        assert_eq!(row["model"], format!("OT (thresholds) — run {run}"));
        assert_eq!(row["run"], run);
        assert_eq!(row["checkpoint"], p(&format!("runs/{run}")));
        let prov = &row["provenance"];
        assert_eq!(prov["run"], run);
        assert_eq!(prov["split"], "train");
        assert_eq!(prov["training_subjects"], serde_json::json!(["S1", "S2"]));
        assert_eq!(&prov["dataset"]["takes_sha256"], takes);
        assert_eq!(
            prov["dataset"]["split_plan"]["test_subjects"],
            serde_json::json!(["S3"])
        );
        assert_eq!(row["leaked_subjects"], serde_json::json!([]));
    }
    assert!(rows[2]["provenance"].is_null());
    assert_eq!(rows[2]["run"], "old");

    // The same run given twice: the rows are told apart by path.
    let best = p("runs/ot-a/best.json");
    let (out, _) = ok(&[
        "eval",
        &p("runs/ot-a"),
        &best,
        &p("ds"),
        "--out",
        &p("twice"),
    ]);
    assert!(
        out.contains(&format!("| OT (thresholds) — {} |", p("runs/ot-a")))
            && out.contains(&format!("| OT (thresholds) — {best} |")),
        "{out}"
    );
}
