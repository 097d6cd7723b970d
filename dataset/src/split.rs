//! Subject-wise train/test splits and the validation windows held out of the
//! training takes, kept in `DATASET/splits.json` (and mirrored in the `split`
//! columns of `subjects.parquet` and `takes.parquet` and in `validation.parquet`,
//! so that Parquet tools see the same split without reading JSON).

use std::collections::BTreeSet;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{Array, ArrayRef, Int64Array, RecordBatch, StringArray};
use arrow_schema::Field;
use parquet::file::properties::WriterProperties;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::DatasetError;
use crate::layout;
use crate::reader::Dataset;
use crate::table::{parquet_error, read, strings, table_error, write};

/// What a split is made from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SplitPlan {
    /// Subjects held out for testing; all their takes are test takes.
    pub test_subjects: Vec<String>,
    /// Fraction of the training frames held out as validation windows.
    pub val_fraction: f64,
    /// Validation window length, frames at 100 Hz.
    pub window: usize,
    /// Seed of the window draw: the same seed gives the same windows.
    pub seed: u64,
}

/// UnderPressure's validation: a tenth of the training frames as 240-frame windows.
pub const DEFAULT_VAL_FRACTION: f64 = 0.1;
pub const DEFAULT_WINDOW: usize = 240;

impl SplitPlan {
    /// The last `fraction` of the subjects (in the given order) as test subjects,
    /// at least one left for training.
    pub fn last_fraction(subjects: &[String], fraction: f64) -> SplitPlan {
        let n = subjects.len();
        let test = ((n as f64 * fraction).round() as usize).min(n.saturating_sub(1));
        SplitPlan {
            test_subjects: subjects[n - test..].to_vec(),
            val_fraction: DEFAULT_VAL_FRACTION,
            window: DEFAULT_WINDOW,
            seed: 0,
        }
    }
}

/// One held-out validation window of a training take.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct ValidationWindow {
    pub subject: String,
    pub take: String,
    pub start_frame: usize,
    pub frames: usize,
}

/// The content of `splits.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Splits {
    pub plan: SplitPlan,
    pub train_subjects: Vec<String>,
    pub test_subjects: Vec<String>,
    pub train_frames: usize,
    pub test_frames: usize,
    pub validation_frames: usize,
    pub validation: Vec<ValidationWindow>,
    pub underfoot_version: String,
}

impl Splits {
    /// The split of a subject of the dataset.
    pub fn split_of(&self, subject: &str) -> Split {
        if self.test_subjects.iter().any(|s| s == subject) {
            Split::Test
        } else {
            Split::Train
        }
    }
}

/// Which part of a dataset a subject and all its takes belong to, as the
/// `split` columns of `subjects.parquet` and `takes.parquet` spell it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// Training subjects (their validation windows are held out of training).
    Train,
    /// Held-out test subjects.
    Test,
}

impl Split {
    pub const ALL: [Split; 2] = [Split::Train, Split::Test];

    /// The name in the tables: `train` or `test`.
    pub fn as_str(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Test => "test",
        }
    }
}

impl std::fmt::Display for Split {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for Split {
    type Err = DatasetError;

    fn from_str(s: &str) -> Result<Split, DatasetError> {
        Split::ALL
            .into_iter()
            .find(|x| x.as_str() == s)
            .ok_or_else(|| DatasetError::Split {
                what: format!("unknown split {s:?} (expected train or test)"),
            })
    }
}

/// A take as the split sees it: subject, take name, frames.
pub type TakeFrames = (String, String, usize);

/// Draws the split of `subjects` and their `takes` by `plan`. Validation windows
/// are non-overlapping `plan.window`-frame windows on each training take's
/// window grid, drawn at random (seeded) until they hold `plan.val_fraction` of
/// the training frames.
pub fn plan_splits(
    subjects: &[String],
    takes: &[TakeFrames],
    plan: &SplitPlan,
) -> Result<Splits, DatasetError> {
    let known: BTreeSet<&str> = subjects.iter().map(String::as_str).collect();
    let bad = |what: String| DatasetError::Split { what };
    for s in &plan.test_subjects {
        if !known.contains(s.as_str()) {
            return Err(bad(format!(
                "test subject {s:?} is not in the dataset (subjects: {})",
                subjects.join(", ")
            )));
        }
    }
    if !(0.0..1.0).contains(&plan.val_fraction) {
        return Err(bad(format!(
            "validation fraction {} is outside [0, 1)",
            plan.val_fraction
        )));
    }
    if plan.window == 0 {
        return Err(bad("validation window of 0 frames".into()));
    }
    let test: BTreeSet<&str> = plan.test_subjects.iter().map(String::as_str).collect();
    let train_subjects: Vec<String> = subjects
        .iter()
        .filter(|s| !test.contains(s.as_str()))
        .cloned()
        .collect();
    if train_subjects.is_empty() {
        return Err(bad(
            "every subject is a test subject: none left to train on".into(),
        ));
    }
    let is_test = |s: &str| test.contains(s);
    let train_frames: usize = takes.iter().filter(|t| !is_test(&t.0)).map(|t| t.2).sum();
    let test_frames: usize = takes.iter().filter(|t| is_test(&t.0)).map(|t| t.2).sum();
    let mut candidates: Vec<ValidationWindow> = takes
        .iter()
        .filter(|t| !is_test(&t.0))
        .flat_map(|(subject, take, frames)| {
            (0..frames / plan.window).map(move |k| ValidationWindow {
                subject: subject.clone(),
                take: take.clone(),
                start_frame: k * plan.window,
                frames: plan.window,
            })
        })
        .collect();
    // Sorted first, so that the draw depends on the seed and not on the order
    // in which takes were listed.
    candidates.sort();
    candidates.shuffle(&mut ChaCha8Rng::seed_from_u64(plan.seed));
    let wanted = (plan.val_fraction * train_frames as f64).round() as usize;
    let take_n = wanted.div_ceil(plan.window).min(candidates.len());
    let mut validation: Vec<ValidationWindow> = candidates.into_iter().take(take_n).collect();
    validation.sort();
    Ok(Splits {
        plan: plan.clone(),
        train_subjects,
        test_subjects: subjects
            .iter()
            .filter(|s| test.contains(s.as_str()))
            .cloned()
            .collect(),
        train_frames,
        test_frames,
        validation_frames: validation.iter().map(|w| w.frames).sum(),
        validation,
        underfoot_version: env!("CARGO_PKG_VERSION").to_string(),
    })
}

/// `DATASET/splits.json`, if the dataset has one.
pub fn read_splits(dataset: &Path) -> Result<Option<Splits>, DatasetError> {
    let path = dataset.join(layout::SPLITS);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => {
            return Err(DatasetError::Io {
                path: path.display().to_string(),
                source: e,
            });
        }
    };
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| parquet_error(&path, format!("not a splits file: {e}")))
}

/// Units of the columns of `validation.parquet` that have one (Arrow field
/// metadata `unit`, as in the take files).
pub const VALIDATION_UNITS: [(&str, &str); 2] = [
    ("start_frame", "index at 100 Hz"),
    ("frames", "frames at 100 Hz"),
];

/// Writes `splits.json` and `validation.parquet` (each atomically).
pub fn write_splits(dataset: &Path, splits: &Splits) -> Result<(), DatasetError> {
    let v = &splits.validation;
    let s = |f: fn(&ValidationWindow) -> &String| -> ArrayRef {
        Arc::new(StringArray::from(
            v.iter().map(|w| f(w).clone()).collect::<Vec<_>>(),
        ))
    };
    let i = |f: fn(&ValidationWindow) -> usize| -> ArrayRef {
        Arc::new(Int64Array::from(
            v.iter().map(|w| f(w) as i64).collect::<Vec<_>>(),
        ))
    };
    let columns = vec![
        ("subject", s(|w| &w.subject)),
        ("take", s(|w| &w.take)),
        ("start_frame", i(|w| w.start_frame)),
        ("frames", i(|w| w.frames)),
    ];
    write(
        &dataset.join(layout::VALIDATION),
        columns
            .iter()
            .map(|(n, a)| {
                let field = Field::new(*n, a.data_type().clone(), false);
                match VALIDATION_UNITS.iter().find(|(c, _)| c == n) {
                    Some((_, unit)) => field.with_metadata(std::collections::HashMap::from([(
                        "unit".to_string(),
                        unit.to_string(),
                    )])),
                    None => field,
                }
            })
            .collect(),
        columns.into_iter().map(|c| c.1).collect(),
        WriterProperties::default(),
    )?;
    let path = dataset.join(layout::SPLITS);
    let text = serde_json::to_string_pretty(splits).map_err(|e| table_error(&path, e))?;
    let part = path.with_extension("json.part");
    std::fs::write(&part, text + "\n").map_err(|e| DatasetError::Io {
        path: part.display().to_string(),
        source: e,
    })?;
    std::fs::rename(&part, &path).map_err(|e| DatasetError::Io {
        path: path.display().to_string(),
        source: e,
    })
}

/// Rewrites the `split` column of one of the dataset's tables, keyed by `key`.
fn rewrite_split_column(path: &Path, key: &str, splits: &Splits) -> Result<(), DatasetError> {
    let batches = read(path)?;
    let keys = strings(path, &batches, key)?;
    let Some(first) = batches.first() else {
        return Ok(());
    };
    let schema = first.schema();
    let batch = arrow_select_concat(path, &batches)?;
    let mut columns: Vec<ArrayRef> = batch.columns().to_vec();
    let at = schema
        .index_of("split")
        .map_err(|_| parquet_error(path, "expected a split column"))?;
    columns[at] = Arc::new(StringArray::from(
        keys.iter()
            .map(|k| splits.split_of(k).as_str())
            .collect::<Vec<_>>(),
    ));
    write(
        path,
        schema.fields().iter().map(|f| f.as_ref().clone()).collect(),
        columns,
        WriterProperties::default(),
    )
}

/// The dataset's small tables are written as one batch; a reader may still
/// return several, so they are joined column by column.
fn arrow_select_concat(path: &Path, batches: &[RecordBatch]) -> Result<RecordBatch, DatasetError> {
    if batches.len() == 1 {
        return Ok(batches[0].clone());
    }
    arrow_select::concat::concat_batches(&batches[0].schema(), batches)
        .map_err(|e| table_error(path, e))
}

/// Splits an existing dataset by `plan`: `splits.json`, `validation.parquet`
/// and the `split` columns of `subjects.parquet` and `takes.parquet`.
pub fn split_dataset(dataset: &Path, plan: &SplitPlan) -> Result<Splits, DatasetError> {
    let d = Dataset::open(dataset)?;
    let subjects: Vec<String> = d.subjects().iter().map(|s| s.id.clone()).collect();
    let takes: Vec<TakeFrames> = d
        .takes()
        .iter()
        .map(|t| (t.subject.clone(), t.take.clone(), t.frames))
        .collect();
    let splits = plan_splits(&subjects, &takes, plan)?;
    rewrite_split_column(&dataset.join(layout::SUBJECTS), "id", &splits)?;
    rewrite_split_column(&dataset.join(layout::TAKES), "subject", &splits)?;
    write_splits(dataset, &splits)?;
    Ok(splits)
}

/// (subject, take, frames) of every take in `takes.parquet`, read without the
/// rest of the dataset (validation reads a dataset that may be broken).
pub(crate) fn dataset_takes(dataset: &Path) -> Result<Vec<TakeFrames>, DatasetError> {
    let path = dataset.join(layout::TAKES);
    let batches = read(&path)?;
    let subject = strings(&path, &batches, "subject")?;
    let take = strings(&path, &batches, "take")?;
    let mut frames = Vec::new();
    for b in &batches {
        let c = b
            .column_by_name("frames")
            .and_then(|c| c.as_any().downcast_ref::<Int64Array>())
            .ok_or_else(|| parquet_error(&path, "expected an int64 column \"frames\""))?;
        frames.extend((0..c.len()).map(|i| c.value(i).max(0) as usize));
    }
    Ok(subject
        .into_iter()
        .zip(take)
        .zip(frames)
        .map(|((s, t), f)| (s, t, f))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ids(n: usize) -> Vec<String> {
        (1..=n).map(|i| format!("S{i}")).collect()
    }

    #[test]
    fn last_fraction_is_underpressures_split() {
        let plan = SplitPlan::last_fraction(&ids(10), 0.3);
        assert_eq!(plan.test_subjects, ["S8", "S9", "S10"]);
        assert_eq!(
            SplitPlan::last_fraction(&ids(1), 0.3).test_subjects.len(),
            0
        );
    }

    #[test]
    fn validation_is_a_tenth_of_training_frames_in_non_overlapping_windows() {
        let takes: Vec<TakeFrames> = ids(4)
            .into_iter()
            .flat_map(|s| (0..3).map(move |k| (s.clone(), format!("walk_{k}"), 6000 + 7 * k)))
            .collect();
        let plan = SplitPlan {
            test_subjects: vec!["S4".into()],
            val_fraction: 0.1,
            window: 240,
            seed: 7,
        };
        let s = plan_splits(&ids(4), &takes, &plan).unwrap();
        assert_eq!(s.train_subjects, ["S1", "S2", "S3"]);
        assert_eq!(s.train_frames, 3 * (6000 + 6007 + 6014));
        // ceil(0.1 * 54063 / 240) = 23 windows.
        assert_eq!(s.validation.len(), 23);
        assert!(s.validation.iter().all(|w| w.subject != "S4"));
        assert!(s.validation.iter().all(|w| w.start_frame % 240 == 0));
        let mut seen = BTreeSet::new();
        for w in &s.validation {
            assert!(seen.insert((&w.subject, &w.take, w.start_frame)));
        }
        // Deterministic per seed, different across seeds, independent of order.
        assert_eq!(plan_splits(&ids(4), &takes, &plan).unwrap(), s);
        let mut reversed = takes.clone();
        reversed.reverse();
        assert_eq!(
            plan_splits(&ids(4), &reversed, &plan).unwrap().validation,
            s.validation
        );
        let other = SplitPlan { seed: 8, ..plan };
        assert_ne!(
            plan_splits(&ids(4), &takes, &other).unwrap().validation,
            s.validation
        );
    }

    #[test]
    fn bad_plans_are_errors_that_say_why() {
        let takes = vec![("S1".to_string(), "walk".to_string(), 1000)];
        let mut plan = SplitPlan::last_fraction(&ids(2), 0.5);
        plan.test_subjects = vec!["S9".into()];
        let e = plan_splits(&ids(2), &takes, &plan).unwrap_err().to_string();
        assert!(
            e.contains("\"S9\" is not in the dataset (subjects: S1, S2)"),
            "{e}"
        );
        plan.test_subjects = ids(2);
        let e = plan_splits(&ids(2), &takes, &plan).unwrap_err().to_string();
        assert!(e.contains("none left to train on"), "{e}");
        plan.test_subjects = vec![];
        plan.val_fraction = 1.5;
        let e = plan_splits(&ids(2), &takes, &plan).unwrap_err().to_string();
        assert!(e.contains("outside [0, 1)"), "{e}");
    }
}
