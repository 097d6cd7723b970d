//! A recorded session as build input: its complete and recovered takes
//! exported into one raw folder, after checking that the folder's one
//! `subjects.csv` row per subject fits every take of that subject.

use std::path::{Path, PathBuf};

use underfoot_drivers::Subject;

use crate::error::AcqError;
use crate::manifest::{MANIFEST_FILE, Manifest, TakeEntry, TakeStatus};

use super::{ExportOptions, ExportSummary, export_take, subject_fields};

/// A session exported into a temporary raw folder for a build
/// ([`export_session_for_build`]): the folder is deleted when this is
/// dropped, the session is never written to.
#[derive(Debug)]
pub struct TemporaryExport {
    dir: tempfile::TempDir,
    /// The session folder, canonical.
    pub session: PathBuf,
    pub export: SessionExport,
}

impl TemporaryExport {
    /// The raw folder (the UnderPressure layout) the takes were exported to.
    pub fn raw_dir(&self) -> &Path {
        self.dir.path()
    }
}

/// Exports the session in `session_dir` as [`export_session`] does, into a
/// new temporary folder: a build reads a recorded session without writing
/// into it (the raw logs and the manifest stay as the recorder left them).
pub fn export_session_for_build(
    session_dir: &Path,
    opts: &ExportOptions,
) -> Result<TemporaryExport, AcqError> {
    let session = std::fs::canonicalize(session_dir).map_err(|e| AcqError::io(session_dir, e))?;
    let dir = tempfile::Builder::new()
        .prefix("underfoot-session-export-")
        .tempdir()
        .map_err(|e| AcqError::io(&std::env::temp_dir(), e))?;
    let export = export_session(&session, dir.path(), opts)?;
    Ok(TemporaryExport {
        dir,
        session,
        export,
    })
}

/// What [`export_session`] wrote and left out.
#[derive(Clone, Debug, PartialEq)]
pub struct SessionExport {
    pub exported: Vec<ExportSummary>,
    /// Takes neither complete nor recovered, with their status.
    pub skipped: Vec<(String, TakeStatus)>,
}

/// Exports every complete or recovered take of the session in `session_dir`
/// to `out_raw_dir` (see [`export_take`]). Refused before anything is
/// written when no take is exportable, or when two takes of one subject were
/// recorded with different values of a field: the layout holds one row per
/// subject, so one take would be built with the other's weight.
pub fn export_session(
    session_dir: &Path,
    out_raw_dir: &Path,
    opts: &ExportOptions,
) -> Result<SessionExport, AcqError> {
    let manifest = Manifest::load(session_dir)?;
    let manifest_path = session_dir.join(MANIFEST_FILE);
    let (takes, skipped): (Vec<&TakeEntry>, Vec<&TakeEntry>) = manifest
        .takes
        .iter()
        .partition(|t| matches!(t.status, TakeStatus::Complete | TakeStatus::Recovered));
    if takes.is_empty() {
        return Err(AcqError::Export {
            path: manifest_path,
            what: "no complete or recovered take to build".into(),
        });
    }
    if let Some(conflict) = subject_conflict(&takes) {
        return Err(AcqError::Export {
            path: manifest_path,
            what: conflict,
        });
    }
    let mut exported = Vec::new();
    for t in takes {
        exported.push(export_take(session_dir, &t.name, out_raw_dir, opts)?);
    }
    Ok(SessionExport {
        exported,
        skipped: skipped.iter().map(|t| (t.name.clone(), t.status)).collect(),
    })
}

/// The first field on which two takes of one subject disagree, as the
/// operator's message. A field one take leaves unknown is no disagreement:
/// the export keeps the value known.
fn subject_conflict(takes: &[&TakeEntry]) -> Option<String> {
    // A subject the config check let through always converts; one that does
    // not is the export's to refuse, with its own message.
    let subjects: Vec<Option<Subject>> = takes
        .iter()
        .map(|t| t.subject.as_ref().and_then(|s| s.to_subject().ok()))
        .collect();
    for (i, a) in takes.iter().enumerate() {
        let Some(sa) = &subjects[i] else { continue };
        for (b, sb) in takes.iter().zip(&subjects).skip(i + 1) {
            let Some(sb) = sb else { continue };
            if sa.id != sb.id {
                continue;
            }
            let both_known = subject_fields(sa)
                .into_iter()
                .zip(subject_fields(sb))
                .find_map(|((field, va), (_, vb))| match (va, vb) {
                    (Some(va), Some(vb)) if va != vb => Some((field, va, vb)),
                    _ => None,
                });
            if let Some((field, va, vb)) = both_known {
                return Some(format!(
                    "subject {}'s takes disagree on {field} ({} {va}, {} {vb}): subjects.csv holds one row per subject, so one take would be built with the other's value; export the takes with `export-take` into separate folders, or give the subject of the later takes its own id",
                    sa.id, a.name, b.name
                ));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::config::SubjectConfig;

    fn take(name: &str, id: &str, weight_kg: f32, sex: Option<&str>) -> TakeEntry {
        TakeEntry {
            name: name.into(),
            file: format!("{name}.mcap"),
            start_utc: "2026-12-20T00:00:00.000Z".into(),
            stop_utc: None,
            status: TakeStatus::Complete,
            subject: Some(SubjectConfig {
                id: id.into(),
                weight_kg,
                height_m: 1.78,
                shoe_length_cm: 27.0,
                insole_size: 7,
                sex: sex.map(str::to_string),
                age_years: None,
                arm_span_cm: None,
            }),
            devices: Vec::new(),
            jumps: Vec::new(),
            notes: Vec::new(),
        }
    }

    #[test]
    fn takes_of_one_subject_must_agree_on_what_both_know() {
        let t1 = take("t1", "S1", 74.0, None);
        let t2 = take("t2", "S1", 72.5, Some("F"));
        let e = subject_conflict(&[&t1, &t2]).unwrap();
        assert!(
            e.starts_with("subject S1's takes disagree on weight_kg (t1 74, t2 72.5)"),
            "{e}"
        );
        // One take knowing the sex and the other not is no conflict; another
        // subject's weight is not compared.
        let t3 = take("t3", "S1", 74.0, Some("F"));
        let t4 = take("t4", "S2", 60.0, Some("M"));
        assert_eq!(subject_conflict(&[&t1, &t3, &t4]), None);
        let t5 = take("t5", "S1", 74.0, Some("M"));
        let e = subject_conflict(&[&t3, &t5]).unwrap();
        assert!(e.contains("disagree on sex (t3 F, t5 M)"), "{e}");
    }
}
