//! A rebuild is clean: a build into a folder holding another raw input's
//! dataset is refused unless told to update or overwrite it, neither leaves a
//! take of the other input behind, `validate` names any file or split subject
//! the tables do not list, a build in which every take failed is no dataset,
//! and every column carries its unit where Arrow readers look.

use std::path::Path;

use underfoot_dataset::build::{
    BuildOptions, Existing, Outcome, TABLE_UNITS, Written, build, build_dataset,
};
use underfoot_dataset::columns::column_units;
use underfoot_dataset::take::UNITS;
use underfoot_dataset::validate::validate;
use underfoot_dataset::{DatasetError, layout};
use underfoot_sim::session::simulate_session;
use underfoot_sim::{Activity, SessionConfig};

/// A simulated raw session of `subjects` subjects walking (and hopping, with
/// `hop`), 6 s a take.
fn raw(subjects: usize, hop: bool, seed: u64) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let mut activities = vec![Activity::Walk];
    if hop {
        activities.push(Activity::Hop);
    }
    let cfg = SessionConfig::new(subjects, activities, 6.0, seed);
    simulate_session(&cfg, dir.path(), 2, &mut |_| {}).unwrap();
    dir
}

fn options(existing: Existing) -> BuildOptions {
    BuildOptions {
        existing,
        ..BuildOptions::default()
    }
}

/// The take files under `dataset/data`, relative to it, sorted.
fn take_files(dataset: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for dir in std::fs::read_dir(dataset.join("data")).unwrap() {
        let dir = dir.unwrap().path();
        for f in std::fs::read_dir(&dir).unwrap() {
            let f = f.unwrap().path();
            out.push(
                f.strip_prefix(dataset.join("data"))
                    .unwrap()
                    .display()
                    .to_string(),
            );
        }
    }
    out.sort();
    out
}

fn info(dataset: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dataset.join(layout::INFO)).unwrap()).unwrap()
}

/// Siblings a replacement leaves beside the dataset (none once it is done).
fn leftovers(dataset: &Path) -> Vec<String> {
    std::fs::read_dir(dataset.parent().unwrap())
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("underfoot-"))
        .collect()
}

#[test]
fn another_raw_inputs_dataset_is_refused_then_overwritten_whole_or_updated() {
    let a = raw(2, true, 21);
    let b = raw(1, false, 22);
    let root = tempfile::tempdir().unwrap();
    let ds = root.path().join("ds");
    build(a.path(), &ds, &BuildOptions::default(), &mut |_, _, _| {}).unwrap();
    let a_files = take_files(&ds);
    assert_eq!(a_files.len(), 4, "{a_files:?}");
    let recorded = info(&ds)["raw_input"].clone();
    assert_eq!(
        recorded["path"],
        std::fs::canonicalize(a.path())
            .unwrap()
            .display()
            .to_string()
    );
    assert_eq!(recorded["subjects_csv_sha256"].as_str().unwrap().len(), 64);
    assert_eq!(recorded["takes"], 4);

    // Another raw input: refused, with what to pass; the dataset untouched.
    let e = build(b.path(), &ds, &BuildOptions::default(), &mut |_, _, _| {}).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, DatasetError::OutFolder { .. }), "{e:?}");
    assert!(
        text.contains("holds a dataset built from")
            && text.contains("--overwrite")
            && text.contains("--update"),
        "{text}"
    );
    assert_eq!(take_files(&ds), a_files);
    assert_eq!(validate(&ds), Vec::<String>::new());

    // --overwrite: B's takes only, A's split gone with A, nothing left beside.
    let done = build_dataset(
        b.path(),
        &ds,
        &options(Existing::Overwrite),
        &mut |_, _, _| {},
    )
    .unwrap();
    assert_eq!(done.written, Written::Replaced);
    assert_eq!(take_files(&ds), ["subject=S1/walk_1.parquet"]);
    assert_eq!(validate(&ds), Vec::<String>::new());
    assert!(leftovers(&ds).is_empty(), "{:?}", leftovers(&ds));
    let splits = underfoot_dataset::split::read_splits(&ds).unwrap().unwrap();
    assert_eq!(splits.train_subjects, ["S1"]);

    // --update from A again: B's take rebuilt from A's sources (another
    // input's take is never kept), A's others built, nothing of B's left.
    let done = build_dataset(a.path(), &ds, &options(Existing::Update), &mut |_, _, _| {}).unwrap();
    assert_eq!(done.written, Written::Updated { same_input: false });
    assert!(
        done.reports
            .iter()
            .all(|r| matches!(r.outcome, Outcome::Built { .. })),
        "{:?}",
        done.reports
    );
    assert_eq!(take_files(&ds), a_files);
    assert_eq!(validate(&ds), Vec::<String>::new());
}

#[test]
fn a_rebuild_of_the_same_raw_input_updates_in_place_and_deletes_what_its_list_lacks() {
    let a = raw(2, true, 23);
    let ds = tempfile::tempdir().unwrap();
    build(
        a.path(),
        ds.path(),
        &BuildOptions::default(),
        &mut |_, _, _| {},
    )
    .unwrap();
    // A take gone from the raw folder, and a subject's weight corrected in
    // subjects.csv (the vGRFs are divided by it).
    std::fs::remove_file(a.path().join("S2/xsens.mvnx/hop_1.mvnx")).unwrap();
    let csv_path = a.path().join("subjects.csv");
    let csv = std::fs::read_to_string(&csv_path).unwrap();
    let mut lines: Vec<String> = csv.lines().map(String::from).collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    let weight = header.iter().position(|h| *h == "Weight").unwrap();
    let mut row: Vec<String> = lines[1].split(',').map(String::from).collect();
    row[weight] = format!("{:.1}", row[weight].parse::<f64>().unwrap() + 5.0);
    lines[1] = row.join(",");
    std::fs::write(&csv_path, lines.join("\n") + "\n").unwrap();

    // Same raw folder: no flag needed.
    let done = build_dataset(
        a.path(),
        ds.path(),
        &BuildOptions::default(),
        &mut |_, _, _| {},
    )
    .unwrap();
    assert_eq!(done.written, Written::Updated { same_input: true });
    assert_eq!(done.removed, ["data/subject=S2/hop_1.parquet"]);
    let outcome = |s: &str, t: &str| {
        done.reports
            .iter()
            .find(|r| r.subject == s && r.take == t)
            .unwrap()
            .outcome
            .clone()
    };
    // S1's weight changed: rebuilt; S2's walk: kept.
    assert!(matches!(outcome("S1", "walk_1"), Outcome::Built { .. }));
    assert!(matches!(outcome("S1", "hop_1"), Outcome::Built { .. }));
    assert!(matches!(outcome("S2", "walk_1"), Outcome::Unchanged { .. }));
    assert_eq!(
        take_files(ds.path()),
        [
            "subject=S1/hop_1.parquet",
            "subject=S1/walk_1.parquet",
            "subject=S2/walk_1.parquet"
        ]
    );
    assert_eq!(validate(ds.path()), Vec::<String>::new());
    assert!(!ds.path().join(layout::BUILDING).exists());
}

#[test]
fn a_folder_that_is_not_a_dataset_is_refused_and_an_empty_one_is_built() {
    let a = raw(1, false, 24);
    let ds = tempfile::tempdir().unwrap();
    std::fs::write(ds.path().join("notes.txt"), "mine").unwrap();
    for existing in [Existing::SameInput, Existing::Update, Existing::Overwrite] {
        let e = build(a.path(), ds.path(), &options(existing), &mut |_, _, _| {}).unwrap_err();
        assert!(
            e.to_string().contains("not empty and not a dataset"),
            "{existing:?}: {e}"
        );
    }
    assert_eq!(
        std::fs::read_to_string(ds.path().join("notes.txt")).unwrap(),
        "mine"
    );
    // An empty folder (and an absent one) build without a flag.
    std::fs::remove_file(ds.path().join("notes.txt")).unwrap();
    build(
        a.path(),
        ds.path(),
        &BuildOptions::default(),
        &mut |_, _, _| {},
    )
    .unwrap();
    let absent = ds.path().join("nested");
    build(
        a.path(),
        &absent,
        &BuildOptions::default(),
        &mut |_, _, _| {},
    )
    .unwrap();
    assert_eq!(validate(&absent), Vec::<String>::new());
    // --overwrite never deletes what is not the dataset's.
    std::fs::write(absent.join("notes.txt"), "mine").unwrap();
    let e = build(
        a.path(),
        &absent,
        &options(Existing::Overwrite),
        &mut |_, _, _| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("notes.txt"), "{e}");
}

#[test]
fn validate_names_unlisted_take_files_and_split_subjects_the_dataset_lacks() {
    let a = raw(2, false, 25);
    let ds = tempfile::tempdir().unwrap();
    build(
        a.path(),
        ds.path(),
        &BuildOptions::default(),
        &mut |_, _, _| {},
    )
    .unwrap();
    assert_eq!(validate(ds.path()), Vec::<String>::new());
    // A take file no table lists (as another build would leave it).
    let stray = ds.path().join("data/subject=S9/run_1.parquet");
    std::fs::create_dir_all(stray.parent().unwrap()).unwrap();
    std::fs::copy(ds.path().join("data/subject=S1/walk_1.parquet"), &stray).unwrap();
    let problems = validate(ds.path());
    assert_eq!(problems.len(), 1, "{problems:?}");
    assert!(
        problems[0].contains("subject=S9/run_1.parquet: not a take of takes.parquet"),
        "{problems:?}"
    );
    std::fs::remove_dir_all(stray.parent().unwrap()).unwrap();
    // A split naming a subject the dataset does not have.
    let path = ds.path().join(layout::SPLITS);
    let mut splits: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    splits["train_subjects"]
        .as_array_mut()
        .unwrap()
        .push("S7".into());
    std::fs::write(&path, splits.to_string()).unwrap();
    let problems = validate(ds.path());
    assert_eq!(problems.len(), 1, "{problems:?}");
    assert!(
        problems[0].contains("names subject S7, which subjects.parquet does not have"),
        "{problems:?}"
    );
    // A build killed mid-way leaves its building.json: validate says so, and
    // the next build of the same raw input finishes the job.
    let raw_input = info(ds.path())["raw_input"].clone();
    std::fs::write(
        ds.path().join(layout::BUILDING),
        serde_json::json!({ "raw_input": raw_input }).to_string(),
    )
    .unwrap();
    let problems = validate(ds.path());
    assert!(
        problems.iter().any(|p| p.contains("did not finish")),
        "{problems:?}"
    );
    build(
        a.path(),
        ds.path(),
        &BuildOptions::default(),
        &mut |_, _, _| {},
    )
    .unwrap();
    assert_eq!(validate(ds.path()), Vec::<String>::new());
}

#[test]
fn a_build_in_which_every_take_failed_is_no_dataset() {
    let a = raw(1, false, 26);
    let mvnx = a.path().join("S1/xsens.mvnx/walk_1.mvnx");
    let whole = std::fs::read(&mvnx).unwrap();
    std::fs::write(&mvnx, &whole[..whole.len() / 2]).unwrap();
    let ds = tempfile::tempdir().unwrap();
    let e = build(
        a.path(),
        ds.path(),
        &BuildOptions::default(),
        &mut |_, _, _| {},
    )
    .unwrap_err();
    let text = e.to_string();
    assert!(
        text.starts_with("no take was built from")
            && text.contains("all 1 takes failed")
            && text.contains("walk_1.mvnx"),
        "{text}"
    );
    // Nothing written: the folder is as empty as it was.
    assert_eq!(std::fs::read_dir(ds.path()).unwrap().count(), 0);

    // A dataset whose takes.parquet lists no take: validate and stats say so.
    std::fs::write(&mvnx, &whole).unwrap();
    build(
        a.path(),
        ds.path(),
        &BuildOptions::default(),
        &mut |_, _, _| {},
    )
    .unwrap();
    let path = ds.path().join(layout::TAKES);
    let batch = underfoot_dataset::table::read(&path).unwrap().remove(0);
    let empty = batch.slice(0, 0);
    underfoot_dataset::table::write(
        &path,
        batch
            .schema()
            .fields()
            .iter()
            .map(|f| f.as_ref().clone())
            .collect(),
        empty.columns().to_vec(),
        parquet::file::properties::WriterProperties::default(),
    )
    .unwrap();
    let problems = validate(ds.path());
    assert!(
        problems
            .iter()
            .any(|p| p.contains("no take: not a dataset")),
        "{problems:?}"
    );
    let e = underfoot_dataset::stats::stats(ds.path()).unwrap_err();
    assert!(e.to_string().contains("nothing to count"), "{e}");
}

#[test]
fn a_folder_that_is_not_raw_says_so_once() {
    let not_raw = tempfile::tempdir().unwrap();
    let ds = tempfile::tempdir().unwrap();
    let e = build(
        not_raw.path(),
        ds.path(),
        &BuildOptions::default(),
        &mut |_, _, _| {},
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "no subjects.csv in {}: not an UnderPressure raw folder (nor a recorded session with session.json)",
            not_raw.path().display()
        )
    );
    let gone = not_raw.path().join("nowhere");
    let e = build(
        &gone,
        ds.path(),
        &BuildOptions::default(),
        &mut |_, _, _| {},
    )
    .unwrap_err();
    let text = e.to_string();
    assert_eq!(text.matches("os error 2").count(), 1, "{text}");
    assert!(!text.contains("line 0"), "{text}");
}

#[test]
fn every_column_carries_its_unit_as_arrow_field_metadata() {
    let a = raw(1, false, 27);
    let ds = tempfile::tempdir().unwrap();
    build(
        a.path(),
        ds.path(),
        &BuildOptions::default(),
        &mut |_, _, _| {},
    )
    .unwrap();
    let take = column_units(&ds.path().join("data/subject=S1/walk_1.parquet")).unwrap();
    assert_eq!(take.len(), UNITS.len());
    for (column, unit) in UNITS {
        let got = take.iter().find(|(c, _)| c == column).unwrap();
        assert_eq!(got.1.as_deref(), Some(unit), "{column}");
    }
    for table in [layout::TAKES, layout::SUBJECTS] {
        let units = column_units(&ds.path().join(table)).unwrap();
        for (column, unit) in &units {
            let want = TABLE_UNITS.iter().find(|(c, _)| c == column).map(|u| u.1);
            assert_eq!(unit.as_deref(), want, "{table} {column}");
        }
    }
    let takes = column_units(&ds.path().join(layout::TAKES)).unwrap();
    assert!(takes.contains(&("seconds".into(), Some("s".into()))));
    // `underfoot split` rewrites the tables and keeps their units.
    let plan = underfoot_dataset::split::SplitPlan::last_fraction(&["S1".into()], 0.0);
    underfoot_dataset::split::split_dataset(ds.path(), &plan).unwrap();
    let subjects = column_units(&ds.path().join(layout::SUBJECTS)).unwrap();
    assert!(subjects.contains(&("weight_kg".into(), Some("kg".into()))));
    let windows = column_units(&ds.path().join(layout::VALIDATION)).unwrap();
    assert_eq!(
        windows,
        [
            ("subject".into(), None),
            ("take".into(), None),
            ("start_frame".into(), Some("index at 100 Hz".into())),
            ("frames".into(), Some("frames at 100 Hz".into())),
        ]
    );
}
