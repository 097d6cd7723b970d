//! The exports' text forms, as `underfoot export-take` and `underfoot build`
//! (of a recorded session) print them.

use std::fmt;
use std::path::Path;

use super::{ExportSummary, SessionExport};

/// The take, its frames and rows (and what was missing), the files written
/// and the notes, a line each.
impl fmt::Display for ExportSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} ({}): {} suit frames at {:.0} Hz ({} missing), {} insole rows ({} and {} missing)",
            self.take,
            self.subject,
            self.suit_frames,
            self.suit_rate_hz,
            self.suit_frames_missing,
            self.insole_rows,
            self.insole_rows_missing[0],
            self.insole_rows_missing[1]
        )?;
        for p in [&self.mvnx, &self.opengo, &self.subjects_csv] {
            writeln!(f, "  {}", p.display())?;
        }
        for n in &self.notes {
            writeln!(f, "  note: {n}")?;
        }
        Ok(())
    }
}

/// A session's export for a build, a line per take skipped or exported
/// (with its notes), each naming the session folder as given.
pub struct SessionExportLines<'a> {
    pub session: &'a Path,
    pub export: &'a SessionExport,
}

impl fmt::Display for SessionExportLines<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let path = self.session.display();
        for (take, status) in &self.export.skipped {
            writeln!(f, "session {path}: take {take} is {status}, skipped")?;
        }
        for s in &self.export.exported {
            writeln!(
                f,
                "session {path}: exported {} ({} suit frames, {} insole rows)",
                s.take, s.suit_frames, s.insole_rows
            )?;
            for note in &s.notes {
                writeln!(f, "  note: {note}")?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manifest::TakeStatus;

    fn summary() -> ExportSummary {
        ExportSummary {
            take: "walk".into(),
            subject: "S1".into(),
            mvnx: "raw/S1/xsens.mvnx/walk.mvnx".into(),
            opengo: "raw/S1/moticon.txt/walk.txt".into(),
            subjects_csv: "raw/subjects.csv".into(),
            suit_device: "suit".into(),
            suit_frames: 2400,
            suit_frames_missing: 3,
            suit_rate_hz: 240.2,
            suit_malformed: 0,
            suit_duplicates: 0,
            suit_calibrated: true,
            insole_devices: vec!["insoles".into()],
            insole_rows: 1000,
            insole_rows_per_side: [990, 995],
            insole_rows_missing: [10, 5],
            insole_malformed: 0,
            insole_duplicates: 0,
            notes: vec!["two jumps".into()],
        }
    }

    #[test]
    fn a_take_export_lists_its_counts_files_and_notes() {
        assert_eq!(
            summary().to_string(),
            "walk (S1): 2400 suit frames at 240 Hz (3 missing), 1000 insole rows (10 and 5 missing)\n\
             \x20 raw/S1/xsens.mvnx/walk.mvnx\n\
             \x20 raw/S1/moticon.txt/walk.txt\n\
             \x20 raw/subjects.csv\n\
             \x20 note: two jumps\n"
        );
    }

    #[test]
    fn a_session_export_names_the_session_on_every_take() {
        let export = SessionExport {
            exported: vec![summary()],
            skipped: vec![("run".into(), TakeStatus::Failed)],
        };
        let lines = SessionExportLines {
            session: Path::new("day1"),
            export: &export,
        };
        assert_eq!(
            lines.to_string(),
            "session day1: take run is failed, skipped\n\
             session day1: exported walk (2400 suit frames, 1000 insole rows)\n\
             \x20 note: two jumps\n"
        );
    }
}
