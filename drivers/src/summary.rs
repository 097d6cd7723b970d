//! What a file of each format holds, in a few numbers and names: the typed
//! summaries that `underfoot inspect` prints. With feature `serde` a
//! [`FileSummary`] serialises as `inspect --json` prints it: one object, its
//! `format` first (the [`FileFormat::name`]), then the summary's fields in
//! their declared order, each f32 as its shortest decimal.

use std::path::Path;

use chrono::NaiveDateTime;
use thiserror::Error;

use crate::body::Side;
use crate::format::{FileFormat, SniffError, sniff_file};
use crate::mvnx::{Element, FrameType, MvnxError, MvnxReader};
use crate::opengo::{OpenGoError, OpenGoExport, OpenGoFormat, read_opengo};
use crate::subject::Subject;
use crate::underpressure::{LayoutError, Span, SyncSpans, read_subjects, read_sync};

/// UnderPressure's mocap rate: a `sync.csv`'s mocap indices count 240 Hz frames.
pub(crate) const UNDERPRESSURE_MOCAP_HZ: f64 = 240.0;
/// UnderPressure's dataset rate: a synchronised take is resampled to 100 Hz.
pub(crate) const UNDERPRESSURE_OUTPUT_HZ: f64 = 100.0;

/// A file's summary, by format.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize), serde(tag = "format"))]
pub enum FileSummary {
    #[cfg_attr(feature = "serde", serde(rename = "mvnx"))]
    Mvnx(MvnxSummary),
    #[cfg_attr(feature = "serde", serde(rename = "opengo-txt"))]
    OpenGoText(OpenGoSummary),
    #[cfg_attr(feature = "serde", serde(rename = "underpressure-sync-csv"))]
    UnderPressureSync(SyncSummary),
    #[cfg_attr(feature = "serde", serde(rename = "underpressure-subjects-csv"))]
    UnderPressureSubjects(SubjectsSummary),
}

/// Why a file could not be summarised: the reader's own error, which names
/// the file and the line or byte.
#[derive(Debug, Error)]
pub enum SummaryError {
    #[error(transparent)]
    Sniff(#[from] SniffError),
    #[error(transparent)]
    Mvnx(#[from] MvnxError),
    #[error(transparent)]
    OpenGo(#[from] OpenGoError),
    #[error(transparent)]
    Layout(#[from] LayoutError),
}

impl FileSummary {
    /// Reads the file at `path` as `format`, or where `None` as the format its
    /// first bytes say ([`sniff_file`]).
    pub fn read(
        path: impl AsRef<Path>,
        format: Option<FileFormat>,
    ) -> Result<FileSummary, SummaryError> {
        let path = path.as_ref();
        let format = match format {
            Some(f) => f,
            None => sniff_file(path)?,
        };
        Ok(match format {
            FileFormat::Mvnx => FileSummary::Mvnx(MvnxSummary::read(path)?),
            FileFormat::OpenGoText => {
                FileSummary::OpenGoText(OpenGoSummary::of(&read_opengo(path)?))
            }
            FileFormat::UnderPressureSync => {
                FileSummary::UnderPressureSync(SyncSummary::of(read_sync(path)?))
            }
            FileFormat::UnderPressureSubjects => {
                FileSummary::UnderPressureSubjects(SubjectsSummary {
                    subjects: read_subjects(path)?,
                })
            }
        })
    }

    pub fn format(&self) -> FileFormat {
        match self {
            FileSummary::Mvnx(_) => FileFormat::Mvnx,
            FileSummary::OpenGoText(_) => FileFormat::OpenGoText,
            FileSummary::UnderPressureSync(_) => FileFormat::UnderPressureSync,
            FileSummary::UnderPressureSubjects(_) => FileFormat::UnderPressureSubjects,
        }
    }
}

/// An MVNX file: its header and one pass over its normal frames.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct MvnxSummary {
    /// The `mvnx[version]` attribute (3 or 4).
    pub version: u32,
    pub mvn_version: Option<String>,
    pub frame_rate_hz: f64,
    /// Normal frames (calibration frames apart).
    pub frames: usize,
    /// `frames / frame_rate_hz`; 0 without a rate.
    pub duration_s: f64,
    /// The first and the last normal frame's `time`, seconds.
    pub first_time_s: Option<f64>,
    pub last_time_s: Option<f64>,
    pub segments: Vec<String>,
    pub sensors: Vec<String>,
    pub joints: Vec<String>,
    pub calibration_frames: Vec<FrameType>,
    /// The first frame's elements, in file order.
    pub elements: Vec<Element>,
    /// Whether the segments are the 23 of MVN's full body.
    pub full_body: bool,
    /// NaN values over every element of every frame.
    pub missing_values: usize,
}

impl MvnxSummary {
    pub fn read(path: impl AsRef<Path>) -> Result<MvnxSummary, MvnxError> {
        let mut reader = MvnxReader::open(path)?;
        let tally = reader.tally()?;
        let h = reader.header();
        let rate = h.frame_rate_hz;
        Ok(MvnxSummary {
            version: h.version,
            mvn_version: h.mvn_version.clone(),
            frame_rate_hz: rate,
            frames: tally.frames,
            duration_s: if rate > 0.0 {
                tally.frames as f64 / rate
            } else {
                0.0
            },
            first_time_s: tally.time_span_ms.map(|(first, _)| first / 1000.0),
            last_time_s: tally.time_span_ms.map(|(_, last)| last / 1000.0),
            segments: h.segments.iter().map(|s| s.label.clone()).collect(),
            sensors: h.sensors.clone(),
            joints: h.joints.iter().map(|j| j.label.clone()).collect(),
            calibration_frames: reader
                .calibration()
                .iter()
                .map(|f| f.frame_type.clone())
                .collect(),
            elements: tally.elements,
            full_body: h.body_columns().is_ok(),
            missing_values: tally.missing_values,
        })
    }
}

/// One value for each insole.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct PerSide<T> {
    pub left: T,
    pub right: T,
}

impl<T> PerSide<T> {
    pub(crate) fn from_fn(mut f: impl FnMut(Side) -> T) -> PerSide<T> {
        PerSide {
            left: f(Side::Left),
            right: f(Side::Right),
        }
    }
}

/// An OpenGo text export.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct OpenGoSummary {
    pub version: OpenGoFormat,
    /// From the timestamps (the reciprocal of the median step); `None` under two rows.
    pub frame_rate_hz: Option<f64>,
    pub frames: usize,
    /// First to last row plus one step, to the microsecond; 0 without a rate.
    pub duration_s: f64,
    /// `# Start time`, local time of the recording app (`YYYY-MM-DD hh:mm:ss.sss`).
    #[cfg_attr(feature = "serde", serde(serialize_with = "as_text"))]
    pub start_time: Option<NaiveDateTime>,
    pub insole_size: Option<u8>,
    /// Sides with at least one column.
    pub sides: Vec<Side>,
    pub serial_numbers: PerSide<Option<String>>,
    /// Rows where every column of the side is empty.
    pub missing_rows: PerSide<usize>,
    /// Empty cells over the side's columns.
    pub missing_values: PerSide<usize>,
    pub extra_columns: Vec<String>,
}

impl OpenGoSummary {
    pub fn of(e: &OpenGoExport) -> OpenGoSummary {
        let h = &e.header;
        let rate = e.frame_rate_hz();
        let duration_s = match (e.time_s.first(), e.time_s.last(), rate) {
            // To the microsecond: the times are written to the 10 ms, and the sum
            // would otherwise print 27.330000000000002.
            (Some(a), Some(b), Some(r)) => ((b - a + 1.0 / r) * 1e6).round() / 1e6,
            _ => 0.0,
        };
        OpenGoSummary {
            version: h.format,
            frame_rate_hz: rate,
            frames: e.rows(),
            duration_s,
            start_time: h.start_time,
            insole_size: h.insole_size,
            sides: e.sides(),
            serial_numbers: PerSide::from_fn(|s| h.serial(s).map(str::to_string)),
            missing_rows: PerSide::from_fn(|s| e.missing_rows(s)),
            missing_values: PerSide::from_fn(|s| {
                e.channels
                    .iter()
                    .filter(|c| c.side == s)
                    .map(|c| c.missing_count())
                    .sum()
            }),
            extra_columns: e.extras.iter().map(|x| x.name.clone()).collect(),
        }
    }
}

/// A take's `sync.csv`: each device's span and the frames the dataset gets.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct SyncSummary {
    pub mocap: Span,
    pub left_insole: Span,
    pub right_insole: Span,
    /// Output frames at UnderPressure's dataset rate, 100 Hz, from the
    /// mocap's 240 Hz indices ([`SyncSpans::output_frames`]).
    pub frames: usize,
    pub frame_rate_hz: f64,
}

impl SyncSummary {
    pub fn of(spans: SyncSpans) -> SyncSummary {
        SyncSummary {
            mocap: spans.mocap,
            left_insole: spans.left_insole,
            right_insole: spans.right_insole,
            frames: spans.output_frames(UNDERPRESSURE_MOCAP_HZ, UNDERPRESSURE_OUTPUT_HZ),
            frame_rate_hz: UNDERPRESSURE_OUTPUT_HZ,
        }
    }
}

/// A `subjects.csv`: each subject's row, serialised as `{"id", "sex" ("F",
/// "M" or null), "age_years", "height_cm", "shoe_length_cm", "arm_span_cm",
/// "weight_kg", "insole_size"}`.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct SubjectsSummary {
    #[cfg_attr(feature = "serde", serde(serialize_with = "subject_rows"))]
    pub subjects: Vec<Subject>,
}

#[cfg(feature = "serde")]
fn as_text<T: std::fmt::Display, S: serde::Serializer>(
    v: &Option<T>,
    s: S,
) -> Result<S::Ok, S::Error> {
    match v {
        Some(v) => s.collect_str(v),
        None => s.serialize_none(),
    }
}

#[cfg(feature = "serde")]
fn subject_rows<S: serde::Serializer>(subjects: &[Subject], s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::{SerializeMap, SerializeSeq};
    struct Row<'a>(&'a Subject);
    impl serde::Serialize for Row<'_> {
        fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            let x = self.0;
            let mut m = s.serialize_map(Some(8))?;
            m.serialize_entry("id", &x.id)?;
            m.serialize_entry("sex", &x.sex.map(|v| v.code()))?;
            m.serialize_entry("age_years", &x.age_years)?;
            m.serialize_entry("height_cm", &x.height_cm)?;
            m.serialize_entry("shoe_length_cm", &x.shoe_length_cm)?;
            m.serialize_entry("arm_span_cm", &x.arm_span_cm)?;
            m.serialize_entry("weight_kg", &x.weight_kg)?;
            m.serialize_entry("insole_size", &x.insole_size)?;
            m.end()
        }
    }
    let mut seq = s.serialize_seq(Some(subjects.len()))?;
    for x in subjects {
        seq.serialize_element(&Row(x))?;
    }
    seq.end()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(name: &str, text: &str) -> (tempfile::TempDir, std::path::PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        (dir, path)
    }

    #[test]
    fn a_sync_csv_has_its_spans_and_the_frames_at_100_hz() {
        let (_dir, path) = file(
            "walk_1.csv",
            "obj,start,stop\nmocap,449,752\nleft_insole,677,1183\nright_insole,676,1182\n",
        );
        let s = FileSummary::read(&path, None).unwrap();
        let FileSummary::UnderPressureSync(sync) = &s else {
            panic!("{s:?}")
        };
        assert_eq!(
            sync.mocap,
            Span {
                start: 449,
                stop: 752
            }
        );
        assert_eq!(sync.right_insole.stop, 1182);
        // 303 mocap frames at 240 Hz: round(126.25) frames at 100 Hz.
        assert_eq!(sync.frames, 126);
        assert_eq!(s.format(), FileFormat::UnderPressureSync);
    }

    #[test]
    fn subjects_keep_their_rows_and_unknown_cells() {
        let (_dir, path) = file(
            "subjects.csv",
            "Id,Gender,Age,Height,Shoe Length,Arm Length,Weight,Insoles Size\n\
             S1,F,31,178.3,26.7,,61.9,5\nS2,,40,170,25,160.5,70.25,6\n",
        );
        let FileSummary::UnderPressureSubjects(s) = FileSummary::read(&path, None).unwrap() else {
            panic!("not subjects")
        };
        let ids: Vec<&str> = s.subjects.iter().map(|x| x.id.as_str()).collect();
        assert_eq!(ids, ["S1", "S2"]);
        assert_eq!(s.subjects[0].arm_span_cm, None);
        assert_eq!(s.subjects[1].sex, None);
        assert_eq!(s.subjects[1].weight_kg, 70.25);
    }

    /// A one-insole export (the left side's 16 cells) of three rows, the
    /// second with its first cell empty.
    pub(super) fn left_only() -> String {
        let header: Vec<String> = (1..=16)
            .map(|c| format!("left pressure {c}[N/cm²]"))
            .collect();
        let row = |t: &str, first: &str| {
            let rest = vec!["2.5"; 15].join("\t");
            format!("{t}\t{first}\t{rest}\n")
        };
        format!(
            "# Size: 6\n# time\t{}\n{}{}{}",
            header.join("\t"),
            row("0.00", "1.5"),
            row("0.01", ""),
            row("0.02", "1.5")
        )
    }

    #[test]
    fn an_opengo_export_counts_rows_and_gaps_per_side() {
        let (_dir, path) = file("left.txt", &left_only());
        let FileSummary::OpenGoText(s) = FileSummary::read(&path, None).unwrap() else {
            panic!("not OpenGo")
        };
        assert_eq!(s.version, OpenGoFormat::Current);
        assert_eq!(s.frame_rate_hz, Some(100.0));
        assert_eq!(s.frames, 3);
        // 0.00 to 0.02 s and one 10 ms step, to the microsecond.
        assert_eq!(s.duration_s, 0.03);
        assert_eq!(s.insole_size, Some(6));
        assert_eq!(s.sides, [Side::Left]);
        assert_eq!(
            s.serial_numbers,
            PerSide {
                left: None,
                right: None
            }
        );
        // A side without columns misses every row.
        assert_eq!(s.missing_rows, PerSide { left: 0, right: 3 });
        assert_eq!(s.missing_values, PerSide { left: 1, right: 0 });
        assert!(s.extra_columns.is_empty());
    }

    #[test]
    fn a_format_given_is_read_as_such_and_its_error_names_the_file() {
        let (_dir, path) = file("left.txt", &left_only());
        let e = FileSummary::read(&path, Some(FileFormat::Mvnx)).unwrap_err();
        assert!(matches!(e, SummaryError::Mvnx(_)), "{e:?}");
        assert!(e.to_string().contains("left.txt"), "{e}");
        let (_dir, path) = file("notes.md", "hello\n");
        let e = FileSummary::read(&path, None).unwrap_err();
        assert!(
            matches!(e, SummaryError::Sniff(SniffError::Unknown)),
            "{e:?}"
        );
    }
}

#[cfg(all(test, feature = "serde"))]
mod json_tests {
    use super::*;

    fn json(name: &str, text: &str) -> String {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        let s = FileSummary::read(&path, None).unwrap();
        let v = serde_json::to_string(&s).unwrap();
        // The tag is the format's name, first.
        assert!(
            v.starts_with(&format!(r#"{{"format":"{}","#, s.format().name())),
            "{v}"
        );
        v
    }

    #[test]
    fn a_sync_csv_serialises_with_its_spans_in_order() {
        assert_eq!(
            json(
                "sync.csv",
                "obj,start,stop\nmocap,449,752\nleft_insole,677,1183\nright_insole,676,1182\n"
            ),
            concat!(
                r#"{"format":"underpressure-sync-csv","mocap":{"start":449,"stop":752},"#,
                r#""left_insole":{"start":677,"stop":1183},"right_insole":{"start":676,"stop":1182},"#,
                r#""frames":126,"frame_rate_hz":100.0}"#
            )
        );
    }

    #[test]
    fn subjects_serialise_f32_values_as_written_and_unknowns_as_null() {
        assert_eq!(
            json(
                "subjects.csv",
                "Id,Gender,Age,Height,Shoe Length,Arm Length,Weight,Insoles Size\n\
                 S1,F,31,178.3,26.7,,61.9,5\nS2,,40,170,25,160.5,70.25,6\n"
            ),
            concat!(
                r#"{"format":"underpressure-subjects-csv","subjects":["#,
                r#"{"id":"S1","sex":"F","age_years":31,"height_cm":178.3,"shoe_length_cm":26.7,"arm_span_cm":null,"weight_kg":61.9,"insole_size":5},"#,
                r#"{"id":"S2","sex":null,"age_years":40,"height_cm":170.0,"shoe_length_cm":25.0,"arm_span_cm":160.5,"weight_kg":70.25,"insole_size":6}]}"#
            )
        );
    }

    #[test]
    fn an_opengo_export_serialises_per_side_objects_and_null_for_the_unknown() {
        assert_eq!(
            json("left.txt", &super::tests::left_only()),
            concat!(
                r#"{"format":"opengo-txt","version":"current","frame_rate_hz":100.0,"frames":3,"#,
                r#""duration_s":0.03,"start_time":null,"insole_size":6,"sides":["left"],"#,
                r#""serial_numbers":{"left":null,"right":null},"missing_rows":{"left":0,"right":3},"#,
                r#""missing_values":{"left":1,"right":0},"extra_columns":[]}"#
            )
        );
    }
}
