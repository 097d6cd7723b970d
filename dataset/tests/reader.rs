//! A built dataset read back through `Dataset::open`: typed rows that agree
//! with what the build wrote, the split and validation windows, each take's
//! columns; and clear errors for a wrong width, a missing column, an unknown
//! split and a take whose subject is not in the subjects table.

use std::sync::Arc;

use arrow_array::{ArrayRef, StringArray};
use arrow_schema::{DataType, Field};
use parquet::file::properties::WriterProperties;
use underfoot_dataset::build::{BuildOptions, build};
use underfoot_dataset::split::read_splits;
use underfoot_dataset::table::{float_list, read, read_columns, write};
use underfoot_dataset::{Dataset, Split, layout};
use underfoot_sim::session::{session_subjects, simulate_session};
use underfoot_sim::{Activity, SessionConfig};

fn built() -> (tempfile::TempDir, tempfile::TempDir) {
    let raw = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let cfg = SessionConfig::new(3, vec![Activity::Walk], 6.0, 5);
    simulate_session(&cfg, raw.path(), 2, &mut |_| {}).unwrap();
    build(
        raw.path(),
        out.path(),
        &BuildOptions::default(),
        &mut |_, _, _| {},
    )
    .unwrap();
    (raw, out)
}

/// Rewrites `takes.parquet` with its string column `name` replaced.
fn replace_column(dir: &std::path::Path, name: &str, f: impl Fn(&str) -> String) {
    let path = dir.join(layout::TAKES);
    let batch = read(&path).unwrap().remove(0);
    let schema = batch.schema();
    let at = schema.index_of(name).unwrap();
    let mut columns: Vec<ArrayRef> = batch.columns().to_vec();
    let old = batch
        .column(at)
        .as_any()
        .downcast_ref::<StringArray>()
        .unwrap();
    columns[at] = Arc::new(StringArray::from(
        old.iter().map(|v| f(v.unwrap())).collect::<Vec<_>>(),
    ));
    let fields = schema.fields().iter().map(|f| f.as_ref().clone()).collect();
    write(&path, fields, columns, WriterProperties::default()).unwrap();
}

#[test]
fn a_dataset_reads_back_as_typed_rows() {
    let (_raw, out) = built();
    let d = Dataset::open(out.path()).unwrap();
    // The simulator's three subjects, the last of them held out for testing
    // (the default 30 % of 3 rounds to 1).
    let people = session_subjects(3, 5);
    let ids: Vec<&str> = d.subjects().iter().map(|s| s.id.as_str()).collect();
    assert_eq!(ids, ["S1", "S2", "S3"]);
    for (row, person) in d.subjects().iter().zip(&people) {
        // subjects.csv holds the weight to 0.1 kg.
        assert!((row.weight_kg - f64::from(person.subject.weight_kg)).abs() < 0.051);
        assert_eq!(row.insole_size, person.subject.insole_size);
    }
    let split: Vec<Split> = d.subjects().iter().map(|s| s.split).collect();
    assert_eq!(split, [Split::Train, Split::Train, Split::Test]);
    assert_eq!(d.takes().len(), 3);
    assert_eq!(d.split(Split::Train).count(), 2);
    let row = d.find("S3", "walk_1").unwrap();
    assert_eq!((row.split, row.activity.as_str()), (Split::Test, "walk"));
    assert_eq!(
        std::path::Path::new(&row.path),
        layout::take_file("S3", "walk_1")
    );
    let splits = read_splits(out.path()).unwrap().unwrap();
    assert_eq!(d.validation_windows(), &splits.validation[..]);
    assert!(!d.validation_windows().is_empty());
    for t in d.takes() {
        let c = d.take(t).unwrap();
        assert_eq!(c.frames, t.frames, "{}/{}", t.subject, t.take);
        assert_eq!(c.position.len(), 69 * t.frames);
        assert_eq!(c.orientation.len(), 92 * t.frames);
        assert_eq!(c.vgrf[1].len(), 16 * t.frames);
        assert_eq!(c.cop_mm[0].len(), 2 * t.frames);
        assert!((t.seconds - t.frames as f64 / 100.0).abs() < 1e-9);
    }
}

#[test]
fn a_bad_split_or_an_unknown_subject_names_the_file() {
    let (_raw, out) = built();
    replace_column(out.path(), "split", |s| {
        if s == "test" { "dev".into() } else { s.into() }
    });
    let e = Dataset::open(out.path()).unwrap_err().to_string();
    assert!(
        e.contains("takes.parquet") && e.contains("row 2: split \"dev\" is neither train nor test"),
        "{e}"
    );
    replace_column(out.path(), "split", |s| {
        if s == "dev" { "test".into() } else { s.into() }
    });
    replace_column(out.path(), "subject", |s| {
        if s == "S2" { "S9".into() } else { s.into() }
    });
    let e = Dataset::open(out.path()).unwrap_err().to_string();
    assert!(
        e.contains("takes.parquet") && e.contains("subject S9 is not in subjects.parquet"),
        "{e}"
    );
    let e = Dataset::open(&out.path().join("data"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a dataset folder (no takes.parquet)"), "{e}");
}

#[test]
fn a_wrong_width_or_a_missing_column_is_an_error_naming_the_file_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("take.parquet");
    let (pf, pa) = float_list("position", 60, vec![0.0; 120]);
    let flag: ArrayRef = Arc::new(arrow_array::BooleanArray::from(vec![true, false]));
    write(
        &path,
        vec![pf, Field::new("filled_left", DataType::Boolean, false)],
        vec![pa, flag],
        WriterProperties::default(),
    )
    .unwrap();
    let e = read_columns(&path, &["position"], &[("position", 69)])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("take.parquet")
            && e.contains("column \"position\" has 60 values per frame, expected 69"),
        "{e}"
    );
    let e = read_columns(&path, &["orientation"], &[])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("no column \"orientation\" (the file has position, filled_left)"),
        "{e}"
    );
    // The projection reads only what is asked for.
    let b = read_columns(&path, &["filled_left"], &[]).unwrap();
    assert_eq!(b[0].num_columns(), 1);
    assert_eq!(b[0].num_rows(), 2);
    // The take reader checks every width of a take file.
    let e = underfoot_dataset::columns::read_take_columns(&path)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no column \"orientation\""), "{e}");
}
