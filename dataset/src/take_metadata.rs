//! A take file's metadata read back, typed: the JSON that [`crate::take::write_take`]
//! stores under the key [`METADATA_KEY`] of the Parquet footer's key-value
//! metadata. The one reader for the build (is a take unchanged?), the
//! validation and the program's reports, so that none of them indexes the JSON
//! by strings of its own.

use std::fs::File;
use std::path::Path;

use parquet::file::metadata::KeyValue;
use parquet::file::reader::{FileReader, SerializedFileReader};
use serde::Deserialize;
use serde::de::DeserializeOwned;
use serde_json::{Map, Value};
use thiserror::Error;
use underfoot_drivers::Subject;

use crate::contact::ContactParams;
use crate::error::DatasetError;
use crate::table::table_error;
use crate::take::SourceFile;

/// The key of the take files' metadata entry.
pub const METADATA_KEY: &str = "underfoot";

/// Every key the metadata holds, in the order [`crate::take::TakeMetadata`]
/// writes them.
pub const KEYS: [&str; 14] = [
    "schema_version",
    "underfoot_version",
    "subject",
    "take",
    "activity",
    "frame_rate_hz",
    "units",
    "segments",
    "skeleton_offsets_m",
    "sync",
    "contact_params",
    "gap_fill",
    "cell_areas",
    "sources",
];

/// The metadata of a take file, as written by [`crate::take::TakeMetadata`].
#[derive(Clone, Debug, PartialEq)]
pub struct StoredMetadata {
    /// [`crate::take::SCHEMA_VERSION`] of the build that wrote the file.
    pub schema_version: u32,
    pub underfoot_version: String,
    pub subject: Subject,
    pub take: String,
    pub activity: Option<String>,
    /// The aligned timeline's rate, Hz.
    pub frame_rate_hz: f64,
    /// (column, unit) for every column.
    pub units: Vec<(String, String)>,
    /// Segment labels in the body model's order.
    pub segments: Vec<String>,
    /// The skeleton's rest offsets, m (empty where the MVNX had no calibration pose).
    pub skeleton_offsets_m: Vec<[f32; 3]>,
    pub sync: StoredSync,
    pub contact_params: ContactParams,
    /// How insole gaps longer than the sync fills were filled.
    pub gap_fill: String,
    /// "published" or "derived" cell areas.
    pub cell_areas: String,
    pub sources: Vec<SourceFile>,
}

/// What the metadata records of the take's sync (the sync's report; the
/// fields a reader of a built take uses).
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct StoredSync {
    /// "detected" or "sync.csv".
    pub method: String,
    /// 0..1, the sync's quality.
    pub quality: f64,
    pub good: bool,
    pub left_insole: StoredClock,
    pub right_insole: StoredClock,
    /// What the aligned take covers, s on the suit's clock.
    pub activity: StoredSpan,
    /// Aligned frames at 100 Hz.
    pub frames: usize,
}

/// An insole's clock as the sync estimated it: `t_suit = t_insole * (1 +
/// drift_ppm * 1e-6) + offset_s`, `t_insole` the export's `time` column.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
pub struct StoredClock {
    pub offset_s: f64,
    pub drift_ppm: f64,
    /// About two standard errors of the clock, ms (none for a `sync.csv`).
    pub expected_error_ms: Option<f64>,
}

/// A span of suit time, s.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
pub struct StoredSpan {
    pub start_s: f64,
    pub stop_s: f64,
}

/// A take file's footer: its metadata and its row count.
#[derive(Clone, Debug, PartialEq)]
pub struct TakeFooter {
    pub metadata: StoredMetadata,
    /// Frames (rows) in the file.
    pub rows: usize,
}

/// Why a take file's metadata could not be read.
#[derive(Debug, Error)]
pub enum MetadataProblem {
    #[error("no `{METADATA_KEY}` entry in the Parquet key-value metadata (not a take file)")]
    NoEntry,
    #[error("the `{METADATA_KEY}` metadata is not JSON: {0}")]
    NotJson(#[source] serde_json::Error),
    #[error("the `{METADATA_KEY}` metadata is not a JSON object")]
    NotAnObject,
    #[error("the `{METADATA_KEY}` metadata has no {}", .keys.join(", "))]
    Missing { keys: Vec<&'static str> },
    #[error("the `{METADATA_KEY}` metadata's `{key}` is malformed: {source}")]
    Malformed {
        key: &'static str,
        #[source]
        source: serde_json::Error,
    },
}

/// Reads the footer of the take file at `path`.
pub fn read_footer(path: &Path) -> Result<TakeFooter, DatasetError> {
    let file = File::open(path).map_err(|source| DatasetError::Io {
        path: path.display().to_string(),
        source,
    })?;
    let reader = SerializedFileReader::new(file).map_err(|e| table_error(path, e))?;
    let meta = reader.metadata().file_metadata();
    let metadata = from_key_value(&path.display().to_string(), meta.key_value_metadata())?;
    Ok(TakeFooter {
        metadata,
        rows: usize::try_from(meta.num_rows()).unwrap_or(0),
    })
}

/// Reads the metadata of the take file at `path`.
pub fn read(path: &Path) -> Result<StoredMetadata, DatasetError> {
    read_footer(path).map(|f| f.metadata)
}

/// The metadata of a footer's key-value list; `name` is the file, for errors.
pub fn from_key_value(
    name: &str,
    kv: Option<&Vec<KeyValue>>,
) -> Result<StoredMetadata, DatasetError> {
    let json = kv
        .and_then(|kv| kv.iter().find(|k| k.key == METADATA_KEY))
        .and_then(|k| k.value.as_deref())
        .ok_or_else(|| problem(name, MetadataProblem::NoEntry))?;
    parse(name, json)
}

/// The metadata from its JSON text; `name` is the file, for errors.
pub fn parse(name: &str, json: &str) -> Result<StoredMetadata, DatasetError> {
    let at = |p| problem(name, p);
    let value: Value = serde_json::from_str(json).map_err(|e| at(MetadataProblem::NotJson(e)))?;
    let Value::Object(mut map) = value else {
        return Err(at(MetadataProblem::NotAnObject));
    };
    let keys: Vec<&'static str> = KEYS.into_iter().filter(|k| !map.contains_key(*k)).collect();
    if !keys.is_empty() {
        return Err(at(MetadataProblem::Missing { keys }));
    }
    let m = &mut map;
    Ok(StoredMetadata {
        schema_version: field(m, "schema_version").map_err(at)?,
        underfoot_version: field(m, "underfoot_version").map_err(at)?,
        subject: field(m, "subject").map_err(at)?,
        take: field(m, "take").map_err(at)?,
        activity: field(m, "activity").map_err(at)?,
        frame_rate_hz: field(m, "frame_rate_hz").map_err(at)?,
        units: field(m, "units").map_err(at)?,
        segments: field(m, "segments").map_err(at)?,
        skeleton_offsets_m: field(m, "skeleton_offsets_m").map_err(at)?,
        sync: field(m, "sync").map_err(at)?,
        contact_params: field(m, "contact_params").map_err(at)?,
        gap_fill: field(m, "gap_fill").map_err(at)?,
        cell_areas: field(m, "cell_areas").map_err(at)?,
        sources: field(m, "sources").map_err(at)?,
    })
}

fn problem(name: &str, problem: MetadataProblem) -> DatasetError {
    DatasetError::Metadata {
        path: name.to_string(),
        problem,
    }
}

/// One key's value, typed; its presence was checked with the others'.
fn field<T: DeserializeOwned>(
    map: &mut Map<String, Value>,
    key: &'static str,
) -> Result<T, MetadataProblem> {
    let value = map
        .remove(key)
        .ok_or(MetadataProblem::Missing { keys: vec![key] })?;
    serde_json::from_value(value).map_err(|source| MetadataProblem::Malformed { key, source })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::{built, raw_walks};
    use crate::take::SCHEMA_VERSION;

    /// One simulated walk built into a dataset: (the dataset, its take file).
    fn built_take() -> (tempfile::TempDir, std::path::PathBuf) {
        let (out, reports) = built(raw_walks(1).path());
        let path = out.path().join(&reports[0].path);
        (out, path)
    }

    /// The raw JSON text of a take file's entry.
    fn raw_json(path: &Path) -> String {
        let reader = SerializedFileReader::new(File::open(path).unwrap()).unwrap();
        let kv = reader.metadata().file_metadata().key_value_metadata();
        let entry = kv.unwrap().iter().find(|k| k.key == METADATA_KEY).unwrap();
        entry.value.clone().unwrap()
    }

    #[test]
    fn a_built_take_reads_back_typed_with_every_key() {
        let (_out, path) = built_take();
        let TakeFooter { metadata: m, rows } = read_footer(&path).unwrap();
        assert_eq!(m.schema_version, SCHEMA_VERSION);
        assert_eq!(m.underfoot_version, env!("CARGO_PKG_VERSION"));
        assert_eq!(m.subject.id, "S1");
        assert_eq!(m.take, "walk_1");
        assert_eq!(m.activity.as_deref(), Some("walk"));
        assert_eq!(m.frame_rate_hz, 100.0);
        assert_eq!(m.units.len(), 22);
        assert_eq!(
            m.units[1],
            ("time_s".to_string(), "s, suit clock".to_string())
        );
        assert_eq!(m.segments.len(), 23);
        assert_eq!(m.skeleton_offsets_m.len(), 23);
        assert_eq!(m.contact_params, ContactParams::default());
        assert_eq!(m.gap_fill, "linear, edges replicated");
        assert_eq!(m.sources.len(), 2);
        assert!(
            m.sources[0].path.ends_with("walk_1.mvnx"),
            "{:?}",
            m.sources
        );
        assert_eq!(m.sources[0].sha256.len(), 64);
        assert_eq!(m.sync.method, "detected");
        assert!(
            m.sync.quality > 0.2 && m.sync.quality <= 1.0,
            "{:?}",
            m.sync
        );
        // The simulator's insole clocks are seconds off the suit's and some
        // ppm off in rate; the sync finds them (its tests bound how well).
        assert!(m.sync.left_insole.offset_s.abs() < 10.0, "{:?}", m.sync);
        assert!(m.sync.right_insole.drift_ppm.abs() < 200.0, "{:?}", m.sync);
        assert!(m.sync.activity.stop_s > m.sync.activity.start_s + 5.0);
        assert_eq!(m.sync.frames, rows);
        // The written JSON holds exactly the keys the reader knows.
        let json: Value = serde_json::from_str(&raw_json(&path)).unwrap();
        let written: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(|k| k.as_str())
            .collect();
        assert_eq!(written, KEYS);
    }

    #[test]
    fn a_missing_key_is_named_with_the_file() {
        let (_out, path) = built_take();
        let mut json: Value = serde_json::from_str(&raw_json(&path)).unwrap();
        let map = json.as_object_mut().unwrap();
        map.remove("sync");
        map.remove("sources");
        let e = parse("S1/walk_1.parquet", &json.to_string()).unwrap_err();
        assert!(
            matches!(&e, DatasetError::Metadata { problem: MetadataProblem::Missing { keys }, .. }
                if keys == &["sync", "sources"]),
            "{e:?}"
        );
        assert_eq!(
            e.to_string(),
            "S1/walk_1.parquet: the `underfoot` metadata has no sync, sources"
        );
    }

    #[test]
    fn a_malformed_value_is_named_with_its_key() {
        let (_out, path) = built_take();
        let mut json: Value = serde_json::from_str(&raw_json(&path)).unwrap();
        json["frame_rate_hz"] = Value::from("fast");
        let e = parse("t.parquet", &json.to_string()).unwrap_err();
        assert!(
            matches!(
                &e,
                DatasetError::Metadata {
                    problem: MetadataProblem::Malformed {
                        key: "frame_rate_hz",
                        ..
                    },
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(
            e.to_string()
                .starts_with("t.parquet: the `underfoot` metadata's `frame_rate_hz` is malformed: invalid type: string \"fast\""),
            "{e}"
        );
        // Deeper: the sync's clock without its drift.
        let mut json: Value = serde_json::from_str(&raw_json(&path)).unwrap();
        json["sync"]["left_insole"]
            .as_object_mut()
            .unwrap()
            .remove("drift_ppm");
        let e = parse("t.parquet", &json.to_string())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`sync` is malformed") && e.contains("missing field `drift_ppm`"),
            "{e}"
        );
    }

    #[test]
    fn text_that_is_not_a_json_object_or_no_entry_at_all_is_an_error() {
        let e = parse("t.parquet", "{\"schema_version\": 4,").unwrap_err();
        assert!(
            matches!(
                &e,
                DatasetError::Metadata {
                    problem: MetadataProblem::NotJson(_),
                    ..
                }
            ),
            "{e:?}"
        );
        // serde_json's message names the line and column.
        assert!(e.to_string().contains("line 1 column 21"), "{e}");
        let e = parse("t.parquet", "[4]").unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.parquet: the `underfoot` metadata is not a JSON object"
        );
        let other = vec![KeyValue::new("pandas".to_string(), "{}".to_string())];
        let e = from_key_value("t.parquet", Some(&other)).unwrap_err();
        assert!(
            matches!(
                &e,
                DatasetError::Metadata {
                    problem: MetadataProblem::NoEntry,
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(from_key_value("t.parquet", None).is_err());
        // A file that is not there: an I/O error that names it.
        let e = read(Path::new("/nonexistent/t.parquet")).unwrap_err();
        assert!(e.to_string().starts_with("/nonexistent/t.parquet: "), "{e}");
    }
}
