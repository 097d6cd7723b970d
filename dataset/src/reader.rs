//! A built dataset opened for reading: its subjects and takes as typed rows,
//! its split and validation windows, and each take's columns. Training,
//! evaluation, inference and exports read a dataset through here, so that no
//! other crate spells a column name or a file path.

use std::path::{Path, PathBuf};

use arrow_array::{Array, Float64Array, Int64Array, RecordBatch, StringArray, UInt32Array};

use crate::columns::{TakeColumns, read_take_columns};
use crate::error::DatasetError;
use crate::layout;
use crate::split::{Split, Splits, ValidationWindow, read_splits};
use crate::table::{column, parquet_error, read};

/// One row of `subjects.parquet`.
#[derive(Clone, Debug, PartialEq)]
pub struct SubjectRow {
    pub id: String,
    /// `M` or `F` as the raw `subjects.csv` gave it; `None` where its cell
    /// was empty (unknown), as for the age and the arm span.
    pub sex: Option<String>,
    pub age_years: Option<u32>,
    pub height_cm: f64,
    pub shoe_length_cm: f64,
    pub arm_span_cm: Option<f64>,
    /// Body mass, kg: the vGRFs are divided by its weight.
    pub weight_kg: f64,
    /// The insole size (its cell areas).
    pub insole_size: u8,
    pub split: Split,
}

/// One row of `takes.parquet`.
#[derive(Clone, Debug, PartialEq)]
pub struct TakeRow {
    pub subject: String,
    pub take: String,
    /// The take's name without its repetition suffix (`walk` for `walk_1`).
    pub activity: String,
    /// Frames at 100 Hz.
    pub frames: usize,
    pub seconds: f64,
    /// The take file, relative to the dataset folder.
    pub path: String,
    pub split: Split,
}

/// A built dataset: `Dataset::open(dir)` reads its tables once.
#[derive(Clone, Debug)]
pub struct Dataset {
    root: PathBuf,
    subjects: Vec<SubjectRow>,
    takes: Vec<TakeRow>,
    splits: Option<Splits>,
}

fn strings_of(b: &RecordBatch, name: &str, path: &Path) -> Result<Vec<String>, DatasetError> {
    let c = column::<StringArray>(b, name, path, "string")?;
    Ok(c.iter()
        .map(|v| v.unwrap_or_default().to_string())
        .collect())
}

fn splits_of(b: &RecordBatch, path: &Path) -> Result<Vec<Split>, DatasetError> {
    strings_of(b, "split", path)?
        .iter()
        .enumerate()
        .map(|(row, s)| {
            s.parse().map_err(|_| {
                parquet_error(
                    path,
                    format!("row {row}: split {s:?} is neither train nor test"),
                )
            })
        })
        .collect()
}

fn f64s(b: &RecordBatch, name: &str, path: &Path) -> Result<Vec<f64>, DatasetError> {
    Ok(column::<Float64Array>(b, name, path, "float64")?
        .values()
        .to_vec())
}

fn read_subjects(path: &Path) -> Result<Vec<SubjectRow>, DatasetError> {
    let mut out = Vec::new();
    for b in read(path)? {
        let id = strings_of(&b, "id", path)?;
        // Sex, age and arm span are nullable: null is an empty cell of the
        // raw subjects.csv (datasets built before wrote these columns
        // without nulls, and read the same).
        let sex: Vec<Option<String>> = column::<StringArray>(&b, "sex", path, "string")?
            .iter()
            .map(|v| v.map(str::to_string))
            .collect();
        let age = column::<UInt32Array>(&b, "age_years", path, "uint32")?;
        let size = column::<UInt32Array>(&b, "insole_size", path, "uint32")?;
        let height = f64s(&b, "height_cm", path)?;
        let shoe = f64s(&b, "shoe_length_cm", path)?;
        let span = column::<Float64Array>(&b, "arm_span_cm", path, "float64")?;
        let weight = f64s(&b, "weight_kg", path)?;
        let split = splits_of(&b, path)?;
        for (i, (id, sex)) in id.into_iter().zip(sex).enumerate() {
            let insole_size = u8::try_from(size.value(i)).map_err(|_| {
                parquet_error(
                    path,
                    format!("subject {id}: insole size {} is not a size", size.value(i)),
                )
            })?;
            out.push(SubjectRow {
                id,
                sex,
                age_years: age.is_valid(i).then(|| age.value(i)),
                height_cm: height[i],
                shoe_length_cm: shoe[i],
                arm_span_cm: span.is_valid(i).then(|| span.value(i)),
                weight_kg: weight[i],
                insole_size,
                split: split[i],
            });
        }
    }
    Ok(out)
}

fn read_takes(path: &Path) -> Result<Vec<TakeRow>, DatasetError> {
    let mut out = Vec::new();
    for b in read(path)? {
        let subject = strings_of(&b, "subject", path)?;
        let take = strings_of(&b, "take", path)?;
        let activity = strings_of(&b, "activity", path)?;
        let file = strings_of(&b, "path", path)?;
        let frames = column::<Int64Array>(&b, "frames", path, "int64")?;
        let seconds = f64s(&b, "seconds", path)?;
        let split = splits_of(&b, path)?;
        for (i, (((subject, take), activity), file)) in subject
            .into_iter()
            .zip(take)
            .zip(activity)
            .zip(file)
            .enumerate()
        {
            out.push(TakeRow {
                subject,
                take,
                activity,
                frames: frames.value(i).max(0) as usize,
                seconds: seconds[i],
                path: file,
                split: split[i],
            });
        }
    }
    Ok(out)
}

impl Dataset {
    /// Reads `dir`'s `subjects.parquet`, `takes.parquet` and (when the dataset
    /// has one) `splits.json`. Every take's subject must be in the subjects
    /// table. A missing file, column or type is an error naming the file.
    pub fn open(dir: &Path) -> Result<Dataset, DatasetError> {
        let takes_path = dir.join(layout::TAKES);
        if !takes_path.exists() {
            return Err(parquet_error(
                dir,
                format!("not a dataset folder (no {})", layout::TAKES),
            ));
        }
        let subjects = read_subjects(&dir.join(layout::SUBJECTS))?;
        let takes = read_takes(&takes_path)?;
        if let Some(t) = takes
            .iter()
            .find(|t| !subjects.iter().any(|s| s.id == t.subject))
        {
            return Err(parquet_error(
                &takes_path,
                format!(
                    "take {}/{}: subject {} is not in {}",
                    t.subject,
                    t.take,
                    t.subject,
                    layout::SUBJECTS
                ),
            ));
        }
        Ok(Dataset {
            root: dir.to_path_buf(),
            subjects,
            takes,
            splits: read_splits(dir)?,
        })
    }

    /// The dataset folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn subjects(&self) -> &[SubjectRow] {
        &self.subjects
    }

    pub fn subject(&self, id: &str) -> Option<&SubjectRow> {
        self.subjects.iter().find(|s| s.id == id)
    }

    /// Every take, in the order of `takes.parquet`.
    pub fn takes(&self) -> &[TakeRow] {
        &self.takes
    }

    /// The takes of one split, in table order.
    pub fn split(&self, split: Split) -> impl Iterator<Item = &TakeRow> + '_ {
        self.takes.iter().filter(move |t| t.split == split)
    }

    /// One take by subject and name.
    pub fn find(&self, subject: &str, take: &str) -> Option<&TakeRow> {
        self.takes
            .iter()
            .find(|t| t.subject == subject && t.take == take)
    }

    /// `splits.json`, when the dataset has been split.
    pub fn splits(&self) -> Option<&Splits> {
        self.splits.as_ref()
    }

    /// The validation windows held out of the training takes (none when the
    /// dataset has no `splits.json`).
    pub fn validation_windows(&self) -> &[ValidationWindow] {
        self.splits.as_ref().map_or(&[], |s| &s.validation)
    }

    /// A take's file.
    pub fn take_path(&self, take: &TakeRow) -> PathBuf {
        self.root.join(&take.path)
    }

    /// A take's columns, widths checked (69 positions, 92 orientation
    /// values, 16 cells, 2 CoP coordinates, 3 IMU axes per frame).
    pub fn take(&self, take: &TakeRow) -> Result<TakeColumns, DatasetError> {
        read_take_columns(&self.take_path(take))
    }
}

#[cfg(test)]
mod tests {
    use underfoot_drivers::underpressure::{read_subjects, write_subjects};

    use super::*;
    use crate::build::Outcome;
    use crate::fixtures::{built, raw_walks};

    #[test]
    fn a_subject_with_empty_fields_builds_with_a_warning_and_reads_back_as_unknown() {
        let raw = raw_walks(2);
        // S1 as export-take writes a take of the minimal config (docs/recording.md):
        // no sex, age or arm span.
        let csv = raw.path().join("subjects.csv");
        let mut subjects = read_subjects(&csv).unwrap();
        subjects[0].sex = None;
        subjects[0].age_years = None;
        subjects[0].arm_span_cm = None;
        write_subjects(&csv, &subjects).unwrap();

        let (out, reports) = built(raw.path());
        assert_eq!(reports.len(), 2);
        for r in &reports {
            assert!(
                matches!(r.outcome, Outcome::Built { .. }),
                "{}: {:?}",
                r.take,
                r.outcome
            );
            let warned: Vec<&String> = r
                .warnings
                .iter()
                .filter(|w| w.contains("subjects.csv"))
                .collect();
            if r.subject == "S1" {
                assert_eq!(warned.len(), 1, "{:?}", r.warnings);
                assert!(
                    warned[0].contains("subject S1 has no sex, age_years, arm_span_cm"),
                    "{}",
                    warned[0]
                );
            } else {
                assert!(warned.is_empty(), "{:?}", r.warnings);
            }
        }

        // subjects.parquet: nullable columns, null for S1 only.
        let d = Dataset::open(out.path()).unwrap();
        let s1 = d.subject("S1").unwrap();
        assert_eq!((&s1.sex, s1.age_years, s1.arm_span_cm), (&None, None, None));
        assert!((s1.weight_kg - f64::from(subjects[0].weight_kg)).abs() < 1e-4);
        let s2 = d.subject("S2").unwrap();
        assert_eq!(s2.sex.as_deref(), subjects[1].sex.map(|s| s.code()));
        assert_eq!(s2.age_years, subjects[1].age_years);
        assert!(s2.arm_span_cm.is_some());
        let schema = read(&out.path().join(layout::SUBJECTS)).unwrap()[0].schema();
        for name in ["sex", "age_years", "arm_span_cm"] {
            assert!(
                schema.field_with_name(name).unwrap().is_nullable(),
                "{name}"
            );
        }
        assert!(!schema.field_with_name("weight_kg").unwrap().is_nullable());

        // The take's metadata: null, not a made-up value.
        let take = d.find("S1", &reports[0].take).unwrap();
        let s = crate::take_metadata::read(&d.take_path(take))
            .unwrap()
            .subject;
        assert_eq!(
            (&s.sex, s.age_years, s.arm_span_cm),
            (&None, None, None),
            "{s:?}"
        );
        assert_eq!(s.insole_size, subjects[0].insole_size);
        let take = d.find("S2", &reports[1].take).unwrap();
        let s = crate::take_metadata::read(&d.take_path(take))
            .unwrap()
            .subject;
        assert!(s.sex.is_some(), "{s:?}");
    }
}
