//! A dataset we build reads in pyarrow and pandas without our code (hive
//! partitions as one table, fixed-size lists, units in the metadata, splits),
//! and so does an export of its training split.
//! `.ci/run` installs pyarrow and pandas; elsewhere the test skips with the reason.

use std::process::Command;

const SCRIPT: &str = r#"
import sys, json
import pyarrow.dataset as ds, pyarrow.parquet as pq, pandas as pd
root = sys.argv[1]
table = ds.dataset(root + "/data", format="parquet", partitioning="hive").to_table()
assert table.schema.field("position").type.list_size == 69
assert table.schema.field("orientation").type.list_size == 92
assert table.schema.field("vgrf_left").type.list_size == 16
assert sorted(set(table.column("subject").to_pylist())) == ["S1", "S2"]
takes = pq.read_table(root + "/takes.parquet").to_pandas()
assert set(takes["split"]) <= {"train", "test"}
assert takes["frames"].sum() == table.num_rows
meta = json.loads(pq.read_metadata(root + "/" + takes["path"][0]).metadata[b"underfoot"])
units = dict(meta["units"])
assert units["vgrf_left"].startswith("body-weight"), units
subjects = pd.read_parquet(root + "/subjects.parquet")
windows = pd.read_parquet(sys.argv[2] + "/data")
assert len(windows) > 0 and len(windows["position"][0]) == 240 * 69
assert "configs:" in open(sys.argv[2] + "/README.md").read()
import numpy as np
z = np.load(sys.argv[3] + "/train.npz")
assert z["position"].shape[1:] == (240, 69) and z["position"].dtype == np.float32
assert z["contact"].dtype == np.bool_ and z["contact"].shape[0] == len(windows)
assert str(z["subject"][0]).startswith("S")
assert np.allclose(z["vgrf"][0], np.stack(windows["vgrf"][0]).reshape(240, 32))
print(table.num_rows, len(takes), len(subjects), units["position"])
"#;

#[test]
fn pyarrow_reads_the_dataset() {
    let probe = Command::new("python3")
        .args(["-c", "import pyarrow, pandas"])
        .output();
    if !matches!(&probe, Ok(o) if o.status.success()) {
        eprintln!(
            "skipped: python3 with pyarrow and pandas is not available (pip install pyarrow pandas)"
        );
        return;
    }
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
    let o = Command::new("python3")
        .args(["-c", SCRIPT, out_s, export_s, npz_s])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    let fields: Vec<&str> = text.split_whitespace().collect();
    assert_eq!(fields[1], "4");
    assert_eq!(fields[2], "2");
}
