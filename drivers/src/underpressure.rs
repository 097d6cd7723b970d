//! The UnderPressure dataset layout: `subjects.csv` and the per-take `sync.csv`.
//!
//! `subjects.csv` columns: `Id,Gender,Age,Height,Shoe Length,Arm Length,Weight,Insoles Size`
//! (height, shoe length and arm span in cm, weight in kg). `sync.csv` has the header
//! `obj,start,stop` and one row per device (`mocap`, `left_insole`, `right_insole`):
//! the first and last frame index, in that device's own frames, of the synchronised span.

use std::fs::File;
use std::io::{self, Read, Write};
use std::path::Path;

use thiserror::Error;

use crate::subject::{Sex, Subject};

/// A layout read error: the file, the 1-based line and what was wrong.
#[derive(Debug, Error)]
#[error("{file}: line {line}: {kind}")]
pub struct LayoutError {
    pub file: String,
    pub line: u64,
    pub kind: LayoutErrorKind,
}

#[derive(Debug, Error)]
pub enum LayoutErrorKind {
    #[error("I/O error: {0}")]
    Io(#[from] io::Error),
    #[error("malformed CSV: {0}")]
    Csv(String),
    #[error("missing column `{0}`")]
    MissingColumn(&'static str),
    #[error("column `{column}`: expected {expected}, found `{value}`")]
    Value {
        column: &'static str,
        expected: &'static str,
        value: String,
    },
    #[error("{0}")]
    Subject(#[from] crate::subject::SubjectError),
    #[error("unknown device `{0}`, expected mocap, left_insole or right_insole")]
    UnknownDevice(String),
    #[error("device `{0}` appears twice")]
    DuplicateDevice(String),
    #[error("no row for device `{0}`")]
    MissingDevice(&'static str),
    #[error("device `{device}`: stop {stop} is before start {start}")]
    EmptySpan {
        device: &'static str,
        start: i64,
        stop: i64,
    },
}

const SUBJECT_COLUMNS: [&str; 8] = [
    "Id",
    "Gender",
    "Age",
    "Height",
    "Shoe Length",
    "Arm Length",
    "Weight",
    "Insoles Size",
];

fn open(path: &Path) -> Result<(String, File), LayoutError> {
    let name = path.display().to_string();
    match File::open(path) {
        Ok(f) => Ok((name, f)),
        Err(e) => Err(LayoutError {
            file: name,
            line: 0,
            kind: e.into(),
        }),
    }
}

fn csv_reader(source: impl Read) -> csv::Reader<impl Read> {
    csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .flexible(false)
        .from_reader(source)
}

fn csv_error(file: &str, e: csv::Error) -> LayoutError {
    let line = e.position().map_or(0, |p| p.line());
    LayoutError {
        file: file.to_string(),
        line,
        kind: LayoutErrorKind::Csv(e.to_string()),
    }
}

/// Column indices of `names` in a header, by name.
fn columns<const N: usize>(
    file: &str,
    header: &csv::StringRecord,
    names: [&'static str; N],
) -> Result<[usize; N], LayoutError> {
    let mut out = [0; N];
    for (slot, name) in out.iter_mut().zip(names) {
        *slot = header.iter().position(|h| h == name).ok_or(LayoutError {
            file: file.to_string(),
            line: 1,
            kind: LayoutErrorKind::MissingColumn(name),
        })?;
    }
    Ok(out)
}

/// An optional cell: `Some(None)` when empty (unknown), `Some(Some(v))` when
/// it parses, `None` when it holds something that does not parse (an error:
/// only emptiness means unknown).
fn optional<T>(cell: &str, parse: impl FnOnce(&str) -> Option<T>) -> Option<Option<T>> {
    if cell.is_empty() {
        Some(None)
    } else {
        parse(cell).map(Some)
    }
}

pub fn read_subjects(path: impl AsRef<Path>) -> Result<Vec<Subject>, LayoutError> {
    let (name, f) = open(path.as_ref())?;
    read_subjects_from(f, &name)
}

pub fn read_subjects_from(source: impl Read, file: &str) -> Result<Vec<Subject>, LayoutError> {
    let mut rdr = csv_reader(source);
    let header = rdr.headers().map_err(|e| csv_error(file, e))?.clone();
    let cols = columns(file, &header, SUBJECT_COLUMNS)?;
    let mut subjects = Vec::new();
    for record in rdr.records() {
        let record = record.map_err(|e| csv_error(file, e))?;
        let line = record.position().map_or(0, |p| p.line());
        let err = |kind| LayoutError {
            file: file.to_string(),
            line,
            kind,
        };
        let field = |i: usize| record.get(cols[i]).unwrap_or("");
        let bad = |i: usize, expected: &'static str| {
            err(LayoutErrorKind::Value {
                column: SUBJECT_COLUMNS[i],
                expected,
                value: field(i).to_string(),
            })
        };
        let num = |i: usize| field(i).parse::<f32>().map_err(|_| bad(i, "a number"));
        // Gender, Age and Arm Length may be empty (unknown): an export writes
        // what the session config knew. A cell with text must still parse.
        let sex = optional(field(1), Sex::from_code).ok_or_else(|| bad(1, "M, F or empty"))?;
        let age_years = optional(field(2), |v| v.parse().ok())
            .ok_or_else(|| bad(2, "an age in whole years, or empty"))?;
        let arm_span_cm = optional(field(5), |v| v.parse::<f32>().ok())
            .ok_or_else(|| bad(5, "a number, or empty"))?;
        let subject = Subject {
            id: field(0).to_string(),
            sex,
            age_years,
            height_cm: num(3)?,
            shoe_length_cm: num(4)?,
            arm_span_cm,
            weight_kg: num(6)?,
            insole_size: field(7).parse().map_err(|_| bad(7, "an insole size"))?,
        };
        subject.validate().map_err(|e| err(e.into()))?;
        subjects.push(subject);
    }
    Ok(subjects)
}

pub fn write_subjects(path: impl AsRef<Path>, subjects: &[Subject]) -> io::Result<()> {
    write_subjects_to(File::create(path)?, subjects)
}

pub fn write_subjects_to(out: impl Write, subjects: &[Subject]) -> io::Result<()> {
    let mut w = csv::Writer::from_writer(out);
    w.write_record(SUBJECT_COLUMNS)?;
    for s in subjects {
        // An unknown field is an empty cell, which `read_subjects` reads back
        // as unknown.
        let or_empty = |v: Option<String>| v.unwrap_or_default();
        w.write_record([
            s.id.clone(),
            or_empty(s.sex.map(|x| x.code().to_string())),
            or_empty(s.age_years.map(|x| x.to_string())),
            s.height_cm.to_string(),
            s.shoe_length_cm.to_string(),
            or_empty(s.arm_span_cm.map(|x| x.to_string())),
            s.weight_kg.to_string(),
            s.insole_size.to_string(),
        ])?;
    }
    w.flush()
}

/// First and last frame index of a device's synchronised span, in its own frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Span {
    pub start: i64,
    pub stop: i64,
}

impl Span {
    /// The fractional source index of output frame `k` of `n`:
    /// `start + k / n * (stop - start)`, each step rounded to `f32` as the
    /// published preprocessing computes it (PyTorch's default dtype), so that a
    /// dataset built from a `sync.csv` samples the published instants: in f64
    /// the index of a 2-minute take would differ by up to 1e-3 frames (4 µs,
    /// 0.02 mm of a foot at 5 m/s).
    pub fn source_index(self, k: usize, n: usize) -> f64 {
        let ratio = k as f32 / n as f32;
        (ratio * (self.stop - self.start) as f32 + self.start as f32) as f64
    }
}

/// A take's `sync.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SyncSpans {
    pub mocap: Span,
    pub left_insole: Span,
    pub right_insole: Span,
}

const DEVICES: [&str; 3] = ["mocap", "left_insole", "right_insole"];

impl SyncSpans {
    /// Output frames at `target_hz` from mocap at `mocap_hz`:
    /// `round((mocap.stop - mocap.start) * target_hz / mocap_hz)` (UnderPressure uses 100 and 240),
    /// halves to even as Python's `round` does.
    pub fn output_frames(&self, mocap_hz: f64, target_hz: f64) -> usize {
        ((self.mocap.stop - self.mocap.start) as f64 * target_hz / mocap_hz)
            .round_ties_even()
            .max(0.0) as usize
    }
}

pub fn read_sync(path: impl AsRef<Path>) -> Result<SyncSpans, LayoutError> {
    let (name, f) = open(path.as_ref())?;
    read_sync_from(f, &name)
}

pub fn read_sync_from(source: impl Read, file: &str) -> Result<SyncSpans, LayoutError> {
    let mut rdr = csv_reader(source);
    let header = rdr.headers().map_err(|e| csv_error(file, e))?.clone();
    let cols = columns(file, &header, ["obj", "start", "stop"])?;
    let mut spans: [Option<Span>; 3] = [None; 3];
    let mut last_line = 1;
    for record in rdr.records() {
        let record = record.map_err(|e| csv_error(file, e))?;
        let line = record.position().map_or(0, |p| p.line());
        last_line = line;
        let err = |kind| LayoutError {
            file: file.to_string(),
            line,
            kind,
        };
        let obj = record.get(cols[0]).unwrap_or("");
        let device = DEVICES
            .iter()
            .position(|d| *d == obj)
            .ok_or_else(|| err(LayoutErrorKind::UnknownDevice(obj.to_string())))?;
        let index = |i: usize, column: &'static str| {
            let v = record.get(cols[i]).unwrap_or("");
            v.parse::<i64>().map_err(|_| {
                err(LayoutErrorKind::Value {
                    column,
                    expected: "an integer frame index",
                    value: v.to_string(),
                })
            })
        };
        let span = Span {
            start: index(1, "start")?,
            stop: index(2, "stop")?,
        };
        if span.stop < span.start {
            return Err(err(LayoutErrorKind::EmptySpan {
                device: DEVICES[device],
                start: span.start,
                stop: span.stop,
            }));
        }
        if spans[device].replace(span).is_some() {
            return Err(err(LayoutErrorKind::DuplicateDevice(obj.to_string())));
        }
    }
    let get = |i: usize| {
        spans[i].ok_or(LayoutError {
            file: file.to_string(),
            line: last_line,
            kind: LayoutErrorKind::MissingDevice(DEVICES[i]),
        })
    };
    Ok(SyncSpans {
        mocap: get(0)?,
        left_insole: get(1)?,
        right_insole: get(2)?,
    })
}

pub fn write_sync(path: impl AsRef<Path>, spans: &SyncSpans) -> io::Result<()> {
    write_sync_to(File::create(path)?, spans)
}

pub fn write_sync_to(out: impl Write, spans: &SyncSpans) -> io::Result<()> {
    let mut w = csv::Writer::from_writer(out);
    w.write_record(["obj", "start", "stop"])?;
    for (name, s) in DEVICES
        .iter()
        .zip([spans.mocap, spans.left_insole, spans.right_insole])
    {
        w.write_record([*name, &s.start.to_string(), &s.stop.to_string()])?;
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    const SUBJECTS: &str = "Id,Gender,Age,Height,Shoe Length,Arm Length,Weight,Insoles Size\nS1,M,48,175,28,173,91,6\nS4,F,25,167,27,162,65,4\n";

    #[test]
    fn reads_subjects_by_column_name() {
        let s = read_subjects_from(SUBJECTS.as_bytes(), "subjects.csv").unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(
            s[1],
            Subject {
                id: "S4".into(),
                sex: Some(Sex::Female),
                age_years: Some(25),
                height_cm: 167.0,
                shoe_length_cm: 27.0,
                arm_span_cm: Some(162.0),
                weight_kg: 65.0,
                insole_size: 4
            }
        );
        let mut out = Vec::new();
        write_subjects_to(&mut out, &s).unwrap();
        assert_eq!(String::from_utf8(out).unwrap(), SUBJECTS);
    }

    const HEADER: &str = "Id,Gender,Age,Height,Shoe Length,Arm Length,Weight,Insoles Size\n";

    #[test]
    fn unknown_fields_are_empty_cells_both_ways() {
        let s = Subject {
            id: "S1".into(),
            sex: None,
            age_years: None,
            height_cm: 178.0,
            shoe_length_cm: 27.0,
            arm_span_cm: None,
            weight_kg: 72.5,
            insole_size: 7,
        };
        let mut out = Vec::new();
        write_subjects_to(&mut out, std::slice::from_ref(&s)).unwrap();
        assert_eq!(
            String::from_utf8(out.clone()).unwrap(),
            format!("{HEADER}S1,,,178,27,,72.5,7\n")
        );
        assert_eq!(read_subjects_from(&out[..], "subjects.csv").unwrap(), [s]);
        // Spaces around an empty cell are trimmed away: still unknown.
        let text = format!("{HEADER}S2, , ,170,26,  ,60,5\n");
        let back = read_subjects_from(text.as_bytes(), "subjects.csv").unwrap();
        assert_eq!(
            back[0].missing_fields(),
            ["sex", "age_years", "arm_span_cm"]
        );
    }

    #[test]
    fn a_malformed_cell_names_the_file_line_and_column() {
        for (row, column, value) in [
            (
                "S1,M,48,175,28,173,91,6\nS2,X,30,170,26,170,60,5",
                "Gender",
                "X",
            ),
            (
                "S1,M,48,175,28,173,91,6\nS2,F,thirty,170,26,170,60,5",
                "Age",
                "thirty",
            ),
            (
                "S1,M,48,175,28,173,91,6\nS2,F,30,170,26,1.7m,60,5",
                "Arm Length",
                "1.7m",
            ),
            // The required fields may not be empty.
            (
                "S1,M,48,175,28,173,91,6\nS2,F,30,170,26,170,,5",
                "Weight",
                "",
            ),
            (
                "S1,M,48,175,28,173,91,6\nS2,F,30,,26,170,60,5",
                "Height",
                "",
            ),
            (
                "S1,M,48,175,28,173,91,6\nS2,F,30,170,26,170,60,",
                "Insoles Size",
                "",
            ),
        ] {
            let text = format!("{HEADER}{row}\n");
            let e = read_subjects_from(text.as_bytes(), "subjects.csv").unwrap_err();
            assert_eq!(e.line, 3, "{e}");
            assert!(
                matches!(&e.kind, LayoutErrorKind::Value { column: c, value: v, .. } if *c == column && v == value),
                "{e}"
            );
            let shown = e.to_string();
            assert!(
                shown.starts_with(&format!(
                    "subjects.csv: line 3: column `{column}`: expected "
                )),
                "{shown}"
            );
        }
        // A known arm span must still be a plausible one.
        let text = format!("{HEADER}S1,M,48,175,28,-3,91,6\n");
        let e = read_subjects_from(text.as_bytes(), "subjects.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "subjects.csv: line 2: subject S1: arm_span_cm must be a positive finite number, got -3"
        );
    }

    mod round_trip {
        use super::*;
        use proptest::prelude::*;

        /// Positive finite values: `to_string` writes the shortest text that
        /// parses back to the same f32, so any of them must survive.
        fn positive() -> impl Strategy<Value = f32> {
            1e-3f32..1e4f32
        }

        prop_compose! {
            fn subject()(
                id in "S[0-9]{1,3}",
                sex in proptest::option::of(prop_oneof![Just(Sex::Female), Just(Sex::Male)]),
                age_years in proptest::option::of(0u32..130),
                height_cm in positive(),
                shoe_length_cm in positive(),
                arm_span_cm in proptest::option::of(positive()),
                weight_kg in positive(),
                insole_size in 1u8..=8,
            ) -> Subject {
                Subject {
                    id,
                    sex,
                    age_years,
                    height_cm,
                    shoe_length_cm,
                    arm_span_cm,
                    weight_kg,
                    insole_size,
                }
            }
        }

        proptest! {
            #[test]
            fn write_then_read_gives_the_subjects_back(subjects in proptest::collection::vec(subject(), 0..6)) {
                let mut out = Vec::new();
                write_subjects_to(&mut out, &subjects).unwrap();
                let back = read_subjects_from(&out[..], "subjects.csv").unwrap();
                prop_assert_eq!(&back, &subjects);
                // And writing what was read gives the same bytes.
                let mut again = Vec::new();
                write_subjects_to(&mut again, &back).unwrap();
                prop_assert_eq!(again, out);
            }
        }
    }

    #[test]
    fn negative_weight_names_the_line() {
        let text = "Id,Gender,Age,Height,Shoe Length,Arm Length,Weight,Insoles Size\nS1,M,48,175,28,173,-91,6\n";
        let e = read_subjects_from(text.as_bytes(), "subjects.csv").unwrap_err();
        assert_eq!(e.line, 2);
        assert_eq!(
            e.to_string(),
            "subjects.csv: line 2: subject S1: weight_kg must be a positive finite number, got -91"
        );
    }

    #[test]
    fn missing_column_is_named() {
        let e = read_subjects_from("Id,Gender\nS1,M\n".as_bytes(), "s.csv").unwrap_err();
        assert!(
            matches!(e.kind, LayoutErrorKind::MissingColumn("Age")),
            "{e}"
        );
    }

    #[test]
    fn sync_round_trip_and_index_mapping() {
        let text =
            "obj,start,stop\nmocap,480,24480\nleft_insole,190,10190\nright_insole,195,10195\n";
        let s = read_sync_from(text.as_bytes(), "sync.csv").unwrap();
        assert_eq!(
            s.mocap,
            Span {
                start: 480,
                stop: 24480
            }
        );
        assert_eq!(s.output_frames(240.0, 100.0), 10000);
        assert_eq!(s.left_insole.source_index(5000, 10000), 5190.0);
        // 1/10000 and 2.4 are not f32 values: 482.4 becomes its nearest f32,
        // 482.399994 (ulp 3.05e-5 at 482).
        assert_eq!(s.mocap.source_index(1, 10000), 482.399_993_896_484_4);
        // 30 mocap frames are 12.5 output frames: Python rounds half to even.
        let half = SyncSpans {
            mocap: Span { start: 0, stop: 30 },
            ..s
        };
        assert_eq!(half.output_frames(240.0, 100.0), 12);
        let mut out = Vec::new();
        write_sync_to(&mut out, &s).unwrap();
        assert_eq!(String::from_utf8(out).unwrap(), text);
    }

    #[test]
    fn sync_is_written_byte_for_byte() {
        let spans = SyncSpans {
            mocap: Span {
                start: -3,
                stop: 24480,
            },
            left_insole: Span { start: 0, stop: 0 },
            right_insole: Span {
                start: i64::MIN,
                stop: i64::MAX,
            },
        };
        let mut out = Vec::new();
        write_sync_to(&mut out, &spans).unwrap();
        assert_eq!(
            out,
            b"obj,start,stop\nmocap,-3,24480\nleft_insole,0,0\nright_insole,-9223372036854775808,9223372036854775807\n"
        );
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sync.csv");
        write_sync(&path, &spans).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), out);
    }

    #[test]
    fn sync_errors() {
        let e = read_sync_from(
            "obj,start,stop\nmocap,1,2\nleft_insole,x,3\n".as_bytes(),
            "a.csv",
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "a.csv: line 3: column `start`: expected an integer frame index, found `x`"
        );
        let e = read_sync_from(
            "obj,start,stop\nmocap,1,2\nleft_insole,1,3\n".as_bytes(),
            "a.csv",
        )
        .unwrap_err();
        assert!(
            matches!(e.kind, LayoutErrorKind::MissingDevice("right_insole")),
            "{e}"
        );
        let e = read_sync_from("obj,start,stop\nsuit,1,2\n".as_bytes(), "a.csv").unwrap_err();
        assert!(matches!(e.kind, LayoutErrorKind::UnknownDevice(_)), "{e}");
        let e = read_sync_from("obj,start,stop\nmocap,5,2\n".as_bytes(), "a.csv").unwrap_err();
        assert!(matches!(e.kind, LayoutErrorKind::EmptySpan { .. }), "{e}");
        let e = read_sync_from("obj,start,stop\nmocap,1,2,3\n".as_bytes(), "a.csv").unwrap_err();
        assert_eq!(e.line, 2, "{e}");
    }
}
