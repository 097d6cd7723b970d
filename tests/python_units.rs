//! The unit of every column is where Python users look: pyarrow's
//! `read_table(f).schema.field(name).metadata` on a take file, `takes.parquet`
//! and `subjects.parquet` shows `{b'unit': ...}`, the same unit as the
//! `underfoot` metadata's table. `.ci/run` installs pyarrow; elsewhere the
//! test skips with the reason (fails under `UNDERFOOT_REQUIRE_EXTERNAL=1`).

use std::process::Command;

const SCRIPT: &str = r#"
import sys, json
import pyarrow.parquet as pq
root = sys.argv[1]
take = root + "/data/subject=S1/walk_1.parquet"
schema = pq.read_table(take).schema
units = json.loads(pq.read_metadata(take).metadata[b"underfoot"])["units"]
assert len(units) == len(schema.names) == 22, (len(units), schema.names)
for name, unit in units:
    got = schema.field(name).metadata
    assert got == {b"unit": unit.encode()}, (name, got, unit)
takes = pq.read_table(root + "/takes.parquet").schema
assert takes.field("seconds").metadata == {b"unit": b"s"}, takes.field("seconds").metadata
assert takes.field("frames").metadata == {b"unit": b"frames at 100 Hz"}
assert not takes.field("subject").metadata
subjects = pq.read_table(root + "/subjects.parquet").schema
assert subjects.field("weight_kg").metadata == {b"unit": b"kg"}
assert subjects.field("height_cm").metadata == {b"unit": b"cm"}
print(schema.field("force_left").metadata[b"unit"].decode())
"#;

#[test]
fn pyarrow_shows_the_unit_of_every_column() {
    let Some(ext) = underfoot_external::needs!().python(&["pyarrow"]).check() else {
        return;
    };
    let raw = tempfile::tempdir().unwrap();
    let ds = tempfile::tempdir().unwrap();
    let (raw_s, ds_s) = (raw.path().to_str().unwrap(), ds.path().to_str().unwrap());
    let run = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_underfoot"))
            .args(args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    run(&[
        "sim",
        "--out",
        raw_s,
        "--subjects",
        "1",
        "--activities",
        "walk",
        "--seconds",
        "6",
        "--seed",
        "5",
    ]);
    run(&["build", raw_s, "--out", ds_s]);
    let o = ext.python().args(["-c", SCRIPT, ds_s]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        String::from_utf8(o.stdout).unwrap().trim(),
        "body-weight fraction"
    );
}
