//! Exports a recorded take to the UnderPressure raw layout, so that the
//! dataset builder reads recordings and vendor exports alike:
//!
//! ```text
//! OUT/subjects.csv                        the session's subject (other rows kept)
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
use underfoot_drivers::ble::InsoleFrame;
use underfoot_drivers::insole::InsoleSample;
use underfoot_drivers::mvn_stream::{
    CentreOfMass, Datagram, LinearItem, Message, QuatItem, Reassembled, Reassembler,
};
use underfoot_drivers::mvnx::{Element, FrameType, MvnxFrame, MvnxWriter, full_body_header};
use underfoot_drivers::opengo::{
    Channel, Decimals, OpenGoExport, OpenGoFormat, OpenGoHeader, Quantity, UdpLayout, UdpSample,
    write_opengo_to,
};
use underfoot_drivers::underpressure::{read_subjects, write_subjects_to};
use underfoot_drivers::{SEGMENT_COUNT, Segment, Side, Skeleton, Subject};

use crate::config::SubjectConfig;
use crate::error::AcqError;
use crate::manifest::{MANIFEST_FILE, Manifest};
use crate::rawlog::{TAKE_METADATA, scan};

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
    // The subject is checked before anything is written: a take without the
    // subject's metadata cannot go into subjects.csv.
    let subject_config: SubjectConfig =
        serde_json::from_value(manifest.subject.clone()).map_err(|e| AcqError::Export {
            path: manifest_path.clone(),
            what: format!("`subject` is not a [subject] table: {e}"),
        })?;
    let subject = subject_config
        .to_subject()
        .map_err(|what| AcqError::Config {
            file: manifest_path.display().to_string(),
            what,
        })?;
    let log_path = session_dir.join(&entry.file);
    let (devices, take_meta) = read_raw(&log_path)?;
    let start_utc = take_meta
        .get("start_utc")
        .cloned()
        .unwrap_or_else(|| entry.start_utc.clone());
    let start = chrono::DateTime::parse_from_rfc3339(&start_utc).map_err(|e| AcqError::Export {
        path: log_path.clone(),
        what: format!("start_utc `{start_utc}`: expected an RFC 3339 time ({e})"),
    })?;
    let start_ms = start.timestamp_millis();

    let mut notes = Vec::new();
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
    merge_subject(&csv_path, &subject)?;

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

/// One pose sample of the suit, with what arrived for it.
struct SuitSample {
    time_ms: u32,
    /// Host receive time of the pose message, ns since the Unix epoch.
    log_ns: u64,
    poses: Vec<QuatItem>,
    linear: Option<Vec<LinearItem>>,
    com: Option<CentreOfMass>,
}

struct SuitTake {
    /// By sample counter.
    poses: BTreeMap<u32, SuitSample>,
    /// The first scale message's segments: name and rest-pose origin, metres.
    scale: Option<Vec<(String, [f32; 3])>>,
    malformed: u64,
    duplicates: u64,
    /// Per-sample messages (22, 24) whose pose never arrived.
    orphans: u64,
}

/// Parses every raw datagram of the suit again and reassembles fragments.
fn read_suit(device: &RawDevice, character: u8, path: &Path) -> Result<SuitTake, AcqError> {
    let mut take = SuitTake {
        poses: BTreeMap::new(),
        scale: None,
        malformed: 0,
        duplicates: 0,
        orphans: 0,
    };
    let mut linear: BTreeMap<u32, Vec<LinearItem>> = BTreeMap::new();
    let mut com: BTreeMap<u32, CentreOfMass> = BTreeMap::new();
    let mut reassembler = Reassembler::new();
    for m in &device.messages {
        let Ok(d) = Datagram::parse(&m.data) else {
            take.malformed += 1;
            continue;
        };
        if d.header.character != character {
            continue;
        }
        let mut handle = |d: &Datagram<'_>, take: &mut SuitTake| {
            let h = d.header;
            let Ok(msg) = d.message() else {
                take.malformed += 1;
                return;
            };
            match msg {
                Message::PoseQuaternion(items) => {
                    if take.poses.contains_key(&h.sample_counter) {
                        take.duplicates += 1;
                        return;
                    }
                    take.poses.insert(
                        h.sample_counter,
                        SuitSample {
                            time_ms: h.time_code_ms,
                            log_ns: m.log_ns,
                            poses: items.collect(),
                            linear: None,
                            com: None,
                        },
                    );
                }
                Message::LinearKinematics(items) => {
                    linear.entry(h.sample_counter).or_insert(items.collect());
                }
                Message::CentreOfMass(c) => {
                    com.entry(h.sample_counter).or_insert(c);
                }
                Message::Scale(s) if take.scale.is_none() => {
                    take.scale = Some(s.to_owned().segments);
                }
                _ => {}
            }
        };
        if d.header.is_whole() {
            handle(&d, &mut take);
        } else {
            // One sender per raw channel: the source id is constant.
            match reassembler.push(0, &d) {
                Reassembled::Complete(whole) => handle(&whole, &mut take),
                Reassembled::Inconsistent => take.malformed += 1,
                Reassembled::Pending | Reassembled::DuplicateFragment => {}
            }
        }
    }
    for (counter, items) in linear {
        match take.poses.get_mut(&counter) {
            Some(s) => s.linear = Some(items),
            None => take.orphans += 1,
        }
    }
    for (counter, c) in com {
        match take.poses.get_mut(&counter) {
            Some(s) => s.com = Some(c),
            None => take.orphans += 1,
        }
    }
    if take.poses.is_empty() {
        return Err(AcqError::device(
            &device.name,
            format!(
                "{}: no pose (02) message for character {character} in {} raw datagrams",
                path.display(),
                device.messages.len()
            ),
        ));
    }
    Ok(take)
}

/// The 23 body segments of a per-segment message, in segment order, or `None`
/// if one is missing (a pose from a sender without the full body).
fn body_items<T: Copy>(items: &[T], id: impl Fn(&T) -> i32) -> Option<[T; SEGMENT_COUNT]> {
    let mut out: [Option<T>; SEGMENT_COUNT] = [None; SEGMENT_COUNT];
    for it in items {
        if let Some(s) = u32::try_from(id(it)).ok().and_then(Segment::from_wire_id) {
            out[s.index()].get_or_insert(*it);
        }
    }
    let mut full = [*items.first()?; SEGMENT_COUNT];
    for (f, o) in full.iter_mut().zip(out) {
        *f = o?;
    }
    Some(full)
}

struct SuitLabels<'a> {
    subject: &'a str,
    take: &'a str,
    session: &'a str,
    device: &'a str,
    file: &'a str,
    start_ms: i64,
    start_text: String,
}

struct SuitWritten {
    rate_hz: f64,
    missing: u64,
    calibrated: bool,
}

/// The frame rate from the time codes: the reciprocal of the median step per
/// sample, each step taken between samples `lag` counts apart (up to 240, a
/// second at MVN's usual rate), since the whole-millisecond time codes of a
/// single step (4 or 5 ms at 240 Hz) would give 250 Hz. `samples` are
/// (sample counter, time code ms) in counter order; lost samples only remove
/// steps.
fn rate_from_time_codes(samples: &[(u32, u32)]) -> Option<f64> {
    let (first, last) = (samples.first()?.0, samples.last()?.0);
    let lag = last.wrapping_sub(first).min(240);
    if lag == 0 {
        return None;
    }
    let mut steps: Vec<f64> = samples
        .iter()
        .filter_map(|a| {
            let want = a.0.checked_add(lag)?;
            let b = samples[samples.binary_search_by_key(&want, |s| s.0).ok()?];
            let dt = b.1.checked_sub(a.1)?;
            (dt > 0).then(|| f64::from(dt) / f64::from(lag))
        })
        .collect();
    if steps.is_empty() {
        return None;
    }
    steps.sort_by(f64::total_cmp);
    let median_ms = steps[steps.len() / 2];
    // Round away the float noise of the division (1000 / 4.1666.. ms).
    Some((1000.0 / median_ms * 1000.0).round() / 1000.0)
}

fn write_suit(
    take: &SuitTake,
    path: &Path,
    labels: &SuitLabels<'_>,
    notes: &mut Vec<String>,
) -> Result<SuitWritten, AcqError> {
    let device = labels.device;
    let mut frames: Vec<(u32, &SuitSample, [QuatItem; SEGMENT_COUNT])> = Vec::new();
    let mut partial = 0u64;
    for (&counter, s) in &take.poses {
        match body_items(&s.poses, |i| i.segment_id) {
            Some(body) => frames.push((counter, s, body)),
            None => partial += 1,
        }
    }
    if partial > 0 {
        notes.push(format!(
            "{device}: {partial} poses lack some of the 23 body segments and were left out"
        ));
    }
    let Some(&(first_counter, _, first_body)) = frames.first() else {
        return Err(AcqError::device(
            device,
            "no pose holds the 23 body segments (a full-body MVN stream was expected)",
        ));
    };
    let counters: Vec<(u32, u32)> = frames.iter().map(|(c, s, _)| (*c, s.time_ms)).collect();
    let rate_hz = match rate_from_time_codes(&counters) {
        Some(r) => r,
        None => {
            notes.push(format!(
                "{device}: one pose or no time-code steps: the frame rate is written as MVN's usual 240 Hz"
            ));
            240.0
        }
    };
    notes.push(format!(
        "{device}: frame rate {rate_hz} Hz from the median time-code step"
    ));

    // The rest pose: the scale message's segment origins with identity
    // orientations, as MVN's identity calibration frame holds it.
    let rest: Option<[Vec3; SEGMENT_COUNT]> = take.scale.as_ref().and_then(|segs| {
        let mut out = [None; SEGMENT_COUNT];
        for (name, origin) in segs {
            if let Some(s) = Segment::from_label(name) {
                out[s.index()] = Some(Vec3::from_array(*origin));
            }
        }
        let mut full = [Vec3::ZERO; SEGMENT_COUNT];
        for (f, o) in full.iter_mut().zip(out) {
            *f = o?;
        }
        Some(full)
    });
    let identity = [Quat::IDENTITY; SEGMENT_COUNT];
    let skeleton = match rest {
        Some(r) => Skeleton::from_pose(&identity, &r).ok(),
        None => None,
    };
    let calibrated = skeleton.is_some();
    let skeleton = match skeleton {
        Some(s) => s,
        None => {
            // Joint points of the header from the first pose; no calibration
            // frames, so readers take the skeleton from the first frame and
            // the sync interpolates positions.
            let q: Vec<Quat> = first_body
                .iter()
                .map(|i| {
                    let [w, x, y, z] = i.orientation_wxyz;
                    Quat::from_xyzw(x, y, z, w)
                })
                .collect();
            let p: Vec<Vec3> = first_body
                .iter()
                .map(|i| Vec3::from_array(i.position_m))
                .collect();
            notes.push(format!(
                "{device}: no scale (13) message with the 23 segments was recorded: the header's joint points come from the first pose and the file has no calibration frames"
            ));
            Skeleton::from_pose(&q, &p).unwrap_or(Skeleton {
                offsets_m: [Vec3::ZERO; SEGMENT_COUNT],
            })
        }
    };
    let comment = format!(
        "underfoot export of take {} (session {}) from device {}, {}",
        labels.take, labels.session, device, labels.file
    );
    let mut header = full_body_header(&skeleton, labels.subject, &comment, &[]);
    header.mvn_version = Some(format!(
        "underfoot-acquisition {}",
        env!("CARGO_PKG_VERSION")
    ));
    header.frame_rate_hz = rate_hz;
    header.rec_date = Some(labels.start_text.clone());
    header.rec_date_ms = Some(labels.start_ms);
    header.original_filename = Some(labels.file.to_string());
    header.configuration = Some("FullBody".into());

    let last_counter = frames.last().map_or(first_counter, |f| f.0);
    let span = u64::from(last_counter.wrapping_sub(first_counter)) + 1;
    let missing = span - frames.len() as u64;
    atomic_write(path, |out| {
        let mut w = MvnxWriter::new(out, &header)?;
        if let Some(rest) = rest.filter(|_| calibrated) {
            for t in [FrameType::Identity, FrameType::TPose, FrameType::TPoseIsb] {
                let mut f = MvnxFrame::new(t, 0.0, -1);
                f.set(
                    Element::Orientation,
                    identity.iter().flat_map(|q| [q.w, q.x, q.y, q.z]).collect(),
                );
                f.set(
                    Element::Position,
                    rest.iter().flat_map(|v| v.to_array()).collect(),
                );
                w.write_frame(&f)?;
            }
        }
        for (counter, s, body) in &frames {
            let index = i64::from(counter.wrapping_sub(first_counter));
            let mut f = MvnxFrame::new(FrameType::Normal, f64::from(s.time_ms), index);
            f.ms = Some((s.log_ns / 1_000_000) as f64);
            f.set(
                Element::Orientation,
                body.iter().flat_map(|i| i.orientation_wxyz).collect(),
            );
            f.set(
                Element::Position,
                body.iter().flat_map(|i| i.position_m).collect(),
            );
            if let Some(lin) = s
                .linear
                .as_ref()
                .and_then(|l| body_items(l, |i| i.segment_id))
            {
                f.set(
                    Element::Velocity,
                    lin.iter().flat_map(|i| i.velocity_m_s).collect(),
                );
                f.set(
                    Element::Acceleration,
                    lin.iter().flat_map(|i| i.acceleration_m_s2).collect(),
                );
            }
            if let Some(c) = &s.com {
                let mut v = c.position_m.to_vec();
                if let (Some(vel), Some(acc)) = (c.velocity_m_s, c.acceleration_m_s2) {
                    v.extend(vel);
                    v.extend(acc);
                }
                f.set(Element::CenterOfMass, v);
            }
            w.write_frame(&f)?;
        }
        w.finish()?;
        Ok(())
    })?;
    if take.orphans > 0 {
        notes.push(format!(
            "{device}: {} kinematics or centre-of-mass messages had no pose and were left out",
            take.orphans
        ));
    }
    if missing > 0 {
        notes.push(format!(
            "{device}: {missing} of {span} frames missing (index gaps)"
        ));
    }
    Ok(SuitWritten {
        rate_hz,
        missing,
        calibrated,
    })
}

/// The insoles on one time grid: row k at the grid's k-th instant.
struct InsoleGrid {
    time_s: Vec<f64>,
    /// Per side (left, right) and row: the sample, if it arrived.
    sides: [Vec<Option<InsoleSample>>; 2],
    malformed: u64,
    duplicates: u64,
}

impl InsoleGrid {
    fn present_rows(&self, side: usize) -> u64 {
        self.sides[side].iter().filter(|s| s.is_some()).count() as u64
    }

    /// Every per-side column for both sides, empty where a side's sample is
    /// missing (or a value is NaN: a channel the layout lacks), as the sim and
    /// the OpenGo software write them.
    fn to_export(&self, header: OpenGoHeader) -> OpenGoExport {
        let mut channels = Vec::new();
        for (s, side) in Side::BOTH.into_iter().enumerate() {
            for quantity in Quantity::all() {
                let values: Vec<f32> = self.sides[s]
                    .iter()
                    .map(|x| x.as_ref().map_or(f32::NAN, |x| value(x, quantity)))
                    .collect();
                let present = values.iter().map(|v| !v.is_nan()).collect();
                channels.push(Channel {
                    side,
                    quantity,
                    values,
                    present,
                });
            }
        }
        OpenGoExport {
            header,
            time_s: self.time_s.clone(),
            channels,
            extras: Vec::new(),
        }
    }
}

fn value(s: &InsoleSample, q: Quantity) -> f32 {
    match q {
        Quantity::Pressure(c) => s.pressure_n_cm2[usize::from(c) - 1],
        Quantity::Acceleration(a) => s.acceleration_g[usize::from(a)],
        Quantity::AngularRate(a) => s.angular_rate_dps[usize::from(a)],
        Quantity::TotalForce => s.total_force_n,
        Quantity::Cop(a) => s.cop[usize::from(a)],
    }
}

fn rate_of(device: &RawDevice, notes: &mut Vec<String>) -> Result<f64, AcqError> {
    match device.metadata.get("rate_hz") {
        Some(r) => match r.parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
            _ => Err(AcqError::device(
                &device.name,
                format!("channel metadata rate_hz `{r}`: expected a positive number of Hz"),
            )),
        },
        None => {
            notes.push(format!(
                "{}: no rate_hz in the channel metadata: a 100 Hz grid is assumed",
                device.name
            ));
            Ok(100.0)
        }
    }
}

/// An OpenGo device's datagrams on its own clock: row k at `t0 + k / rate`,
/// where `t0` is the earliest datagram's time; a datagram goes to the nearest
/// row, and rows no datagram reached keep empty fields.
fn opengo_grid(
    device: &RawDevice,
    path: &Path,
    notes: &mut Vec<String>,
) -> Result<InsoleGrid, AcqError> {
    let layout = match device.metadata.get("layout") {
        Some(l) => UdpLayout::parse(l).map_err(|e| {
            AcqError::device(
                &device.name,
                format!("{}: channel metadata layout: {e}", path.display()),
            )
        })?,
        None => UdpLayout::all_channels(),
    };
    let rate = rate_of(device, notes)?;
    let mut malformed = 0;
    let mut samples: Vec<UdpSample> = Vec::with_capacity(device.messages.len());
    let mut s = UdpSample::missing();
    for m in &device.messages {
        match layout.parse_datagram(&m.data, &mut s) {
            Ok(()) => samples.push(s),
            Err(_) => malformed += 1,
        }
    }
    let Some(t0) = samples.iter().map(|s| s.time_s).min_by(f64::total_cmp) else {
        return Err(AcqError::device(
            &device.name,
            format!(
                "{}: no datagram that parses among {} ({malformed} malformed)",
                path.display(),
                device.messages.len()
            ),
        ));
    };
    let mut rows: BTreeMap<u64, UdpSample> = BTreeMap::new();
    let mut duplicates = 0;
    for s in samples {
        let k = ((s.time_s - t0) * rate).round() as u64;
        // The first datagram of a row is kept, as the receiver keeps it.
        match rows.entry(k) {
            std::collections::btree_map::Entry::Vacant(slot) => {
                slot.insert(s);
            }
            std::collections::btree_map::Entry::Occupied(_) => duplicates += 1,
        }
    }
    let n = rows.keys().next_back().map_or(0, |k| k + 1) as usize;
    let mut grid = InsoleGrid {
        time_s: (0..n).map(|k| t0 + k as f64 / rate).collect(),
        sides: [vec![None; n], vec![None; n]],
        malformed,
        duplicates,
    };
    for (k, s) in rows {
        let k = k as usize;
        // The device's own time where it sent one; the grid's elsewhere.
        grid.time_s[k] = s.time_s;
        for (i, side) in Side::BOTH.into_iter().enumerate() {
            grid.sides[i][k] = s.side(side).to_sample(side, s.time_s);
        }
    }
    if duplicates > 0 {
        notes.push(format!(
            "{}: {duplicates} datagrams repeated a row's time and were left out",
            device.name
        ));
    }
    Ok(grid)
}

/// BLE insoles, one device per side, each with its own clock and counter:
/// a side's frame goes to row `sequence - first sequence + offset`, where the
/// offset between the sides comes from the host receive times (the earliest
/// arrival relative to its row, the least-delayed frame); the time column is
/// row / rate from the first row.
fn ble_grid(
    devices: &[&RawDevice],
    path: &Path,
    notes: &mut Vec<String>,
) -> Result<InsoleGrid, AcqError> {
    struct SideFrames {
        rate: f64,
        /// (row relative to the first sequence, host time s, frame)
        frames: Vec<(i64, f64, InsoleFrame)>,
        /// The host time of row 0: min over frames of host time − row / rate.
        anchor_s: f64,
    }
    let mut malformed = 0;
    let mut sides: [Option<SideFrames>; 2] = [None, None];
    let mut names: [Option<&str>; 2] = [None, None];
    for d in devices {
        let rate = rate_of(d, notes)?;
        let mut frames = Vec::new();
        let mut side = None;
        let mut first_seq = None;
        for m in &d.messages {
            let Ok(f) = InsoleFrame::decode(&m.data) else {
                malformed += 1;
                continue;
            };
            let s = *side.get_or_insert(f.side);
            if f.side != s {
                // One peripheral is one side: a frame of the other is corrupt.
                malformed += 1;
                continue;
            }
            let first = *first_seq.get_or_insert(f.sequence);
            // Relative to the first frame within ±2³¹, so a wrap of the
            // counter or a late frame keeps its place.
            let k = i64::from(f.sequence.wrapping_sub(first) as i32);
            frames.push((k, m.log_ns as f64 * 1e-9, f));
        }
        let Some(side) = side else {
            notes.push(format!("{}: no valid frame", d.name));
            continue;
        };
        let i = if side == Side::Left { 0 } else { 1 };
        if let Some(other) = names[i] {
            return Err(AcqError::Export {
                path: path.to_path_buf(),
                what: format!(
                    "ble devices {other} and {} are both the {side} insole: pick one",
                    d.name
                ),
            });
        }
        names[i] = Some(d.name.as_str());
        let anchor_s = frames
            .iter()
            .map(|(k, t, _)| t - *k as f64 / rate)
            .fold(f64::INFINITY, f64::min);
        sides[i] = Some(SideFrames {
            rate,
            frames,
            anchor_s,
        });
    }
    let present: Vec<&SideFrames> = sides.iter().flatten().collect();
    let Some(rate) = present.first().map(|s| s.rate) else {
        return Err(AcqError::Export {
            path: path.to_path_buf(),
            what: format!(
                "no valid BLE insole frame from {}",
                list(devices.iter().map(|d| d.name.as_str()))
            ),
        });
    };
    for (i, side) in Side::BOTH.into_iter().enumerate() {
        if names[i].is_none() {
            notes.push(format!("no {side} BLE insole: its columns are empty"));
        }
    }
    let t_anchor = present
        .iter()
        .map(|s| s.anchor_s)
        .fold(f64::INFINITY, f64::min);
    let mut placed: [Vec<(i64, InsoleFrame)>; 2] = [Vec::new(), Vec::new()];
    for (i, s) in sides.iter().enumerate() {
        let Some(s) = s else { continue };
        let offset = ((s.anchor_s - t_anchor) * rate).round() as i64;
        placed[i] = s.frames.iter().map(|(k, _, f)| (k + offset, *f)).collect();
    }
    let k0 = placed.iter().flatten().map(|(k, _)| *k).min().unwrap_or(0);
    let n = placed
        .iter()
        .flatten()
        .map(|(k, _)| k - k0 + 1)
        .max()
        .unwrap_or(0) as usize;
    let mut grid = InsoleGrid {
        time_s: (0..n).map(|k| k as f64 / rate).collect(),
        sides: [vec![None; n], vec![None; n]],
        malformed,
        duplicates: 0,
    };
    for (i, frames) in placed.iter().enumerate() {
        for (k, f) in frames {
            let row = (k - k0) as usize;
            if grid.sides[i][row].is_some() {
                grid.duplicates += 1;
                continue;
            }
            grid.sides[i][row] = Some(f.to_sample(grid.time_s[row]));
        }
    }
    notes.push(format!(
        "BLE insoles: rows from the sequence numbers at {rate} Hz, the sides aligned by host receive time"
    ));
    Ok(grid)
}

/// Adds or replaces the subject's row of `subjects.csv`, keeping the others.
fn merge_subject(path: &Path, subject: &Subject) -> Result<(), AcqError> {
    let mut subjects = if path.exists() {
        read_subjects(path).map_err(|e| AcqError::Export {
            path: path.to_path_buf(),
            what: format!("expected an UnderPressure subjects.csv to merge into: {e}"),
        })?
    } else {
        Vec::new()
    };
    match subjects.iter_mut().find(|s| s.id == subject.id) {
        Some(s) => *s = subject.clone(),
        None => subjects.push(subject.clone()),
    }
    atomic_write(path, |out| write_subjects_to(out, &subjects))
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
