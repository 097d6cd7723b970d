//! A dataset built from a simulated raw layout: the files, their schema and
//! metadata, incremental rebuilds, and a broken take reported while the build
//! goes on.

use std::fs::File;

use parquet::file::reader::{FileReader, SerializedFileReader};
use underfoot_dataset::build::{BuildOptions, Outcome, build};
use underfoot_dataset::take::COLUMNS;
use underfoot_sim::session::simulate_session;
use underfoot_sim::{Activity, SessionConfig};

#[test]
fn builds_reads_back_and_rebuilds_incrementally() {
    let raw = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let cfg = SessionConfig::new(2, vec![Activity::Walk, Activity::Hop], 8.0, 12);
    simulate_session(&cfg, raw.path(), 2, &mut |_| {}).unwrap();
    // A broken take: a truncated MVNX.
    let broken = raw.path().join("S2/xsens.mvnx/broken_1.mvnx");
    let whole = std::fs::read(raw.path().join("S2/xsens.mvnx/walk_1.mvnx")).unwrap();
    std::fs::write(&broken, &whole[..whole.len() / 2]).unwrap();
    std::fs::copy(
        raw.path().join("S2/moticon.txt/walk_1.txt"),
        raw.path().join("S2/moticon.txt/broken_1.txt"),
    )
    .unwrap();

    let options = BuildOptions::default();
    let reports = build(raw.path(), out.path(), &options, &mut |_, _, _| {}).unwrap();
    assert_eq!(reports.len(), 5);
    let failed: Vec<_> = reports
        .iter()
        .filter(|r| matches!(r.outcome, Outcome::Failed(_)))
        .collect();
    assert_eq!(failed.len(), 1);
    let Outcome::Failed(why) = &failed[0].outcome else {
        unreachable!()
    };
    assert!(
        why.contains("broken_1.mvnx") && why.contains("truncated"),
        "{why}"
    );
    assert!(!out.path().join("data/subject=S2/broken_1.parquet").exists());

    let path = out.path().join("data/subject=S1/walk_1.parquet");
    let reader = SerializedFileReader::new(File::open(&path).unwrap()).unwrap();
    let meta = reader.metadata().file_metadata();
    let names: Vec<String> = meta
        .schema_descr()
        .root_schema()
        .get_fields()
        .iter()
        .map(|f| f.name().to_string())
        .collect();
    // The take files' schema, in its order: every column, no other.
    let schema: Vec<&str> = COLUMNS.iter().map(|(name, _)| *name).collect();
    assert_eq!(names, schema);
    let kv = meta.key_value_metadata().unwrap();
    let json = kv
        .iter()
        .find(|k| k.key == "underfoot")
        .unwrap()
        .value
        .clone()
        .unwrap();
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["schema_version"], 4);
    // The metadata says which contact function made the labels.
    assert_eq!(v["contact_params"]["location_rescale"], "both-feet");
    assert_eq!(v["subject"]["id"], "S1");
    assert_eq!(v["activity"], "walk");
    assert_eq!(v["segments"].as_array().unwrap().len(), 23);
    assert_eq!(v["skeleton_offsets_m"].as_array().unwrap().len(), 23);
    assert_eq!(v["sources"].as_array().unwrap().len(), 2);
    assert_eq!(v["sources"][0]["sha256"].as_str().unwrap().len(), 64);
    assert!(v["sync"]["left_insole"]["offset_s"].is_number());
    let rows = meta.num_rows() as usize;
    let Outcome::Built { frames } = reports
        .iter()
        .find(|r| r.subject == "S1" && r.take == "walk_1")
        .unwrap()
        .outcome
    else {
        panic!("walk_1 not built")
    };
    assert_eq!(rows, frames);
    for f in ["info.json", "subjects.parquet", "takes.parquet"] {
        assert!(out.path().join(f).exists(), "{f}");
    }
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("info.json")).unwrap())
            .unwrap();
    assert_eq!(info["takes"], 4);
    assert_eq!(info["failed"], serde_json::json!(["S2/broken_1"]));

    assert_eq!(
        underfoot_dataset::validate::validate(out.path()),
        Vec::<String>::new()
    );

    // Validation windows: held out of the training export, exported on their own.
    let splits = underfoot_dataset::split::read_splits(out.path())
        .unwrap()
        .expect("the build writes splits.json");
    let n_val = info["validation_windows"].as_u64().unwrap() as usize;
    assert_eq!(n_val, splits.validation.len());
    // A tenth of the training frames, rounded up to whole 240-frame windows.
    assert!(
        splits.validation_frames >= splits.train_frames / 10
            && splits.validation_frames < splits.train_frames / 10 + 240,
        "{} validation frames of {} training frames",
        splits.validation_frames,
        splits.train_frames
    );
    use underfoot_dataset::export::ExportSplit;
    let opts = |split: ExportSplit| underfoot_dataset::export::ExportOptions {
        split,
        format: underfoot_dataset::export::ExportFormat::Npz,
        window: 240,
        stride: 120,
        shard_windows: 1000,
    };
    let ex = tempfile::tempdir().unwrap();
    let val =
        underfoot_dataset::export::export(out.path(), ex.path(), &opts(ExportSplit::Validation))
            .unwrap();
    assert_eq!(val.len(), 1);
    // An .npz is a zip of .npy files; its `start_frame.npy` holds one int32 per window.
    let bytes = std::fs::read(&val[0]).unwrap();
    assert!(bytes.starts_with(b"PK"));
    assert!(n_val <= info["frames"].as_u64().unwrap() as usize / 240);
    underfoot_dataset::export::export(out.path(), ex.path(), &opts(ExportSplit::Train)).unwrap();
    assert!(ex.path().join("train.npz").exists());

    // Nothing changed: nothing rebuilt. A changed source: that take alone.
    std::fs::remove_file(&broken).unwrap();
    let again = build(raw.path(), out.path(), &options, &mut |_, _, _| {}).unwrap();
    assert!(
        again
            .iter()
            .all(|r| matches!(r.outcome, Outcome::Unchanged { .. })),
        "{again:?}"
    );
    let text = raw.path().join("S1/moticon.txt/hop_1.txt");
    let mut t = std::fs::read_to_string(&text).unwrap();
    t = t.replacen("# Notes: ", "# Notes: edited ", 1);
    std::fs::write(&text, t).unwrap();
    let third = build(raw.path(), out.path(), &options, &mut |_, _, _| {}).unwrap();
    let rebuilt: Vec<_> = third
        .iter()
        .filter(|r| matches!(r.outcome, Outcome::Built { .. }))
        .map(|r| format!("{}/{}", r.subject, r.take))
        .collect();
    assert_eq!(rebuilt, ["S1/hop_1"]);

    // A take file gone: validation names it.
    std::fs::remove_file(out.path().join("data/subject=S2/hop_1.parquet")).unwrap();
    let problems = underfoot_dataset::validate::validate(out.path());
    assert_eq!(problems.len(), 1, "{problems:?}");
    assert!(
        problems[0].contains("subject=S2/hop_1.parquet: missing"),
        "{problems:?}"
    );
}

#[test]
fn an_insole_absent_from_a_whole_take_fails_its_build() {
    let raw = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let cfg = SessionConfig::new(1, vec![Activity::Walk], 8.0, 3);
    simulate_session(&cfg, raw.path(), 1, &mut |_| {}).unwrap();
    // The right insole's columns empty on every row, aligned by a sync.csv
    // (detection would already fail on the missing jumps).
    let text_path = raw.path().join("S1/moticon.txt/walk_1.txt");
    let text = std::fs::read_to_string(&text_path).unwrap();
    let mut right = Vec::new();
    let mut blanked = String::new();
    for line in text.lines() {
        if let Some(header) = line.strip_prefix("# time") {
            right = std::iter::once("time")
                .chain(header.split('\t').skip(1))
                .map(|c| c.starts_with("right"))
                .collect();
            blanked.push_str(line);
        } else if line.starts_with('#') || line.is_empty() {
            blanked.push_str(line);
        } else {
            let fields: Vec<&str> = line
                .split('\t')
                .enumerate()
                .map(|(i, f)| if right.get(i) == Some(&true) { "" } else { f })
                .collect();
            blanked.push_str(&fields.join("\t"));
        }
        blanked.push('\n');
    }
    assert!(right.iter().filter(|r| **r).count() >= 16);
    std::fs::write(&text_path, blanked).unwrap();
    std::fs::create_dir_all(raw.path().join("S1/sync.csv")).unwrap();
    std::fs::write(
        raw.path().join("S1/sync.csv/walk_1.csv"),
        "obj,start,stop\nmocap,600,2400\nleft_insole,300,1050\nright_insole,300,1050\n",
    )
    .unwrap();
    // Its only take failed: no dataset, and the error says why.
    let why = build(
        raw.path(),
        out.path(),
        &BuildOptions::default(),
        &mut |_, _, _| {},
    )
    .expect_err("built a take without its right insole")
    .to_string();
    assert!(
        why.contains("walk_1.txt") && why.contains("right insole has no sample"),
        "{why}"
    );
    assert!(!out.path().join("data/subject=S1/walk_1.parquet").exists());
}

/// The take files' schema is a contract with the people who read them: the
/// column table of docs/dataset.md, not the code's own list, is what it is
/// held to (names, order and widths; `a_left/right` is two columns).
#[test]
fn the_written_schema_is_the_documented_one() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/dataset.md");
    let doc = std::fs::read_to_string(path).unwrap();
    let table = doc
        .split("| column | width | unit, meaning |")
        .nth(1)
        .expect("docs/dataset.md has the take files' column table");
    let mut documented: Vec<(String, usize)> = Vec::new();
    for row in table.lines().skip(2).take_while(|l| l.starts_with('|')) {
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        // A width is a count of values per row, or a scalar's type.
        let width = match cells[2].split_whitespace().next().unwrap() {
            "int32" | "float64" | "bool" | "1" => 0,
            n => n.parse().unwrap(),
        };
        for name in cells[1].split(", ") {
            let name = name.trim_matches('`');
            match name.strip_suffix("_left/right") {
                Some(stem) => {
                    documented.push((format!("{stem}_left"), width));
                    documented.push((format!("{stem}_right"), width));
                }
                None => documented.push((name.to_string(), width)),
            }
        }
    }
    let written: Vec<(String, usize)> = COLUMNS.iter().map(|(n, w)| (n.to_string(), *w)).collect();
    assert_eq!(written, documented);
}
