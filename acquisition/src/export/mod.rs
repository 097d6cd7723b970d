//! Exports a recorded take to the UnderPressure raw layout, so that the
//! dataset builder reads recordings and vendor exports alike:
//!
//! ```text
//! OUT/subjects.csv                        the take's subject (other rows kept)
//! OUT/<subject>/xsens.mvnx/<take>.mvnx    MVNX 4 from the suit's raw MVN datagrams
//! OUT/<subject>/moticon.txt/<take>.txt    OpenGo text export from the insoles' raw bytes
//! ```
//!
//! The raw channels are the truth: every datagram is parsed again with the
//! drivers' parsers (the JSON samples beside them are not read), so an export
//! made with a fixed parser recovers what an older recorder decoded wrongly.
//! A datagram that does not parse is counted and skipped, as the live
//! receivers do. Lost samples stay absent: index gaps in the MVNX file, empty
//! fields on the insoles' time grid in the text export, which is how both
//! vendors' files show them and what the readers and the sync expect.

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use glam::{Quat, Vec3};
use serde::Serialize;
use underfoot_drivers::mvn_stream::{
    CentreOfMass, Datagram, LinearItem, Message, QuatItem, Reassembled, Reassembler,
};
use underfoot_drivers::mvnx::{Element, FrameType, MvnxFrame, MvnxWriter, full_body_header};
use underfoot_drivers::opengo::{Decimals, OpenGoFormat, OpenGoHeader, write_opengo_to};
use underfoot_drivers::underpressure::{read_subjects, write_subjects_to};
use underfoot_drivers::{SEGMENT_COUNT, Segment, Skeleton, Subject};

use crate::config::SubjectConfig;
use crate::error::AcqError;
use crate::manifest::{MANIFEST_FILE, Manifest, TakeEntry};
use crate::rawlog::{TAKE_METADATA, scan};

mod insoles;
mod session;
mod suit;
mod text;

pub use session::{SessionExport, TemporaryExport, export_session, export_session_for_build};
pub use text::SessionExportLines;

use insoles::*;
use suit::*;

/// What to export from a take.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct ExportOptions {
    /// The suit device (an `mvn` device) by name; `None`: the take's only one.
    pub suit: Option<String>,
    /// The insole devices by name: one `opengo` device, or `ble` devices
    /// covering left and right. Empty: the first opengo device, else the ble
    /// devices.
    pub insoles: Vec<String>,
    /// The MVN character (avatar) to export, 0 for the first suit of a stream.
    pub character: u8,
}

/// What an export wrote and what it found in the raw bytes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ExportSummary {
    pub take: String,
    pub subject: String,
    /// Files written.
    pub mvnx: PathBuf,
    pub opengo: PathBuf,
    pub subjects_csv: PathBuf,
    pub suit_device: String,
    /// Normal frames written (one per pose sample counter).
    pub suit_frames: u64,
    /// Frames missing between the first and the last (gaps in `index`).
    pub suit_frames_missing: u64,
    /// The frame rate written in the header, from the median time-code step, Hz.
    pub suit_rate_hz: f64,
    /// Suit datagrams (or reassembled messages) that did not parse.
    pub suit_malformed: u64,
    /// Pose samples received more than once (the first copy is kept).
    pub suit_duplicates: u64,
    /// Whether the header's skeleton and calibration frames come from a
    /// recorded scale (13) message.
    pub suit_calibrated: bool,
    pub insole_devices: Vec<String>,
    /// Rows of the text export (the insoles' time grid from first to last sample).
    pub insole_rows: u64,
    /// Rows holding each side's sample, left then right.
    pub insole_rows_per_side: [u64; 2],
    /// Rows without each side's sample (lost or not yet recording), left then right.
    pub insole_rows_missing: [u64; 2],
    pub insole_malformed: u64,
    pub insole_duplicates: u64,
    /// Everything an operator should know about the export.
    pub notes: Vec<String>,
}

/// One raw message as logged.
struct RawMessage {
    log_ns: u64,
    data: Vec<u8>,
}

/// One device of the take's log.
struct RawDevice {
    name: String,
    kind: String,
    metadata: BTreeMap<String, String>,
    messages: Vec<RawMessage>,
}

/// Writes take `take` of the session in `session_dir` to `out_raw_dir` in the
/// UnderPressure layout; see the module documentation.
pub fn export_take(
    session_dir: &Path,
    take: &str,
    out_raw_dir: &Path,
    opts: &ExportOptions,
) -> Result<ExportSummary, AcqError> {
    let manifest_path = session_dir.join(MANIFEST_FILE);
    let manifest = Manifest::load(session_dir)?;
    let entry = manifest.take(take).ok_or_else(|| AcqError::Export {
        path: manifest_path.clone(),
        what: format!(
            "no take `{take}` in the manifest (takes: {})",
            list(manifest.takes.iter().map(|t| t.name.as_str()))
        ),
    })?;
    let log_path = session_dir.join(&entry.file);
    let (devices, take_meta) = read_raw(&log_path)?;
    let mut notes = Vec::new();
    // The take's own subject, checked before anything is written.
    let subject = take_subject(&manifest, entry, &take_meta, &manifest_path, &mut notes)?;
    let start_utc = take_meta
        .get("start_utc")
        .cloned()
        .unwrap_or_else(|| entry.start_utc.clone());
    let start = chrono::DateTime::parse_from_rfc3339(&start_utc).map_err(|e| AcqError::Export {
        path: log_path.clone(),
        what: format!("start_utc `{start_utc}`: expected an RFC 3339 time ({e})"),
    })?;
    let start_ms = start.timestamp_millis();

    let suit = pick_suit(&devices, opts, &log_path)?;
    let insoles = pick_insoles(&devices, opts, &log_path)?;

    let subject_dir = out_raw_dir.join(&subject.id);
    let mvnx_path = subject_dir.join("xsens.mvnx").join(format!("{take}.mvnx"));
    let text_path = subject_dir.join("moticon.txt").join(format!("{take}.txt"));

    let suit_take = read_suit(suit, opts.character, &log_path)?;
    let suit_out = write_suit(
        &suit_take,
        &mvnx_path,
        &SuitLabels {
            subject: &subject.id,
            take,
            session: &session_name(session_dir),
            device: &suit.name,
            file: &entry.file,
            start_ms,
            start_text: start.format("%a %b %e %H:%M:%S%.3f %Y").to_string(),
        },
        &mut notes,
    )?;

    let grid = match &insoles {
        Insoles::OpenGo(d) => opengo_grid(d, &log_path, &mut notes)?,
        Insoles::Ble(ds) => ble_grid(ds, &log_path, &mut notes)?,
    };
    let mut header = OpenGoHeader::new(OpenGoFormat::Current);
    // The recorder's clock is UTC; the app writes its local time here, which
    // the builder does not use to align.
    header.start_time = Some(start.naive_utc());
    header.start_timestamp_ms = Some(start_ms);
    header.duration_s = grid.time_s.last().copied();
    header.insole_size = Some(subject.insole_size);
    header.recording_type = Some("normal".into());
    header.name = Some(take.to_string());
    header.notes = Some(format!(
        "underfoot export of {} from {}",
        entry.file,
        list(insoles.names())
    ));
    header.tag = Some(String::new());
    let export = grid.to_export(header);
    atomic_write(&text_path, |out| {
        write_opengo_to(out, &export, Decimals::Moticon)
    })?;

    let csv_path = out_raw_dir.join("subjects.csv");
    merge_subject(&csv_path, &subject, &mut notes)?;

    if suit_take.malformed > 0 {
        notes.push(format!(
            "{}: {} raw datagrams did not parse and were skipped",
            suit.name, suit_take.malformed
        ));
    }
    if grid.malformed > 0 {
        notes.push(format!(
            "{}: {} raw datagrams did not parse and were skipped",
            list(insoles.names()),
            grid.malformed
        ));
    }
    Ok(ExportSummary {
        take: take.to_string(),
        subject: subject.id.clone(),
        mvnx: mvnx_path,
        opengo: text_path,
        subjects_csv: csv_path,
        suit_device: suit.name.clone(),
        suit_frames: suit_take.poses.len() as u64,
        suit_frames_missing: suit_out.missing,
        suit_rate_hz: suit_out.rate_hz,
        suit_malformed: suit_take.malformed,
        suit_duplicates: suit_take.duplicates,
        suit_calibrated: suit_out.calibrated,
        insole_devices: insoles.names().map(str::to_string).collect(),
        insole_rows: grid.time_s.len() as u64,
        insole_rows_per_side: [0, 1].map(|s| grid.present_rows(s)),
        insole_rows_missing: [0, 1].map(|s| grid.time_s.len() as u64 - grid.present_rows(s)),
        insole_malformed: grid.malformed,
        insole_duplicates: grid.duplicates,
        notes,
    })
}

fn list<'a>(names: impl Iterator<Item = &'a str>) -> String {
    let v: Vec<&str> = names.collect();
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
}

fn session_name(dir: &Path) -> String {
    dir.file_name()
        .map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into())
}

/// The raw channels of a log with their messages, and the take's metadata.
fn read_raw(path: &Path) -> Result<(Vec<RawDevice>, BTreeMap<String, String>), AcqError> {
    let mut devices: Vec<RawDevice> = Vec::new();
    let summary = scan(path, |m| {
        let Some((device, "raw")) = m.channel.device_and_stream() else {
            return;
        };
        let i = match devices.iter().position(|d| d.name == device) {
            Some(i) => i,
            None => {
                devices.push(RawDevice {
                    name: device.to_string(),
                    kind: m.channel.metadata.get("kind").cloned().unwrap_or_default(),
                    metadata: m.channel.metadata.clone(),
                    messages: Vec::new(),
                });
                devices.len() - 1
            }
        };
        devices[i].messages.push(RawMessage {
            log_ns: m.log_time_ns,
            data: m.data.to_vec(),
        });
    })?;
    // A device that sent nothing still has its channel: it is named in errors.
    for c in &summary.channels {
        if let Some((device, "raw")) = c.device_and_stream()
            && !devices.iter().any(|d| d.name == device)
        {
            devices.push(RawDevice {
                name: device.to_string(),
                kind: c.metadata.get("kind").cloned().unwrap_or_default(),
                metadata: c.metadata.clone(),
                messages: Vec::new(),
            });
        }
    }
    let meta = summary
        .metadata
        .iter()
        .find(|(n, _)| n == TAKE_METADATA)
        .map(|(_, m)| m.clone())
        .unwrap_or_default();
    Ok((devices, meta))
}

fn named<'a>(
    devices: &'a [RawDevice],
    name: &str,
    kinds: &[&str],
    path: &Path,
) -> Result<&'a RawDevice, AcqError> {
    let d = devices.iter().find(|d| d.name == name).ok_or_else(|| {
        AcqError::device(
            name,
            format!(
                "not in {} (devices: {})",
                path.display(),
                list(devices.iter().map(|d| d.name.as_str()))
            ),
        )
    })?;
    if !kinds.contains(&d.kind.as_str()) {
        return Err(AcqError::device(
            name,
            format!(
                "in {} it is a `{}` device, expected {}",
                path.display(),
                d.kind,
                kinds.join(" or ")
            ),
        ));
    }
    Ok(d)
}

fn pick_suit<'a>(
    devices: &'a [RawDevice],
    opts: &ExportOptions,
    path: &Path,
) -> Result<&'a RawDevice, AcqError> {
    if let Some(name) = &opts.suit {
        return named(devices, name, &["mvn"], path);
    }
    let suits: Vec<&RawDevice> = devices.iter().filter(|d| d.kind == "mvn").collect();
    match suits.as_slice() {
        [one] => Ok(one),
        [] => Err(AcqError::Export {
            path: path.to_path_buf(),
            what: "no `mvn` device: the export needs the suit's stream".into(),
        }),
        many => Err(AcqError::Export {
            path: path.to_path_buf(),
            what: format!(
                "{} `mvn` devices ({}): name the suit to export",
                many.len(),
                list(many.iter().map(|d| d.name.as_str()))
            ),
        }),
    }
}

enum Insoles<'a> {
    OpenGo(&'a RawDevice),
    Ble(Vec<&'a RawDevice>),
}

impl<'a> Insoles<'a> {
    fn names(&self) -> impl Iterator<Item = &'a str> + use<'a> {
        let v: Vec<&'a RawDevice> = match self {
            Insoles::OpenGo(d) => vec![*d],
            Insoles::Ble(ds) => ds.clone(),
        };
        v.into_iter().map(|d| d.name.as_str())
    }
}

fn pick_insoles<'a>(
    devices: &'a [RawDevice],
    opts: &ExportOptions,
    path: &Path,
) -> Result<Insoles<'a>, AcqError> {
    if !opts.insoles.is_empty() {
        let picked = opts
            .insoles
            .iter()
            .map(|n| named(devices, n, &["opengo", "ble"], path))
            .collect::<Result<Vec<_>, _>>()?;
        return match picked.as_slice() {
            [one] if one.kind == "opengo" => Ok(Insoles::OpenGo(one)),
            all if all.iter().all(|d| d.kind == "ble") => Ok(Insoles::Ble(picked)),
            _ => Err(AcqError::Export {
                path: path.to_path_buf(),
                what: format!(
                    "insoles {}: expected one opengo device or ble devices, not a mix",
                    list(picked.iter().map(|d| d.name.as_str()))
                ),
            }),
        };
    }
    if let Some(d) = devices.iter().find(|d| d.kind == "opengo") {
        return Ok(Insoles::OpenGo(d));
    }
    let ble: Vec<&RawDevice> = devices.iter().filter(|d| d.kind == "ble").collect();
    if ble.is_empty() {
        return Err(AcqError::Export {
            path: path.to_path_buf(),
            what: "no insole device (`opengo` or `ble`): the export needs the insoles".into(),
        });
    }
    Ok(Insoles::Ble(ble))
}

/// The subject of a take, as configured when it started: the manifest's
/// entry, else (manifests written before subjects were recorded per take) the
/// `subject` of the take log's metadata record, which the recorder always
/// wrote per take, else the session's first `[subject]`. Notes say which was
/// used when it is not the entry's, and which fields are unknown.
fn take_subject(
    manifest: &Manifest,
    entry: &TakeEntry,
    take_meta: &BTreeMap<String, String>,
    manifest_path: &Path,
    notes: &mut Vec<String>,
) -> Result<Subject, AcqError> {
    let bad = |what: String| AcqError::Export {
        path: manifest_path.to_path_buf(),
        what,
    };
    let config: SubjectConfig = match (&entry.subject, take_meta.get("subject")) {
        (Some(s), _) => s.clone(),
        (None, Some(text)) => {
            notes.push(format!(
                "the manifest has no subject for take `{}` (written before subjects were recorded per take): the take log's subject is used",
                entry.name
            ));
            serde_json::from_str(text).map_err(|e| {
                bad(format!(
                    "take `{}`: the log's subject is not a [subject] table: {e}",
                    entry.name
                ))
            })?
        }
        (None, None) => {
            notes.push(format!(
                "the manifest has no subject for take `{}` (written before subjects were recorded per take): the session's subject is used",
                entry.name
            ));
            serde_json::from_value(manifest.subject.clone())
                .map_err(|e| bad(format!("`subject` is not a [subject] table: {e}")))?
        }
    };
    let subject = config.to_subject().map_err(|what| AcqError::Config {
        file: manifest_path.display().to_string(),
        what: format!("take `{}`: {what}", entry.name),
    })?;
    Ok(subject)
}

/// Adds or replaces the subject's row of `subjects.csv`, keeping the others.
/// A field the take's subject does not know keeps the existing row's value
/// (filled in by hand, or by an export of a take that knew it) instead of
/// being emptied; what stays unknown is written empty and noted.
fn merge_subject(path: &Path, subject: &Subject, notes: &mut Vec<String>) -> Result<(), AcqError> {
    let mut subjects = if path.exists() {
        read_subjects(path).map_err(|e| AcqError::Export {
            path: path.to_path_buf(),
            what: format!("expected an UnderPressure subjects.csv to merge into: {e}"),
        })?
    } else {
        Vec::new()
    };
    let mut merged = subject.clone();
    match subjects.iter_mut().find(|s| s.id == subject.id) {
        Some(s) => {
            merged.sex = merged.sex.or(s.sex);
            merged.age_years = merged.age_years.or(s.age_years);
            merged.arm_span_cm = merged.arm_span_cm.or(s.arm_span_cm);
            let kept: Vec<&str> = subject
                .missing_fields()
                .into_iter()
                .filter(|f| !merged.missing_fields().contains(f))
                .collect();
            if !kept.is_empty() {
                notes.push(format!(
                    "subjects.csv: {}'s {} kept from the existing row (not in the take's [subject])",
                    subject.id,
                    kept.join(", ")
                ));
            }
            let changed = changed_fields(s, &merged);
            if !changed.is_empty() {
                // One row per subject: the takes of this subject exported
                // before are built with the new row too.
                notes.push(format!(
                    "subjects.csv: {}'s row changed ({}): every take of {} in this folder is built with it",
                    subject.id,
                    changed.join(", "),
                    subject.id
                ));
            }
            *s = merged.clone();
        }
        None => subjects.push(merged.clone()),
    }
    let missing = merged.missing_fields();
    if !missing.is_empty() {
        notes.push(format!(
            "subjects.csv: {} has no {} in the take's [subject]: written empty (build accepts it and warns; add them to [subject] in the session config for the next takes)",
            subject.id,
            missing.join(", ")
        ));
    }
    atomic_write(path, |out| write_subjects_to(out, &subjects))
}

/// The fields that differ between two rows of a subject, as `name old -> new`
/// (an unknown value as `empty`).
fn changed_fields(old: &Subject, new: &Subject) -> Vec<String> {
    let text = |v: &Option<String>| v.clone().unwrap_or_else(|| "empty".to_string());
    subject_fields(old)
        .into_iter()
        .zip(subject_fields(new))
        .filter(|((_, a), (_, b))| a != b)
        .map(|((name, a), (_, b))| format!("{name} {} -> {}", text(&a), text(&b)))
        .collect()
}

/// A subject's `subjects.csv` fields by name, as text (`None`: unknown).
fn subject_fields(s: &Subject) -> [(&'static str, Option<String>); 7] {
    [
        ("sex", s.sex.map(|x| x.to_string())),
        ("age_years", s.age_years.map(|x| x.to_string())),
        ("height_cm", Some(s.height_cm.to_string())),
        ("shoe_length_cm", Some(s.shoe_length_cm.to_string())),
        ("arm_span_cm", s.arm_span_cm.map(|x| x.to_string())),
        ("weight_kg", Some(s.weight_kg.to_string())),
        ("insole_size", Some(s.insole_size.to_string())),
    ]
}

/// Writes `path` through a `.part` file renamed when complete: an interrupted
/// export leaves no half file for the builder to read.
fn atomic_write(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<(), AcqError> {
    if let Some(dir) = path.parent() {
        fs::create_dir_all(dir).map_err(|e| AcqError::io(dir, e))?;
    }
    let mut part = path.as_os_str().to_owned();
    part.push(".part");
    let part = PathBuf::from(part);
    let file = File::create(&part).map_err(|e| AcqError::io(&part, e))?;
    let mut out = BufWriter::with_capacity(1 << 20, file);
    write(&mut out).map_err(|e| AcqError::io(&part, e))?;
    out.flush().map_err(|e| AcqError::io(&part, e))?;
    drop(out);
    fs::rename(&part, path).map_err(|e| AcqError::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn subject_config(id: &str, weight_kg: f32) -> SubjectConfig {
        SubjectConfig {
            id: id.into(),
            weight_kg,
            height_m: 1.78,
            shoe_length_cm: 27.0,
            insole_size: 7,
            sex: None,
            age_years: None,
            arm_span_cm: None,
        }
    }

    #[test]
    fn a_take_without_its_own_subject_falls_back_to_its_log_then_to_the_session() {
        let session = serde_json::to_value(subject_config("S1", 70.0)).unwrap();
        let mut manifest = Manifest::new(session, String::new());
        let mut entry = TakeEntry {
            name: "walk_1".into(),
            file: "walk_1.mcap".into(),
            start_utc: "2026-12-15T10:00:00Z".into(),
            stop_utc: None,
            status: crate::manifest::TakeStatus::Complete,
            subject: Some(subject_config("S1", 72.0)),
            devices: Vec::new(),
            jumps: Vec::new(),
            notes: Vec::new(),
        };
        manifest.takes.push(entry.clone());
        let log = BTreeMap::from([(
            "subject".to_string(),
            serde_json::to_string(&subject_config("S1", 71.0)).unwrap(),
        )]);
        let path = Path::new("session.json");
        let mut notes = Vec::new();
        let weight =
            |entry: &TakeEntry, log: &BTreeMap<String, String>, notes: &mut Vec<String>| {
                take_subject(&manifest, entry, log, path, notes)
                    .unwrap()
                    .weight_kg
            };
        // The entry's own subject wins, without a note.
        assert_eq!(weight(&entry, &log, &mut notes), 72.0);
        assert!(notes.is_empty(), "{notes:?}");
        // An old manifest: the log's metadata, then the session's subject.
        entry.subject = None;
        assert_eq!(weight(&entry, &log, &mut notes), 71.0);
        assert!(notes[0].contains("the take log's subject"), "{notes:?}");
        assert_eq!(weight(&entry, &BTreeMap::new(), &mut notes), 70.0);
        assert!(notes[1].contains("the session's subject"), "{notes:?}");
        // A log subject that is not a [subject] table is an error naming the take.
        let bad = BTreeMap::from([("subject".to_string(), "{\"id\": 3}".to_string())]);
        let e = take_subject(&manifest, &entry, &bad, path, &mut notes)
            .unwrap_err()
            .to_string();
        assert!(e.contains("walk_1") && e.contains("session.json"), "{e}");
    }

    #[test]
    fn the_rate_of_whole_millisecond_time_codes_is_not_the_single_step_rate() {
        // 240 Hz written in whole ms: steps of 4 and 5 ms.
        let s: Vec<(u32, u32)> = (0..2400u32)
            .map(|i| (i, (f64::from(i) * 1000.0 / 240.0).round() as u32))
            .collect();
        assert_eq!(rate_from_time_codes(&s), Some(240.0));
        // Gaps in the counter do not change it.
        let gappy: Vec<(u32, u32)> = s.iter().copied().filter(|(i, _)| i % 7 != 3).collect();
        assert_eq!(rate_from_time_codes(&gappy), Some(240.0));
        assert_eq!(rate_from_time_codes(&s[..1]), None);
    }
}
