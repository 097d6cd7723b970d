//! Inference: a trained model over an MVNX file at any frame rate (resampled
//! to 100 Hz), a take Parquet file of a dataset, or a dataset folder (every
//! take); its output per input, per-frame vGRFs, per-foot forces and contacts
//! as Parquet with the dataset's column names and units, and metadata naming
//! the model, the checkpoint and the input.

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{ArrayRef, BooleanArray, Float32Array, Float64Array, Int32Array};
use arrow_schema::{DataType, Field};
use burn::tensor::Device;
use parquet::file::metadata::KeyValue;
use underfoot_dataset::Dataset;
use underfoot_dataset::columns::read_take_columns;
use underfoot_dataset::table::{float_list, write, zstd};
use underfoot_drivers::CELL_COUNT;
use underfoot_sync::{MotionTrack, resample_motion};

use crate::ContactParams;
use crate::data::VGRF_CHANNELS;
use crate::error::{ModelError, io_error};
use crate::model::{CheckpointMeta, Estimate, Trained};

/// What the metadata says of an inference.
#[derive(Clone, Debug, serde::Serialize)]
pub struct InferenceMeta {
    pub model: String,
    pub checkpoint: String,
    pub input: String,
    /// What the network read: `raw` global positions or `centred` chunks.
    pub input_convention: &'static str,
    pub frame_rate_hz: f64,
    pub underfoot_version: &'static str,
    pub units: Vec<(&'static str, &'static str)>,
}

pub const INFERENCE_UNITS: [(&str, &str); 9] = [
    ("time_s", "s"),
    ("vgrf_left", "body-weight fraction per cell (cells 1-16)"),
    ("vgrf_right", "body-weight fraction per cell (cells 1-16)"),
    ("force_left", "body weights"),
    ("force_right", "body weights"),
    ("contact_left_heel", "bool"),
    ("contact_left_toe", "bool"),
    ("contact_right_heel", "bool"),
    ("contact_right_toe", "bool"),
];

/// What an inference read and wrote for one input file.
#[derive(Clone, Debug, PartialEq)]
pub struct Inferred {
    /// An MVNX file or a take Parquet file.
    pub input: PathBuf,
    /// The estimate's Parquet file.
    pub out: PathBuf,
    /// Frames at 100 Hz.
    pub frames: usize,
    /// Contact labels in contact, of the frames x 4 (heels and toes).
    pub contact_labels: usize,
}

/// `underfoot infer`'s line for the input.
impl fmt::Display for Inferred {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: {} frames at 100 Hz, {:.1} % of labels in contact -> {}",
            self.input.display(),
            self.frames,
            100.0 * self.contact_labels as f64 / (4 * self.frames.max(1)) as f64,
            self.out.display()
        )
    }
}

/// The (input, output) pairs of an inference: a dataset folder's takes, each
/// to `out/<subject>_<take>.parquet` (`out` is created), or `input` to `out`.
pub(crate) fn inference_files(
    input: &Path,
    out: &Path,
) -> Result<Vec<(PathBuf, PathBuf)>, ModelError> {
    if !input.is_dir() {
        return Ok(vec![(input.to_path_buf(), out.to_path_buf())]);
    }
    let dataset = Dataset::open(input)?;
    let jobs = dataset
        .takes()
        .iter()
        .map(|t| {
            (
                dataset.take_path(t),
                out.join(format!("{}_{}.parquet", t.subject, t.take)),
            )
        })
        .collect();
    std::fs::create_dir_all(out).map_err(io_error(out))?;
    Ok(jobs)
}

/// Times (s) and segment positions (frames x 69, metres) at 100 Hz of an
/// MVNX file at any rate (its own times) or a take Parquet file (from 0 s).
pub(crate) fn read_positions(path: &Path) -> Result<(Vec<f64>, Vec<f32>), ModelError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "mvnx" => {
            let motion = resample_motion(&MotionTrack::open(path)?)?;
            Ok((motion.time_s, motion.positions_m))
        }
        "parquet" => {
            let c = read_take_columns(path)?;
            Ok((
                (0..c.frames).map(|k| k as f64 / 100.0).collect(),
                c.position,
            ))
        }
        _ => Err(ModelError::File {
            path: path.display().to_string(),
            what: "expected an .mvnx or .parquet file, or a dataset folder".into(),
        }),
    }
}

/// Runs `model` (loaded from `checkpoint`, described by `meta`) over `input`
/// (an MVNX file, a take Parquet file or a dataset folder) and writes each
/// estimate, with Γ's default parameters: a dataset folder's takes each to
/// `out/<subject>_<take>.parquet` (`out` is created), a file to `out`; `each`
/// hears of every input as soon as its output is written.
pub fn infer_files(
    checkpoint: &Path,
    meta: &CheckpointMeta,
    model: &Trained,
    input: &Path,
    out: &Path,
    device: &Device,
    each: &mut dyn FnMut(&Inferred),
) -> Result<Vec<Inferred>, ModelError> {
    let mut done = Vec::new();
    for (input, out) in inference_files(input, out)? {
        let (time, positions) = read_positions(&input)?;
        let frames = time.len();
        let est = model.estimate(&positions, frames, &ContactParams::default(), device)?;
        let m = InferenceMeta {
            model: meta.kind.name().to_string(),
            checkpoint: checkpoint.display().to_string(),
            input: input.display().to_string(),
            input_convention: meta.input.name(),
            frame_rate_hz: 100.0,
            underfoot_version: env!("CARGO_PKG_VERSION"),
            units: INFERENCE_UNITS.to_vec(),
        };
        write_estimate(&out, &time, &est, &m)?;
        let inferred = Inferred {
            contact_labels: est.contact.iter().flatten().filter(|b| **b).count(),
            input,
            out,
            frames,
        };
        each(&inferred);
        done.push(inferred);
    }
    Ok(done)
}

/// Writes an estimate of `time_s.len()` frames to `path` (atomically). vGRF and
/// force columns are present when the model estimates vGRFs (Ψ).
pub fn write_estimate(
    path: &Path,
    time_s: &[f64],
    estimate: &Estimate,
    meta: &InferenceMeta,
) -> Result<(), ModelError> {
    let json = serde_json::to_string(meta).map_err(|e| ModelError::File {
        path: path.display().to_string(),
        what: e.to_string(),
    })?;
    write_motion_estimate(path, time_s, None, estimate, json)
}

/// `write_estimate` with the motion's own columns in front when given:
/// `position` (frames x 69, metres) and `orientation` (frames x 92, w, x, y,
/// z), the dataset's names; `meta_json` goes under the `underfoot` key.
pub fn write_motion_estimate(
    path: &Path,
    time_s: &[f64],
    motion: Option<(&[f32], &[f32])>,
    estimate: &Estimate,
    meta_json: String,
) -> Result<(), ModelError> {
    let n = time_s.len();
    let mut fields = vec![
        Field::new("frame", DataType::Int32, false),
        Field::new("time_s", DataType::Float64, false),
    ];
    let mut columns: Vec<ArrayRef> = vec![
        Arc::new(Int32Array::from((0..n as i32).collect::<Vec<_>>())),
        Arc::new(Float64Array::from(time_s.to_vec())),
    ];
    if let Some((positions, orientations)) = motion {
        for (name, width, v) in [
            ("position", 69, positions),
            ("orientation", 92, orientations),
        ] {
            let (f, a) = float_list(name, width, v[..n * width].to_vec());
            fields.push(f);
            columns.push(a);
        }
    }
    if let Some(v) = &estimate.vgrf {
        for (s, side) in ["left", "right"].iter().enumerate() {
            let cells: Vec<f32> = (0..n)
                .flat_map(|k| {
                    let o = k * VGRF_CHANNELS + s * CELL_COUNT;
                    v[o..o + CELL_COUNT].iter().copied()
                })
                .collect();
            let force: Vec<f32> = cells
                .chunks_exact(CELL_COUNT)
                .map(|c| c.iter().sum())
                .collect();
            let (f, a) = float_list(&format!("vgrf_{side}"), CELL_COUNT, cells);
            fields.push(f);
            columns.push(a);
            fields.push(Field::new(
                format!("force_{side}"),
                DataType::Float32,
                false,
            ));
            columns.push(Arc::new(Float32Array::from(force)));
        }
    }
    for (l, name) in [
        "contact_left_heel",
        "contact_left_toe",
        "contact_right_heel",
        "contact_right_toe",
    ]
    .iter()
    .enumerate()
    {
        fields.push(Field::new(*name, DataType::Boolean, false));
        columns.push(Arc::new(BooleanArray::from(
            estimate.contact.iter().map(|c| c[l]).collect::<Vec<_>>(),
        )));
    }
    let props = zstd()
        .set_key_value_metadata(Some(vec![KeyValue::new(
            "underfoot".to_string(),
            meta_json,
        )]))
        .build();
    Ok(write(path, fields, columns, props)?)
}

/// A motion read from any Parquet file with the dataset's `position` (69)
/// and `orientation` (92) columns: a dataset take or a cleanup's output.
#[derive(Clone, Debug)]
pub struct MotionColumns {
    pub frames: usize,
    pub positions: Vec<f32>,
    pub orientations: Vec<f32>,
    /// The four `contact_*` columns when the file has them all.
    pub contacts: Option<Vec<[bool; 4]>>,
}

const CONTACT_COLUMNS: [&str; 4] = [
    "contact_left_heel",
    "contact_left_toe",
    "contact_right_heel",
    "contact_right_toe",
];

pub fn read_motion(path: &Path) -> Result<MotionColumns, ModelError> {
    use arrow_array::{Array, FixedSizeListArray};
    let batches = underfoot_dataset::table::read(path)?;
    let bad = |what: String| ModelError::File {
        path: path.display().to_string(),
        what,
    };
    let mut positions = Vec::new();
    let mut orientations = Vec::new();
    let mut contacts: Option<Vec<[bool; 4]>> = Some(Vec::new());
    for b in &batches {
        for (name, width, out) in [
            ("position", 69, &mut positions),
            ("orientation", 92, &mut orientations),
        ] {
            let list = b
                .column_by_name(name)
                .and_then(|c| c.as_any().downcast_ref::<FixedSizeListArray>())
                .filter(|l| l.value_length() == width)
                .ok_or_else(|| {
                    bad(format!(
                        "expected a column {name:?} of {width} float32 per frame"
                    ))
                })?;
            let values = list
                .values()
                .as_any()
                .downcast_ref::<Float32Array>()
                .ok_or_else(|| bad(format!("{name} is not float32")))?;
            out.extend_from_slice(values.values());
        }
        let cols: Option<Vec<&BooleanArray>> = CONTACT_COLUMNS
            .iter()
            .map(|n| {
                b.column_by_name(n)
                    .and_then(|c| c.as_any().downcast_ref::<BooleanArray>())
            })
            .collect();
        match (cols, contacts.as_mut()) {
            (Some(c), Some(out)) => {
                out.extend((0..b.num_rows()).map(|i| std::array::from_fn(|l| c[l].value(i))))
            }
            _ => contacts = None,
        }
    }
    let frames = positions.len() / 69;
    Ok(MotionColumns {
        frames,
        positions,
        orientations,
        contacts,
    })
}

#[cfg(test)]
mod tests {
    use underfoot_sim::session::session_subjects;
    use underfoot_sim::{Activity, Take, TakeConfig};

    use super::*;
    use crate::backend::Backend;
    use crate::model::ModelKind;
    use crate::network::InputConvention;
    use crate::thresholds::Thresholds;

    fn thresholds(t: Thresholds) -> (CheckpointMeta, Trained) {
        let meta = CheckpointMeta {
            thresholds: Some(t),
            ..CheckpointMeta::untrained(ModelKind::Thresholds, "test".into(), InputConvention::Raw)
        };
        (meta, Trained::Thresholds(t))
    }

    #[test]
    fn an_mvnx_file_is_inferred_at_100_hz_and_its_contacts_counted() {
        let dir = tempfile::tempdir().unwrap();
        let take = Take::new(
            &session_subjects(1, 2)[0],
            "walk",
            &TakeConfig::new(Activity::Walk, 4.0),
            5,
        );
        let (mvnx, _) = take.file_bytes().unwrap();
        let input = dir.path().join("walk.mvnx");
        std::fs::write(&input, mvnx).unwrap();
        let device = Backend::Flex.device();
        // Every label below 100 m and moving less than 100 m a frame: all in
        // contact; below -100 m: none.
        for (t, all) in [
            (
                Thresholds {
                    height_m: 100.0,
                    displacement_m: 100.0,
                },
                true,
            ),
            (
                Thresholds {
                    height_m: -100.0,
                    displacement_m: 100.0,
                },
                false,
            ),
        ] {
            let (meta, model) = thresholds(t);
            let out = dir.path().join("walk.parquet");
            let mut heard = Vec::new();
            let done = infer_files(
                Path::new("ck"),
                &meta,
                &model,
                &input,
                &out,
                &device,
                &mut |i| heard.push(i.clone()),
            )
            .unwrap();
            assert_eq!(done, heard);
            assert_eq!(done.len(), 1);
            let d = &done[0];
            assert_eq!(
                (d.input.as_path(), d.out.as_path()),
                (input.as_path(), out.as_path())
            );
            // The take's files span its jumps and the 4 s walk: over 600
            // frames at 100 Hz, every one written.
            assert!(d.frames > 600, "{}", d.frames);
            let rows: usize = underfoot_dataset::table::read(&out)
                .unwrap()
                .iter()
                .map(|b| b.num_rows())
                .sum();
            assert_eq!(rows, d.frames);
            assert_eq!(d.contact_labels, if all { 4 * d.frames } else { 0 });
        }
    }

    #[test]
    fn the_line_says_the_share_of_labels_in_contact() {
        let i = Inferred {
            input: "a/walk.mvnx".into(),
            out: "walk.parquet".into(),
            frames: 200,
            contact_labels: 300,
        };
        assert_eq!(
            i.to_string(),
            "a/walk.mvnx: 200 frames at 100 Hz, 37.5 % of labels in contact -> walk.parquet"
        );
        let none = Inferred {
            frames: 0,
            contact_labels: 0,
            ..i
        };
        assert!(
            none.to_string()
                .contains(": 0 frames at 100 Hz, 0.0 % of labels")
        );
    }

    #[test]
    fn another_kind_of_file_is_refused_by_name() {
        let e = read_positions(Path::new("in.f32")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "in.f32: expected an .mvnx or .parquet file, or a dataset folder"
        );
    }
}
