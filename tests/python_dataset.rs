//! A dataset we build reads in pyarrow and pandas without our code (hive
//! partitions as one table, fixed-size lists, units in the metadata, splits),
//! and so does an export of its training split.
//! `.ci/run` installs pyarrow and pandas; elsewhere the test skips with the reason
//! (fails under `UNDERFOOT_REQUIRE_EXTERNAL=1`).

use std::process::Command;

const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/read_dataset.py");

#[test]
fn pyarrow_reads_the_dataset() {
    let Some(ext) = underfoot_external::needs!()
        .python(&["pyarrow", "pandas"])
        .check()
    else {
        return;
    };
    let raw = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let bin = env!("CARGO_BIN_EXE_underfoot");
    let run = |args: &[&str]| {
        let o = Command::new(bin).args(args).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let (raw_s, out_s) = (raw.path().to_str().unwrap(), out.path().to_str().unwrap());
    run(&[
        "sim",
        "--out",
        raw_s,
        "--subjects",
        "2",
        "--activities",
        "walk,run",
        "--seconds",
        "8",
        "--seed",
        "9",
    ]);
    run(&["build", raw_s, "--out", out_s]);
    run(&["split", out_s, "--test", "S1", "--seed", "3"]);
    run(&["validate", out_s]);
    let export = tempfile::tempdir().unwrap();
    let export_s = export.path().to_str().unwrap();
    run(&[
        "export",
        out_s,
        "--split",
        "train",
        "--out",
        export_s,
        "--shard-windows",
        "4",
    ]);
    let shards: Vec<String> = std::fs::read_dir(export.path().join("data"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        shards
            .iter()
            .all(|s| s.starts_with("train-") && s.contains("-of-")),
        "{shards:?}"
    );
    let npz = tempfile::tempdir().unwrap();
    let npz_s = npz.path().to_str().unwrap();
    run(&[
        "export", out_s, "--split", "train", "--out", npz_s, "--format", "npz",
    ]);
    let o = ext
        .python()
        .args([SCRIPT, out_s, export_s, npz_s, "S1"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    let fields: Vec<&str> = text.split_whitespace().collect();
    assert_eq!(fields[1], "4");
    assert_eq!(fields[2], "2");
}
