//! The names of a built dataset's files, spelled here and nowhere else:
//!
//! ```text
//! DATASET/info.json                          what was built, units, parameters
//! DATASET/subjects.parquet                   one row per subject
//! DATASET/takes.parquet                      one row per take, with its file's path
//! DATASET/splits.json, validation.parquet    the subject-wise split
//! DATASET/data/subject=<id>/<take>.parquet   one take, 100 Hz frames
//! DATASET/building.json                      only while a build runs (or after one was killed)
//! ```

use std::path::{Path, PathBuf};

pub const INFO: &str = "info.json";
pub const SUBJECTS: &str = "subjects.parquet";
pub const TAKES: &str = "takes.parquet";
pub const SPLITS: &str = "splits.json";
pub const VALIDATION: &str = "validation.parquet";
/// Written first by a build that updates a folder in place and removed last,
/// once its tables agree with its take files: a folder that has one holds a
/// build that was interrupted. It names the raw input, so the next build of
/// that input goes on where it stopped.
pub const BUILDING: &str = "building.json";
/// The folder of the take files.
pub const DATA: &str = "data";

/// A take file's path relative to the dataset folder (the `path` column of
/// `takes.parquet`), Hive-partitioned by subject so that Parquet tools see a
/// `subject` column.
pub fn take_file(subject: &str, take: &str) -> PathBuf {
    Path::new(DATA)
        .join(format!("subject={subject}"))
        .join(format!("{take}.parquet"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_take_file_is_hive_partitioned_by_subject() {
        assert_eq!(
            take_file("S3", "walk_1"),
            Path::new("data/subject=S3/walk_1.parquet")
        );
    }
}
