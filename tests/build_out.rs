//! `underfoot build`, `validate` and `stats` on the mistakes users make: a
//! build into another raw input's dataset, a folder that is not a raw
//! session, a build in which every take failed.

use crate::common;

use common::run_underfoot as underfoot;

/// A simulated raw session: `subjects` subjects walking 6 s, seeded.
fn sim(subjects: &str, seed: &str) -> tempfile::TempDir {
    let raw = tempfile::tempdir().unwrap();
    let (ok, _, err) = underfoot(&[
        "sim",
        "--out",
        raw.path().to_str().unwrap(),
        "--subjects",
        subjects,
        "--activities",
        "walk",
        "--seconds",
        "6",
        "--seed",
        seed,
    ]);
    assert!(ok, "{err}");
    raw
}

fn take_files(dataset: &std::path::Path) -> Vec<String> {
    let mut out = Vec::new();
    for dir in std::fs::read_dir(dataset.join("data")).unwrap() {
        for f in std::fs::read_dir(dir.unwrap().path()).unwrap() {
            let f = f.unwrap().path();
            out.push(f.strip_prefix(dataset).unwrap().display().to_string());
        }
    }
    out.sort();
    out
}

#[test]
fn build_into_another_raw_inputs_dataset_is_refused_unless_overwrite_or_update() {
    let a = sim("2", "31");
    let b = sim("1", "32");
    let root = tempfile::tempdir().unwrap();
    let ds = root.path().join("ds");
    let (a_s, b_s, ds_s) = (
        a.path().to_str().unwrap(),
        b.path().to_str().unwrap(),
        ds.to_str().unwrap(),
    );
    let (ok, _, err) = underfoot(&["build", a_s, "--out", ds_s]);
    assert!(ok, "{err}");
    let (ok, _, err) = underfoot(&["split", ds_s, "--test", "S2"]);
    assert!(ok, "{err}");
    // The same raw folder again: updated in place without a flag.
    let (ok, out, err) = underfoot(&["build", a_s, "--out", ds_s]);
    assert!(ok, "{err}");
    assert!(out.contains("0 takes built, 2 unchanged"), "{out}");

    let (ok, _, err) = underfoot(&["build", b_s, "--out", ds_s]);
    assert!(!ok, "built another raw input into a dataset");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("holds a dataset built from") && err.contains("--overwrite"),
        "{err}"
    );
    assert_eq!(take_files(&ds).len(), 2);

    let (ok, out, err) = underfoot(&["build", b_s, "--out", ds_s, "--overwrite"]);
    assert!(ok, "{err}");
    assert!(out.contains("replaced the dataset"), "{out}");
    assert_eq!(take_files(&ds), ["data/subject=S1/walk_1.parquet"]);
    let (ok, out, err) = underfoot(&["validate", ds_s]);
    assert!(ok, "{out}{err}");

    // --update from A: B's take rebuilt from A's sources, S2's built.
    let (ok, out, err) = underfoot(&["build", a_s, "--out", ds_s, "--update"]);
    assert!(ok, "{err}");
    assert!(out.contains("2 takes built, 0 unchanged"), "{out}");
    let (ok, out, err) = underfoot(&["validate", ds_s]);
    assert!(ok, "{out}{err}");

    // A take file no table lists: validate fails naming it.
    let stray = ds.join("data/subject=S3/walk_1.parquet");
    std::fs::create_dir_all(stray.parent().unwrap()).unwrap();
    std::fs::copy(ds.join("data/subject=S1/walk_1.parquet"), &stray).unwrap();
    let (ok, out, _) = underfoot(&["validate", ds_s]);
    assert!(!ok);
    assert!(
        out.contains("subject=S3/walk_1.parquet: not a take of takes.parquet"),
        "{out}"
    );
    let (ok, _, err) = underfoot(&["build", a_s, "--out", ds_s, "--overwrite", "--update"]);
    assert!(!ok);
    assert!(err.contains("cannot be used with"), "{err}");
}

#[test]
fn build_of_a_folder_that_is_not_raw_says_so_once() {
    let not_raw = tempfile::tempdir().unwrap();
    let ds = tempfile::tempdir().unwrap();
    let (ok, _, err) = underfoot(&[
        "build",
        not_raw.path().to_str().unwrap(),
        "--out",
        ds.path().to_str().unwrap(),
    ]);
    assert!(!ok);
    assert_eq!(
        err,
        format!(
            "error: no subjects.csv in {}: not an UnderPressure raw folder (nor a recorded session with session.json)\n",
            not_raw.path().display()
        )
    );
    let gone = not_raw.path().join("nowhere");
    let (ok, _, err) = underfoot(&[
        "build",
        gone.to_str().unwrap(),
        "--out",
        ds.path().to_str().unwrap(),
    ]);
    assert!(!ok);
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    assert!(!err.contains("line 0"), "{err}");
}

#[test]
fn a_build_in_which_every_take_failed_is_not_a_dataset() {
    let a = sim("1", "33");
    let mvnx = a.path().join("S1/xsens.mvnx/walk_1.mvnx");
    let whole = std::fs::read(&mvnx).unwrap();
    std::fs::write(&mvnx, &whole[..whole.len() / 2]).unwrap();
    let ds = tempfile::tempdir().unwrap();
    let (a_s, ds_s) = (a.path().to_str().unwrap(), ds.path().to_str().unwrap());
    let (ok, _, err) = underfoot(&["build", a_s, "--out", ds_s]);
    assert!(!ok);
    assert!(
        err.contains("no take was built from") && err.contains("all 1 takes failed"),
        "{err}"
    );
    let (ok, out, err) = underfoot(&["validate", ds_s]);
    assert!(!ok, "{out}");
    assert!(err.contains("problem"), "{err}");

    // A dataset whose takes.parquet lists no take: validate and stats refuse it.
    std::fs::write(&mvnx, &whole).unwrap();
    let (ok, _, err) = underfoot(&["build", a_s, "--out", ds_s]);
    assert!(ok, "{err}");
    let path = ds.path().join("takes.parquet");
    let batch = underfoot_dataset::table::read(&path).unwrap().remove(0);
    underfoot_dataset::table::write(
        &path,
        batch
            .schema()
            .fields()
            .iter()
            .map(|f| f.as_ref().clone())
            .collect(),
        batch.slice(0, 0).columns().to_vec(),
        Default::default(),
    )
    .unwrap();
    let (ok, out, _) = underfoot(&["validate", ds_s]);
    assert!(!ok);
    assert!(out.contains("no take: not a dataset"), "{out}");
    let (ok, out, err) = underfoot(&["stats", ds_s]);
    assert!(!ok, "{out}");
    assert!(!out.contains("-0.00"), "{out}");
    assert!(err.contains("nothing to count"), "{err}");
}
