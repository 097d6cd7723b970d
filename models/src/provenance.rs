//! Where a trained model came from: the dataset (its folder, the SHA-256 of
//! its `takes.parquet` and `splits.json`), the split it trained on with the
//! split's plan, the subjects of its training takes and validation windows,
//! and the run. A checkpoint written by training records it (`provenance` in
//! its JSON), so that `eval` can refuse to score a model on subjects it
//! trained on, and each report row can say which run it is.

use std::collections::BTreeSet;
use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use underfoot_dataset::layout;
use underfoot_dataset::split::SplitPlan;
use underfoot_dataset::{Dataset, Split};

use crate::data::Data;
use crate::error::{ModelError, io_error};
use crate::model::{CheckpointMeta, ModelKind};

/// A dataset as a model saw it: enough to tell later whether another
/// dataset, or the same folder rebuilt, is the one it was.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetOrigin {
    /// The dataset folder, absolute when it could be resolved (a relative
    /// path would mean nothing to whoever reads the checkpoint elsewhere).
    pub path: String,
    /// SHA-256 of `takes.parquet` (lowercase hex): the list of takes, their
    /// subjects, lengths, files and splits.
    pub takes_sha256: String,
    /// SHA-256 of `splits.json`, when the dataset has been split.
    pub splits_sha256: Option<String>,
    /// The plan of `splits.json` (test subjects, validation fraction, window,
    /// seed), when split.
    pub split_plan: Option<SplitPlan>,
}

fn sha256_of(path: &Path) -> Result<String, ModelError> {
    let bytes = std::fs::read(path).map_err(io_error(path))?;
    Ok(format!("{:x}", Sha256::digest(&bytes)))
}

impl DatasetOrigin {
    /// The origin of an opened dataset (reads and hashes its two tables'
    /// files: `takes.parquet` is one row per take, small).
    pub fn of(dataset: &Dataset) -> Result<DatasetOrigin, ModelError> {
        let root = dataset.root();
        let splits = root.join(layout::SPLITS);
        let path = std::fs::canonicalize(root).unwrap_or_else(|_| root.to_path_buf());
        Ok(DatasetOrigin {
            path: path.display().to_string(),
            takes_sha256: sha256_of(&root.join(layout::TAKES))?,
            splits_sha256: if splits.exists() {
                Some(sha256_of(&splits)?)
            } else {
                None
            },
            split_plan: dataset.splits().map(|s| s.plan.clone()),
        })
    }

    /// The first 12 hex digits of the takes' hash, for messages (all of it
    /// when a hand-edited checkpoint holds something shorter or not hex).
    pub fn short_hash(&self) -> &str {
        self.takes_sha256
            .get(..12)
            .unwrap_or(self.takes_sha256.as_str())
    }
}

/// What a checkpoint was trained on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// The run's name: its folder's name (`underfoot train --out runs/psi-a`
    /// is run `psi-a`). Report rows are labelled by it.
    pub run: String,
    /// The dataset, when training read one from disk (absent for data built
    /// in memory).
    pub dataset: Option<DatasetOrigin>,
    /// The split whose takes it trained on.
    pub split: Split,
    /// Subjects of its training takes, sorted.
    pub training_subjects: Vec<String>,
    /// Subjects of its validation windows (held out of the training takes,
    /// but seen by the choice of the best checkpoint), sorted.
    pub validation_subjects: Vec<String>,
}

impl Provenance {
    /// The provenance of a run named after `run_dir` training on `data`'s
    /// training split.
    pub fn of_run(run_dir: &Path, data: &Data) -> Provenance {
        let run = run_dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            // `--out .` or `/`: the path is all there is to name it by.
            .unwrap_or_else(|| run_dir.display().to_string());
        let training: BTreeSet<&str> = data
            .split(Split::Train)
            .map(|t| t.subject.as_str())
            .collect();
        let validation: BTreeSet<&str> =
            data.validation.iter().map(|w| w.subject.as_str()).collect();
        Provenance {
            run,
            dataset: data.origin.clone(),
            split: Split::Train,
            training_subjects: training.into_iter().map(String::from).collect(),
            validation_subjects: validation.into_iter().map(String::from).collect(),
        }
    }

    /// Whether a run that started on `self` may continue on `now`: the same
    /// takes and split (by content: the folder may have moved) and so the
    /// same subjects. Otherwise its checkpoints would record only the data
    /// of its last part: a subject it trained on before a re-split would be
    /// missing from the record, and `eval` could not see that leak.
    pub fn same_data(&self, now: &Provenance) -> bool {
        let hashes = |p: &Provenance| {
            p.dataset
                .as_ref()
                .map(|d| (d.takes_sha256.clone(), d.splits_sha256.clone()))
        };
        let same_files = match (hashes(self), hashes(now)) {
            (Some(a), Some(b)) => a == b,
            // Data built in memory on either side: the subjects decide.
            _ => true,
        };
        same_files
            && self.split == now.split
            && self.training_subjects == now.training_subjects
            && self.validation_subjects == now.validation_subjects
    }

    /// A short account for messages: the dataset, its takes' hash and the
    /// subjects.
    pub fn describe(&self) -> String {
        let dataset = self
            .dataset
            .as_ref()
            .map_or("data in memory".to_string(), |d| {
                format!("{} (takes.parquet {})", d.path, d.short_hash())
            });
        format!(
            "{dataset}, training subjects {}, validation subjects {}",
            self.training_subjects.join(", "),
            self.validation_subjects.join(", ")
        )
    }

    /// The subjects of `evaluated` (a split's subjects) that this model
    /// trained or validated on, sorted.
    pub fn seen_among<'a>(&self, evaluated: impl IntoIterator<Item = &'a str>) -> Vec<String> {
        let seen: BTreeSet<&str> = self
            .training_subjects
            .iter()
            .chain(&self.validation_subjects)
            .map(String::as_str)
            .collect();
        let evaluated: BTreeSet<&str> = evaluated.into_iter().collect();
        seen.intersection(&evaluated)
            .map(|s| s.to_string())
            .collect()
    }
}

/// What `eval` finds comparing a checkpoint's provenance with the split it
/// evaluates.
#[derive(Clone, Debug, PartialEq)]
pub enum LeakCheck {
    /// No subject of the split was trained or validated on.
    Clean,
    /// The checkpoint does not say what it trained on (imported with
    /// `import-torch`, or written before checkpoints recorded it).
    Unknown,
    /// These subjects of the split were trained or validated on by `run`.
    Leak { run: String, subjects: Vec<String> },
}

/// Compares a checkpoint's provenance with the subjects of the split it is
/// about to be evaluated on. Subjects are compared by id: a dataset rebuilt
/// from the same raw sessions has the same people under the same ids.
pub fn check_leak<'a>(
    meta: &CheckpointMeta,
    evaluated: impl IntoIterator<Item = &'a str>,
) -> LeakCheck {
    match &meta.provenance {
        None => LeakCheck::Unknown,
        Some(p) => {
            let subjects = p.seen_among(evaluated);
            if subjects.is_empty() {
                LeakCheck::Clean
            } else {
                LeakCheck::Leak {
                    run: p.run.clone(),
                    subjects,
                }
            }
        }
    }
}

/// The run a checkpoint belongs to, as report rows name it: the recorded run
/// (`psi-a`), with the checkpoint's own name when it is not the run's best
/// (`psi-a/last`); without a record, the name of the path given (a run
/// folder's name, a run's `best.json`'s folder, `NAME` of `NAME.json`).
pub fn run_name(meta: &CheckpointMeta, path: &Path) -> String {
    let base = if path.is_dir() {
        path.join("best")
    } else {
        path.with_extension("")
    };
    let stem = base
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let folder = || {
        base.parent()
            .and_then(Path::file_name)
            .map(|n| n.to_string_lossy().into_owned())
    };
    let run = match &meta.provenance {
        Some(p) => p.run.clone(),
        None if stem == "best" || stem == "last" => folder().unwrap_or_else(|| stem.clone()),
        None => return stem,
    };
    if stem == "best" {
        run
    } else {
        format!("{run}/{stem}")
    }
}

/// A report row's label: the model's paper name and its run,
/// `Ours (Ψ) — run psi-a`.
pub fn row_label(kind: ModelKind, run: &str) -> String {
    format!("{} — run {run}", kind.paper_name())
}

/// The typed refusal of `eval` on a leak.
pub fn leak_error(
    checkpoint: &Path,
    run: &str,
    split: Split,
    dataset: &Path,
    subjects: Vec<String>,
) -> ModelError {
    ModelError::Leak {
        checkpoint: checkpoint.display().to_string(),
        run: run.to_string(),
        split: split.as_str().to_string(),
        dataset: dataset.display().to_string(),
        subjects,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::InputConvention;

    fn meta(provenance: Option<Provenance>) -> CheckpointMeta {
        CheckpointMeta {
            kind: ModelKind::Vgrf,
            underfoot_version: "0".into(),
            step: 0,
            epoch: 0,
            validation_f1: None,
            config: None,
            thresholds: None,
            source: "test".into(),
            input: InputConvention::Raw,
            provenance,
        }
    }

    fn trained_on(run: &str, training: &[&str], validation: &[&str]) -> Provenance {
        Provenance {
            run: run.into(),
            dataset: None,
            split: Split::Train,
            training_subjects: training.iter().map(|s| s.to_string()).collect(),
            validation_subjects: validation.iter().map(|s| s.to_string()).collect(),
        }
    }

    #[test]
    fn a_leak_names_the_subjects_trained_or_validated_on() {
        let m = meta(Some(trained_on("a", &["S1", "S2"], &["S2", "S5"])));
        assert_eq!(check_leak(&m, ["S3", "S4"]), LeakCheck::Clean);
        assert_eq!(
            check_leak(&m, ["S5", "S3", "S1"]),
            LeakCheck::Leak {
                run: "a".into(),
                subjects: vec!["S1".into(), "S5".into()]
            }
        );
        assert_eq!(check_leak(&meta(None), ["S1"]), LeakCheck::Unknown);
    }

    #[test]
    fn a_short_hash_is_twelve_digits_or_whatever_a_hand_edited_file_holds() {
        let origin = |h: &str| DatasetOrigin {
            path: "/ds".into(),
            takes_sha256: h.into(),
            splits_sha256: None,
            split_plan: None,
        };
        assert_eq!(origin(&"ab".repeat(32)).short_hash(), "abababababab");
        assert_eq!(origin("abc").short_hash(), "abc");
        // Byte 12 inside a character: no slice there.
        assert_eq!(origin("aéééééé").short_hash(), "aéééééé");
    }

    #[test]
    fn runs_are_named_by_their_record_then_by_their_path() {
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path().join("psi-b");
        std::fs::create_dir(&run).unwrap();
        let recorded = meta(Some(trained_on("psi-a", &[], &[])));
        // A run moved to another folder keeps the name it trained under.
        assert_eq!(run_name(&recorded, &run), "psi-a");
        assert_eq!(run_name(&recorded, &run.join("best.json")), "psi-a");
        assert_eq!(run_name(&recorded, &run.join("last.bpk")), "psi-a/last");
        let old = meta(None);
        assert_eq!(run_name(&old, &run), "psi-b");
        assert_eq!(run_name(&old, &run.join("last.json")), "psi-b/last");
        assert_eq!(
            run_name(&old, Path::new("ckpt/published.json")),
            "published"
        );
        assert_eq!(row_label(ModelKind::Vgrf, "psi-a"), "Ours (Ψ) — run psi-a");
    }
}
