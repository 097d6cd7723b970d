//! A build's text forms, as `underfoot build` prints them: the tally of its
//! takes, and what it did to the out folder with each failed take.

use std::fmt;
use std::path::Path;

use super::{Built, Outcome, Tally, Written};

/// `N takes built, N unchanged, N failed; M min at 100 Hz`.
impl fmt::Display for Tally {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} takes built, {} unchanged, {} failed; {:.1} min at 100 Hz",
            self.built,
            self.unchanged,
            self.failed,
            self.minutes()
        )
    }
}

/// What a build did to its out folder `out` (updated from another raw
/// input, replaced, take files deleted) and each failed take, a line each;
/// nothing for a new dataset or one updated from its own raw input.
pub struct FolderChanges<'a> {
    pub built: &'a Built,
    pub out: &'a Path,
}

impl fmt::Display for FolderChanges<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let done = self.built;
        match done.written {
            Written::New | Written::Updated { same_input: true } => {}
            Written::Updated { same_input: false } => writeln!(
                f,
                "  updated in place from {} (--update): none of the other raw input's takes kept",
                done.raw_input
                    .session
                    .as_deref()
                    .unwrap_or(&done.raw_input.path)
            )?,
            Written::Replaced => writeln!(
                f,
                "  replaced the dataset that was in {} (--overwrite)",
                self.out.display()
            )?,
        }
        if !done.removed.is_empty() {
            writeln!(
                f,
                "  deleted {} take files the new take list lacks: {}",
                done.removed.len(),
                done.removed.join(", ")
            )?;
        }
        for r in &done.reports {
            if let Outcome::Failed(e) = &r.outcome {
                writeln!(f, "  failed {}/{}: {e}", r.subject, r.take)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::build::{RawInput, TakeReport};

    fn report(take: &str, outcome: Outcome) -> TakeReport {
        TakeReport {
            subject: "S1".into(),
            take: take.into(),
            path: format!("S1/{take}"),
            outcome,
            warnings: Vec::new(),
        }
    }

    fn built(written: Written, removed: Vec<String>) -> Built {
        Built {
            reports: vec![
                report("walk", Outcome::Built { frames: 9000 }),
                report("run", Outcome::Unchanged { frames: 3000 }),
                report("jump", Outcome::Failed("no sync jumps".into())),
            ],
            written,
            removed,
            raw_input: RawInput {
                path: "/raw".into(),
                subjects_csv_sha256: String::new(),
                take_list_sha256: String::new(),
                takes: 3,
                session: None,
            },
        }
    }

    #[test]
    fn the_tally_counts_outcomes_and_minutes_of_what_the_dataset_holds() {
        let b = built(Written::New, Vec::new());
        let t = Tally::of(&b.reports);
        assert_eq!(
            t.to_string(),
            "1 takes built, 1 unchanged, 1 failed; 2.0 min at 100 Hz"
        );
    }

    #[test]
    fn the_folder_changes_say_what_was_replaced_deleted_and_failed() {
        let out = Path::new("/data/ds");
        let new = built(Written::New, Vec::new());
        assert_eq!(
            FolderChanges { built: &new, out }.to_string(),
            "  failed S1/jump: no sync jumps\n"
        );
        let replaced = built(
            Written::Replaced,
            vec!["S2_walk.parquet".into(), "S3_run.parquet".into()],
        );
        assert_eq!(
            FolderChanges {
                built: &replaced,
                out
            }
            .to_string(),
            "  replaced the dataset that was in /data/ds (--overwrite)\n\
             \x20 deleted 2 take files the new take list lacks: S2_walk.parquet, S3_run.parquet\n\
             \x20 failed S1/jump: no sync jumps\n"
        );
        let mut other = built(Written::Updated { same_input: false }, Vec::new());
        assert!(
            FolderChanges { built: &other, out }
                .to_string()
                .starts_with("  updated in place from /raw (--update): none")
        );
        other.raw_input.session = Some("/sessions/day1".into());
        assert!(
            FolderChanges { built: &other, out }
                .to_string()
                .starts_with("  updated in place from /sessions/day1 (--update)")
        );
    }
}
