//! A recorded session as build input: its complete and recovered takes
//! exported into one raw folder, after checking that the folder's one
//! `subjects.csv` row per subject fits every take of that subject.

use std::path::Path;

use crate::config::SubjectConfig;
use crate::error::AcqError;
use crate::manifest::{MANIFEST_FILE, Manifest, TakeEntry, TakeStatus};

use super::{ExportOptions, ExportSummary, export_take};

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
    for (i, a) in takes.iter().enumerate() {
        let Some(sa) = &a.subject else { continue };
        for b in &takes[i + 1..] {
            let Some(sb) = &b.subject else { continue };
            if sa.id != sb.id {
                continue;
            }
            if let Some((field, va, vb)) = differences(sa, sb).into_iter().next() {
                return Some(format!(
                    "subject {}'s takes disagree on {field} ({} {va}, {} {vb}): subjects.csv holds one row per subject, so one take would be built with the other's value; export the takes with `export-take` into separate folders, or give the subject of the later takes its own id",
                    sa.id, a.name, b.name
                ));
            }
        }
    }
    None
}

/// The fields both subjects know and disagree on: (name, a's value, b's).
fn differences(a: &SubjectConfig, b: &SubjectConfig) -> Vec<(&'static str, String, String)> {
    fn known<T: PartialEq + ToString>(
        name: &'static str,
        a: Option<T>,
        b: Option<T>,
    ) -> Option<(&'static str, String, String)> {
        match (a, b) {
            (Some(a), Some(b)) if a != b => Some((name, a.to_string(), b.to_string())),
            _ => None,
        }
    }
    [
        known("weight_kg", Some(a.weight_kg), Some(b.weight_kg)),
        known("height_m", Some(a.height_m), Some(b.height_m)),
        known(
            "shoe_length_cm",
            Some(a.shoe_length_cm),
            Some(b.shoe_length_cm),
        ),
        known("insole_size", Some(a.insole_size), Some(b.insole_size)),
        known("sex", a.sex.clone(), b.sex.clone()),
        known("age_years", a.age_years, b.age_years),
        known("arm_span_cm", a.arm_span_cm, b.arm_span_cm),
    ]
    .into_iter()
    .flatten()
    .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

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
