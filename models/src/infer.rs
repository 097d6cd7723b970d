//! Inference output: per-frame vGRFs, per-foot forces and contacts as Parquet,
//! with the dataset's column names and units, and metadata naming the model,
//! the checkpoint and the input.

use std::path::Path;
use std::sync::Arc;

use arrow_array::{ArrayRef, BooleanArray, Float32Array, Float64Array, Int32Array};
use arrow_schema::{DataType, Field};
use parquet::file::metadata::KeyValue;
use underfoot_dataset::table::{float_list, write, zstd};
use underfoot_drivers::CELL_COUNT;

use crate::data::VGRF_CHANNELS;
use crate::error::ModelError;
use crate::model::Estimate;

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
