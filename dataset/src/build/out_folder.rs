//! The out folder of a build: which raw input the dataset already there was
//! built from, whether this build may touch it, and how a build replaces one
//! whole (built beside it, then swapped in by renames).
//!
//! A build never mixes two raw inputs' takes: a dataset of another raw input
//! is refused unless the caller says [`Existing::Update`] (rebuilt in place,
//! the files the new take list lacks deleted) or [`Existing::Overwrite`]
//! (replaced whole). A dataset of the same raw input is updated in place, as
//! a rebuild after a new take or an edited source always was: its unchanged
//! takes are kept and nothing of another input can be left in it.

use std::collections::BTreeSet;
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::DatasetError;
use crate::layout;

/// What a build does when its out folder already holds a dataset.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Existing {
    /// Update a dataset of the same raw input in place (its unchanged takes
    /// kept); refuse one of another raw input, or whose raw input is unknown.
    #[default]
    SameInput,
    /// Update whatever dataset is there in place: keep the takes whose
    /// sources, subject and parameters are unchanged (only takes of the same
    /// raw input can be), rebuild the others, delete the take files the new
    /// take list lacks.
    Update,
    /// Replace the dataset whole: the new one is built in a sibling folder
    /// and renamed into place, so that a killed build leaves the old dataset
    /// or the new one, never a mix.
    Overwrite,
}

/// The identity of a build's raw input, recorded in `info.json` (and in
/// `building.json` while a build runs).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RawInput {
    /// The raw folder, canonical (links and `..` resolved).
    pub path: String,
    /// SHA-256 of its `subjects.csv`.
    pub subjects_csv_sha256: String,
    /// SHA-256 of its take list: one `subject/take` line per take, in build order.
    pub take_list_sha256: String,
    /// Takes in the list.
    pub takes: usize,
    /// The recorded session the raw folder was a temporary export of (its
    /// `path` is then gone; the hashes identify what was built).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub session: Option<String>,
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> DatasetError + '_ {
    move |e| DatasetError::Io {
        path: path.display().to_string(),
        source: e,
    }
}

fn sha256_hex(bytes: &[u8]) -> String {
    format!("{:x}", Sha256::digest(bytes))
}

impl RawInput {
    /// The identity of the raw folder `canonical` from its `subjects.csv` and
    /// its take list (`(subject, take)` in build order).
    pub fn of(
        canonical: &Path,
        subjects_csv: &Path,
        takes: &[(String, String)],
    ) -> Result<RawInput, DatasetError> {
        let mut text = Vec::new();
        File::open(subjects_csv)
            .and_then(|mut f| f.read_to_end(&mut text))
            .map_err(io(subjects_csv))?;
        let list: String = takes.iter().map(|(s, t)| format!("{s}/{t}\n")).collect();
        Ok(RawInput {
            path: canonical.display().to_string(),
            subjects_csv_sha256: sha256_hex(&text),
            take_list_sha256: sha256_hex(list.as_bytes()),
            takes: takes.len(),
            session: None,
        })
    }

    /// The same raw input: the same folder (whatever it holds now: a new take
    /// or an edited source is an update of the same input), or a copy of it
    /// elsewhere (the same subjects and the same take list).
    pub fn same_as(&self, other: &RawInput) -> bool {
        self.path == other.path
            || (self.subjects_csv_sha256 == other.subjects_csv_sha256
                && self.take_list_sha256 == other.take_list_sha256)
    }
}

/// Where a build writes, as [`decide`] chose.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// The folder is absent or empty: built in place.
    Fresh,
    /// A dataset updated in place; `same_input`: of this build's raw input
    /// (its split plan is kept).
    InPlace { same_input: bool },
    /// A dataset replaced whole ([`Existing::Overwrite`]).
    Replace,
}

/// The raw input a dataset folder records: `building.json`'s (an interrupted
/// build), else `info.json`'s. `Ok(None)`: the folder is a dataset that
/// records none (built before underfoot recorded it). `Err(())`: not a dataset.
fn recorded(out: &Path) -> Result<Option<RawInput>, ()> {
    let read = |name: &str| -> Option<serde_json::Value> {
        let text = std::fs::read_to_string(out.join(name)).ok()?;
        serde_json::from_str(&text).ok()
    };
    for name in [layout::BUILDING, layout::INFO] {
        if let Some(v) = read(name) {
            return Ok(serde_json::from_value(v["raw_input"].clone()).ok());
        }
    }
    if out.join(layout::TAKES).exists() {
        return Ok(None);
    }
    Err(())
}

/// For a dataset built before `info.json` named its raw input: whether its
/// take files' recorded sources lie in the raw folder `canonical`.
fn sources_lie_in(out: &Path, canonical: &Path) -> bool {
    let Ok(batches) = crate::table::read(&out.join(layout::TAKES)) else {
        return false;
    };
    let Ok(paths) = crate::table::strings(&out.join(layout::TAKES), &batches, "path") else {
        return false;
    };
    paths.iter().take(1).any(|p| {
        crate::build::recorded_source_paths(&out.join(p))
            .into_iter()
            .filter_map(|s| std::fs::canonicalize(s).ok())
            .any(|s| s.starts_with(canonical))
    })
}

/// The entries of a dataset folder that are the dataset's own: what
/// [`Existing::Overwrite`] may delete.
fn is_dataset_entry(name: &str) -> bool {
    [
        layout::INFO,
        layout::SUBJECTS,
        layout::TAKES,
        layout::SPLITS,
        layout::VALIDATION,
        layout::BUILDING,
        layout::DATA,
    ]
    .contains(&name)
        || name.ends_with(".part")
}

/// Whether the build of `input` may write into `out`, and how.
pub fn decide(out: &Path, input: &RawInput, existing: Existing) -> Result<Target, DatasetError> {
    let refuse = |what: String| DatasetError::OutFolder {
        path: out.display().to_string(),
        what,
    };
    if !out.exists() {
        return Ok(Target::Fresh);
    }
    if !out.is_dir() {
        return Err(refuse("not a folder".into()));
    }
    let names: Vec<String> = std::fs::read_dir(out)
        .map_err(io(out))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    if names.is_empty() {
        return Ok(Target::Fresh);
    }
    // Never a folder that is not a dataset, whatever the flags: --overwrite
    // of a mistyped --out would delete someone's files.
    let Ok(old) = recorded(out) else {
        return Err(refuse(format!(
            "not empty and not a dataset (no {} or {}): build into an empty or new folder",
            layout::INFO,
            layout::TAKES
        )));
    };
    let same = match &old {
        Some(old) => old.same_as(input),
        None => sources_lie_in(out, Path::new(&input.path)),
    };
    match existing {
        Existing::Overwrite => {
            let mut foreign: Vec<&String> = names.iter().filter(|n| !is_dataset_entry(n)).collect();
            foreign.sort();
            if !foreign.is_empty() {
                let list: Vec<&str> = foreign.iter().map(|s| s.as_str()).collect();
                return Err(refuse(format!(
                    "holds files that are not the dataset's ({}): --overwrite replaces the whole folder; move them out first",
                    list.join(", ")
                )));
            }
            Ok(Target::Replace)
        }
        Existing::Update => Ok(Target::InPlace { same_input: same }),
        Existing::SameInput if same => Ok(Target::InPlace { same_input: true }),
        Existing::SameInput => {
            let was = match &old {
                Some(old) => format!("built from {}", old.path),
                None => "whose raw input is not recorded (built by an older underfoot)".into(),
            };
            Err(refuse(format!(
                "holds a dataset {was}, not from {}: pass --overwrite to replace it whole, --update to rebuild it in place from {} (its take files the new take list lacks are deleted), or choose another --out",
                input.path, input.path
            )))
        }
    }
}

/// `out`'s sibling `.<name>.underfoot-<what>`, on the same file system so
/// that renames between them are atomic.
fn sibling(out: &Path, what: &str) -> Result<PathBuf, DatasetError> {
    let abs = std::fs::canonicalize(out)
        .or_else(|_| std::path::absolute(out))
        .map_err(io(out))?;
    let (Some(parent), Some(name)) = (abs.parent(), abs.file_name()) else {
        return Err(DatasetError::OutFolder {
            path: out.display().to_string(),
            what: "has no parent folder to build a replacement beside".into(),
        });
    };
    Ok(parent.join(format!(".{}.underfoot-{what}", name.to_string_lossy())))
}

/// Where a replacement of `out` is built.
pub fn staging(out: &Path) -> Result<PathBuf, DatasetError> {
    sibling(out, "new")
}

/// Finishes what a killed replacement left: if the old dataset was moved
/// aside and the new one not yet renamed in, the new one (complete: the swap
/// starts only once it is) goes in; an old one left aside is deleted, and so
/// is a replacement that never finished.
pub fn recover(out: &Path) -> Result<(), DatasetError> {
    let old = sibling(out, "old")?;
    let new = sibling(out, "new")?;
    if old.exists() && !out.exists() {
        let back = if new.exists() { &new } else { &old };
        std::fs::rename(back, out).map_err(io(out))?;
    }
    for leftover in [old, new] {
        if leftover.exists() {
            std::fs::remove_dir_all(&leftover).map_err(io(&leftover))?;
        }
    }
    Ok(())
}

/// Swaps the complete dataset `staged` in for `out`: `out` renamed aside,
/// `staged` renamed to `out`, the old one deleted. A kill between the two
/// renames leaves both whole, and [`recover`] finishes the swap.
pub fn swap_in(staged: &Path, out: &Path) -> Result<(), DatasetError> {
    let old = sibling(out, "old")?;
    std::fs::rename(out, &old).map_err(io(out))?;
    if let Err(e) = std::fs::rename(staged, out) {
        // Put the old dataset back rather than leave the folder empty.
        let _ = std::fs::rename(&old, out);
        return Err(io(out)(e));
    }
    std::fs::remove_dir_all(&old).map_err(io(&old))
}

/// Deletes the take files under `out/data` that `listed` (paths relative to
/// `out`) does not name, with the temporary files of an interrupted write,
/// and the subject folders left empty. Other files are left for `validate`
/// to name. Returns the deleted files, relative to `out`.
pub fn remove_unlisted(
    out: &Path,
    listed: &BTreeSet<PathBuf>,
) -> Result<Vec<String>, DatasetError> {
    let mut removed = Vec::new();
    let data = out.join(layout::DATA);
    let Ok(subjects) = std::fs::read_dir(&data) else {
        return Ok(removed);
    };
    for dir in subjects.filter_map(|e| e.ok()).map(|e| e.path()) {
        if !dir.is_dir() {
            continue;
        }
        for file in std::fs::read_dir(&dir)
            .map_err(io(&dir))?
            .filter_map(|e| e.ok())
            .map(|e| e.path())
        {
            let rel = file.strip_prefix(out).unwrap_or(&file).to_path_buf();
            let name = file.to_string_lossy();
            let ours = name.ends_with(".parquet") || name.ends_with(".part");
            if file.is_file() && ours && !listed.contains(&rel) {
                std::fs::remove_file(&file).map_err(io(&file))?;
                removed.push(rel.display().to_string());
            }
        }
        // Only an empty folder goes: remove_dir fails on any other.
        let _ = std::fs::remove_dir(&dir);
    }
    removed.sort();
    Ok(removed)
}

/// `building.json`: the raw input of the build under way.
pub fn mark_building(out: &Path, input: &RawInput) -> Result<(), DatasetError> {
    let path = out.join(layout::BUILDING);
    let text = serde_json::to_string_pretty(&serde_json::json!({
        "raw_input": input,
        "underfoot_version": env!("CARGO_PKG_VERSION"),
    }))
    .map_err(|e| crate::table::table_error(&path, e))?;
    std::fs::write(&path, text + "\n").map_err(io(&path))
}

/// The build is over: its tables agree with its take files.
pub fn unmark_building(out: &Path) -> Result<(), DatasetError> {
    let path = out.join(layout::BUILDING);
    match std::fs::remove_file(&path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(io(&path)(e)),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input(path: &str, subjects: &str, takes: &str) -> RawInput {
        RawInput {
            path: path.into(),
            subjects_csv_sha256: subjects.into(),
            take_list_sha256: takes.into(),
            takes: 1,
            session: None,
        }
    }

    #[test]
    fn the_same_raw_input_is_the_same_folder_or_a_copy_of_it() {
        let a = input("/raw/a", "s1", "t1");
        assert!(a.same_as(&input("/raw/a", "s2", "t2")));
        assert!(a.same_as(&input("/copy/a", "s1", "t1")));
        assert!(!a.same_as(&input("/raw/b", "s1", "t2")));
        assert!(!a.same_as(&input("/raw/b", "s2", "t1")));
    }

    #[test]
    fn an_interrupted_swap_is_finished_with_the_new_dataset() {
        let root = tempfile::tempdir().unwrap();
        let out = root.path().join("ds");
        let old = root.path().join(".ds.underfoot-old");
        let new = root.path().join(".ds.underfoot-new");
        std::fs::create_dir_all(&old).unwrap();
        std::fs::write(old.join("info.json"), "old").unwrap();
        std::fs::create_dir_all(&new).unwrap();
        std::fs::write(new.join("info.json"), "new").unwrap();
        recover(&out).unwrap();
        assert_eq!(
            std::fs::read_to_string(out.join("info.json")).unwrap(),
            "new"
        );
        assert!(!old.exists() && !new.exists());
        // A replacement that never reached the swap is dropped; the dataset stays.
        std::fs::create_dir_all(&new).unwrap();
        recover(&out).unwrap();
        assert!(!new.exists());
        assert_eq!(
            std::fs::read_to_string(out.join("info.json")).unwrap(),
            "new"
        );
    }
}
