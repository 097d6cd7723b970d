//! Checking a built dataset: schema, metadata, units, ranges, NaNs and leaks
//! between splits. Every problem is listed with the file it is in.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::path::{Path, PathBuf};

use arrow_array::{
    Array, BooleanArray, FixedSizeListArray, Float32Array, Float64Array, Int32Array, RecordBatch,
    StringArray,
};
use parquet::file::metadata::KeyValue;
use parquet::file::reader::{FileReader, SerializedFileReader};

use crate::layout;
use crate::take::{COLUMNS, SCHEMA_VERSION, UNITS};
use crate::take_metadata;

fn read(path: &Path) -> Result<Vec<RecordBatch>, String> {
    crate::table::read(path).map_err(|e| e.to_string())
}

fn strings(batches: &[RecordBatch], name: &str) -> Option<Vec<String>> {
    let mut out = Vec::new();
    for b in batches {
        let c = b
            .column_by_name(name)?
            .as_any()
            .downcast_ref::<StringArray>()?;
        out.extend((0..c.len()).map(|i| c.value(i).to_string()));
    }
    Some(out)
}

/// Every problem found in the dataset at `root`; empty when it is sound.
pub fn validate(root: &Path) -> Vec<String> {
    let mut problems = Vec::new();
    let info_path = root.join(layout::INFO);
    match std::fs::read_to_string(&info_path).map(|t| serde_json::from_str::<serde_json::Value>(&t))
    {
        Ok(Ok(v)) if v["schema_version"] == SCHEMA_VERSION => {
            if v.get("raw_input").is_none() {
                problems.push(format!(
                    "{}: no raw_input (which raw folder the dataset was built from)",
                    info_path.display()
                ));
            }
        }
        Ok(Ok(v)) => problems.push(format!(
            "{}: schema version {} (expected {SCHEMA_VERSION})",
            info_path.display(),
            v["schema_version"]
        )),
        Ok(Err(e)) => problems.push(format!("{}: {e}", info_path.display())),
        Err(e) => problems.push(format!("{}: {e}", info_path.display())),
    }
    let building = root.join(layout::BUILDING);
    if building.exists() {
        problems.push(format!(
            "{}: a build into this folder did not finish (killed?): its tables and take files may disagree; run the build again",
            building.display()
        ));
    }
    let subjects = match read(&root.join(layout::SUBJECTS)) {
        Ok(b) => b,
        Err(e) => {
            problems.push(e);
            return problems;
        }
    };
    let takes = match read(&root.join(layout::TAKES)) {
        Ok(b) => b,
        Err(e) => {
            problems.push(e);
            return problems;
        }
    };
    let subject_split: BTreeMap<String, String> =
        match (strings(&subjects, "id"), strings(&subjects, "split")) {
            (Some(ids), Some(splits)) => ids.into_iter().zip(splits).collect(),
            _ => {
                problems.push("subjects.parquet: no id or split column".into());
                BTreeMap::new()
            }
        };
    let (Some(t_subject), Some(t_take), Some(t_path), Some(t_split)) = (
        strings(&takes, "subject"),
        strings(&takes, "take"),
        strings(&takes, "path"),
        strings(&takes, "split"),
    ) else {
        problems.push("takes.parquet: missing subject, take, path or split column".into());
        return problems;
    };
    if t_subject.is_empty() {
        problems.push(format!(
            "{}: no take: not a dataset (every take failed to build, or the raw folder had none)",
            root.join(layout::TAKES).display()
        ));
    }
    let frames: BTreeMap<(String, String), usize> = crate::split::dataset_takes(root)
        .map(|t| t.into_iter().map(|(s, k, f)| ((s, k), f)).collect())
        .unwrap_or_default();
    for i in 0..t_subject.len() {
        // A subject's takes all sit in its split: no subject leaks between splits.
        match subject_split.get(&t_subject[i]) {
            Some(s) if *s == t_split[i] => {}
            Some(s) => problems.push(format!(
                "takes.parquet: {}/{} is in {} but subject {} is in {s}",
                t_subject[i], t_take[i], t_split[i], t_subject[i]
            )),
            None => problems.push(format!(
                "takes.parquet: subject {} is not in subjects.parquet",
                t_subject[i]
            )),
        }
        let listed = frames.get(&(t_subject[i].clone(), t_take[i].clone()));
        problems.extend(check_take(&root.join(&t_path[i]), listed.copied()));
    }
    problems.extend(check_unlisted(root, &t_path));
    problems.extend(check_splits(root, &subject_split, &frames));
    problems
}

/// Every file under `data/` that `takes.parquet` does not list: pyarrow and
/// DuckDB read the whole folder as the dataset, so a file left there by
/// another build (or a killed write) would be read as part of this one.
fn check_unlisted(root: &Path, listed: &[String]) -> Vec<String> {
    let listed: BTreeSet<PathBuf> = listed.iter().map(PathBuf::from).collect();
    let mut files = Vec::new();
    let mut stack = vec![root.join(layout::DATA)];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for p in entries.filter_map(|e| e.ok()).map(|e| e.path()) {
            if p.is_dir() {
                stack.push(p);
            } else {
                files.push(p);
            }
        }
    }
    files.sort();
    files
        .into_iter()
        .filter(|p| !listed.contains(p.strip_prefix(root).unwrap_or(p)))
        .map(|p| {
            format!(
                "{}: not a take of takes.parquet, yet readers of {} read it (left by another build? build with --update or --overwrite, or delete it)",
                p.display(),
                layout::DATA
            )
        })
        .collect()
}

/// `splits.json` agrees with the tables, no test subject trains, and the
/// validation windows are inside training takes without overlapping.
fn check_splits(
    root: &Path,
    subject_split: &BTreeMap<String, String>,
    frames: &BTreeMap<(String, String), usize>,
) -> Vec<String> {
    let name = root.join(layout::SPLITS).display().to_string();
    let splits = match crate::split::read_splits(root) {
        Ok(Some(s)) => s,
        Ok(None) => return vec![format!("{name}: missing")],
        Err(e) => return vec![e.to_string()],
    };
    let mut problems = Vec::new();
    // A split kept from another build would train on people this dataset
    // does not have.
    let named: BTreeSet<&String> = splits
        .train_subjects
        .iter()
        .chain(&splits.test_subjects)
        .chain(&splits.plan.test_subjects)
        .chain(splits.validation.iter().map(|w| &w.subject))
        .collect();
    for s in named {
        if !subject_split.contains_key(s) {
            problems.push(format!(
                "{name}: names subject {s}, which subjects.parquet does not have (a split of another dataset? run underfoot split)"
            ));
        }
    }
    for s in &splits.test_subjects {
        if splits.train_subjects.contains(s) {
            problems.push(format!("{name}: subject {s} is in both train and test"));
        }
    }
    for (id, split) in subject_split {
        if splits.split_of(id).as_str() != split {
            problems.push(format!(
                "{name}: subject {id} is {} but subjects.parquet says {split}",
                splits.split_of(id)
            ));
        }
    }
    let mut previous: Option<&crate::split::ValidationWindow> = None;
    for w in &splits.validation {
        if splits.split_of(&w.subject) != crate::split::Split::Train {
            problems.push(format!(
                "{name}: validation window {}/{}@{} is from test subject {}",
                w.subject, w.take, w.start_frame, w.subject
            ));
        }
        match frames.get(&(w.subject.clone(), w.take.clone())) {
            Some(&n) if w.start_frame + w.frames <= n => {}
            Some(&n) => problems.push(format!(
                "{name}: validation window {}/{}@{} of {} frames runs past the take's {n}",
                w.subject, w.take, w.start_frame, w.frames
            )),
            None => problems.push(format!(
                "{name}: validation window on {}/{}, which is not in takes.parquet",
                w.subject, w.take
            )),
        }
        if let Some(p) = previous
            && p.subject == w.subject
            && p.take == w.take
            && p.start_frame + p.frames > w.start_frame
        {
            problems.push(format!(
                "{name}: validation windows {}/{}@{} and @{} overlap",
                w.subject, w.take, p.start_frame, w.start_frame
            ));
        }
        previous = Some(w);
    }
    problems
}

/// Every problem of one take file: metadata, schema, units, frame numbering,
/// time stamps, value ranges, quaternion norms, and its rows against the
/// `listed_frames` of `takes.parquet`.
fn check_take(path: &Path, listed_frames: Option<usize>) -> Vec<String> {
    let name = path.display().to_string();
    let Ok(file) = File::open(path) else {
        return vec![format!("{name}: missing")];
    };
    let Ok(reader) = SerializedFileReader::new(file) else {
        return vec![format!("{name}: not a Parquet file")];
    };
    let meta = reader.metadata().file_metadata();
    let mut problems = check_metadata(&name, meta.key_value_metadata());
    if let Some(n) = listed_frames
        && n as i64 != meta.num_rows()
    {
        problems.push(format!(
            "{name}: {} frames, but takes.parquet lists {n}",
            meta.num_rows()
        ));
    }
    problems.extend(check_field_units(path, &name));
    let batches = match read(path) {
        Ok(b) => b,
        Err(e) => return vec![e],
    };
    let mut order = FrameOrder {
        next_frame: 0,
        last_time: f64::NEG_INFINITY,
    };
    for b in &batches {
        check_schema(&name, b, &mut problems);
        order.check(&name, b, &mut problems);
        check_ranges(&name, b, &mut problems);
        check_quaternions(&name, b, &mut problems);
    }
    if order.next_frame as i64 != meta.num_rows() {
        problems.push(format!(
            "{name}: {} frames read, {} in the footer",
            order.next_frame,
            meta.num_rows()
        ));
    }
    problems
}

/// The `underfoot` metadata: it reads as a take's ([`take_metadata`]: every
/// key present and well formed), with a unit for every column.
fn check_metadata(name: &str, kv: Option<&Vec<KeyValue>>) -> Vec<String> {
    let metadata = match take_metadata::from_key_value(name, kv) {
        Ok(m) => m,
        Err(e) => return vec![e.to_string()],
    };
    UNITS
        .iter()
        .filter(|(col, _)| !metadata.units.iter().any(|(c, _)| c == col))
        .map(|(col, _)| format!("{name}: metadata gives no unit for {col}"))
        .collect()
}

/// Every column's Arrow field metadata `unit`, as [`UNITS`] gives it.
fn check_field_units(path: &Path, name: &str) -> Vec<String> {
    let units = match crate::columns::column_units(path) {
        Ok(u) => u,
        Err(e) => return vec![e.to_string()],
    };
    let mut problems = Vec::new();
    for (col, unit) in UNITS {
        match units.iter().find(|(c, _)| c == col) {
            Some((_, Some(u))) if u == unit => {}
            Some((_, Some(u))) => problems.push(format!(
                "{name}: column {col}'s field metadata says unit {u:?}, expected {unit:?}"
            )),
            Some((_, None)) => problems.push(format!(
                "{name}: column {col} has no unit in its field metadata"
            )),
            // A missing column is check_schema's to say.
            None => {}
        }
    }
    problems
}

/// Every column of [`COLUMNS`] present with its type and list width.
fn check_schema(name: &str, b: &RecordBatch, problems: &mut Vec<String>) {
    for (col, width) in COLUMNS {
        let Some(c) = b.column_by_name(col) else {
            problems.push(format!("{name}: no column {col}"));
            continue;
        };
        let ok = match width {
            0 => {
                c.as_any().is::<Int32Array>()
                    || c.as_any().is::<Float64Array>()
                    || c.as_any().is::<Float32Array>()
                    || c.as_any().is::<BooleanArray>()
            }
            w => c
                .as_any()
                .downcast_ref::<FixedSizeListArray>()
                .is_some_and(|l| l.value_length() as usize == w),
        };
        if !ok {
            problems.push(format!("{name}: column {col} has type {}", c.data_type()));
        }
    }
}

/// Frames numbered 0, 1, 2... and times strictly increasing, across batches.
struct FrameOrder {
    next_frame: i32,
    /// Seconds.
    last_time: f64,
}

impl FrameOrder {
    fn check(&mut self, name: &str, b: &RecordBatch, problems: &mut Vec<String>) {
        if let Some(f) = b
            .column_by_name("frame")
            .and_then(|c| c.as_any().downcast_ref::<Int32Array>())
        {
            for v in f.values() {
                if *v != self.next_frame {
                    problems.push(format!(
                        "{name}: frame {v} where {} was expected",
                        self.next_frame
                    ));
                    break;
                }
                self.next_frame += 1;
            }
        }
        if let Some(t) = b
            .column_by_name("time_s")
            .and_then(|c| c.as_any().downcast_ref::<Float64Array>())
        {
            for v in t.values() {
                if !(v.is_finite() && *v > self.last_time) {
                    problems.push(format!("{name}: time_s {v} does not increase"));
                    break;
                }
                self.last_time = *v;
            }
        }
    }
}

/// The `Float32` values of a fixed-size-list column.
fn list_values(b: &RecordBatch, col: &str) -> Option<Float32Array> {
    b.column_by_name(col)
        .and_then(|c| c.as_any().downcast_ref::<FixedSizeListArray>())
        .and_then(|l| l.values().as_any().downcast_ref::<Float32Array>().cloned())
}

/// Values that must be within physical ranges and finite, except the angular
/// rates, which are NaN where the export had none.
fn check_ranges(name: &str, b: &RecordBatch, problems: &mut Vec<String>) {
    for (col, lo, hi, nan_ok) in [
        ("position", -1e4f32, 1e4f32, false),
        ("pressure_left", 0.0, 100.0, false),
        ("pressure_right", 0.0, 100.0, false),
        ("vgrf_left", 0.0, 10.0, false),
        ("vgrf_right", 0.0, 10.0, false),
        ("acc_left", -16.5, 16.5, false),
        ("acc_right", -16.5, 16.5, false),
        ("gyro_left", -2100.0, 2100.0, true),
        ("gyro_right", -2100.0, 2100.0, true),
    ] {
        let bad = list_values(b, col).and_then(|v| {
            v.values()
                .iter()
                .copied()
                .filter(|x| !(nan_ok && x.is_nan()))
                .find(|x| !(x.is_finite() && *x >= lo && *x <= hi))
        });
        if let Some(bad) = bad {
            problems.push(format!(
                "{name}: {col} holds {bad}, outside {lo}..{hi} or not a number"
            ));
        }
    }
}

/// Orientations that are unit quaternions (within 1e-3 of norm 1).
fn check_quaternions(name: &str, b: &RecordBatch, problems: &mut Vec<String>) {
    let off_unit = list_values(b, "orientation").and_then(|q| {
        q.values()
            .chunks(4)
            .find(|c| (c.iter().map(|x| x * x).sum::<f32>().sqrt() - 1.0).abs() > 1e-3)
            .map(|c| c.to_vec())
    });
    if let Some(bad) = off_unit {
        problems.push(format!(
            "{name}: orientation {bad:?} is not a unit quaternion"
        ));
    }
}
