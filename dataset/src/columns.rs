//! A take file read back as plain columns, for exports, training and evaluation.

use std::path::Path;

use arrow_array::{Array, BooleanArray, FixedSizeListArray, Float32Array, RecordBatch};

use crate::error::DatasetError;
use crate::table::{parquet_error, read_columns};
use crate::take::COLUMNS;

/// One take's columns, concatenated over its row groups.
#[derive(Clone, Debug)]
pub struct TakeColumns {
    /// Frame-major, 23 segments x (x, y, z), metres, Z up.
    pub position: Vec<f32>,
    /// Frame-major, 23 segments x (w, x, y, z).
    pub orientation: Vec<f32>,
    /// Left, right; frame-major, 16 cells, body-weight fractions.
    pub vgrf: [Vec<f32>; 2],
    /// Left, right per-foot total vGRF, body weights.
    pub force: [Vec<f32>; 2],
    /// Left, right; frame-major (x, y), mm in the insole frame, NaN when unloaded.
    pub cop_mm: [Vec<f32>; 2],
    /// Left heel, left toe, right heel, right toe.
    pub contact: [Vec<bool>; 4],
    /// Left, right: the insole's values at the frame were interpolated (a gap
    /// or an edge of the recording), not measured.
    pub filled: [Vec<bool>; 2],
    pub frames: usize,
}

fn floats(b: &RecordBatch, name: &str, path: &Path) -> Result<Vec<f32>, DatasetError> {
    let c = b
        .column_by_name(name)
        .ok_or_else(|| parquet_error(path, format!("no column {name}")))?;
    let values: &Float32Array = if let Some(l) = c.as_any().downcast_ref::<FixedSizeListArray>() {
        l.values()
            .as_any()
            .downcast_ref::<Float32Array>()
            .ok_or_else(|| parquet_error(path, format!("{name} is not float32")))?
    } else {
        c.as_any()
            .downcast_ref::<Float32Array>()
            .ok_or_else(|| parquet_error(path, format!("{name} is not float32")))?
    };
    Ok(values.values().to_vec())
}

fn bools(b: &RecordBatch, name: &str, path: &Path) -> Result<Vec<bool>, DatasetError> {
    let c = b
        .column_by_name(name)
        .and_then(|c| c.as_any().downcast_ref::<BooleanArray>())
        .ok_or_else(|| parquet_error(path, format!("no boolean column {name}")))?;
    Ok((0..c.len()).map(|i| c.value(i)).collect())
}

/// The columns a [`TakeColumns`] is read from: the rest of a take file
/// (pressures, insole IMUs, times) is never decoded.
const READ: [&str; 14] = [
    "position",
    "orientation",
    "vgrf_left",
    "vgrf_right",
    "force_left",
    "force_right",
    "cop_left",
    "cop_right",
    "filled_left",
    "filled_right",
    "contact_left_heel",
    "contact_left_toe",
    "contact_right_heel",
    "contact_right_toe",
];

/// Every column of a Parquet file with its Arrow field's `unit` metadata
/// (`None` where it has none), in the file's order: the take files carry
/// [`crate::take::UNITS`] there, the tables the units of
/// [`crate::build::TABLE_UNITS`].
pub fn column_units(path: &Path) -> Result<Vec<(String, Option<String>)>, DatasetError> {
    let file = std::fs::File::open(path).map_err(|e| DatasetError::Io {
        path: path.display().to_string(),
        source: e,
    })?;
    let builder = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(file)
        .map_err(|e| crate::table::table_error(path, e))?;
    Ok(builder
        .schema()
        .fields()
        .iter()
        .map(|f| (f.name().clone(), f.metadata().get("unit").cloned()))
        .collect())
}

/// Reads a take file's columns back (what training, export and evaluation
/// use), checking every column's width against the take files' schema
/// ([`COLUMNS`]).
pub fn read_take_columns(path: &Path) -> Result<TakeColumns, DatasetError> {
    let mut t = TakeColumns {
        position: Vec::new(),
        orientation: Vec::new(),
        vgrf: Default::default(),
        force: Default::default(),
        cop_mm: Default::default(),
        contact: Default::default(),
        filled: Default::default(),
        frames: 0,
    };
    for b in read_columns(path, &READ, &COLUMNS)? {
        t.frames += b.num_rows();
        t.position.extend(floats(&b, "position", path)?);
        t.orientation.extend(floats(&b, "orientation", path)?);
        for (s, side) in ["left", "right"].iter().enumerate() {
            t.vgrf[s].extend(floats(&b, &format!("vgrf_{side}"), path)?);
            t.force[s].extend(floats(&b, &format!("force_{side}"), path)?);
            t.cop_mm[s].extend(floats(&b, &format!("cop_{side}"), path)?);
            t.filled[s].extend(bools(&b, &format!("filled_{side}"), path)?);
            for (l, loc) in ["heel", "toe"].iter().enumerate() {
                t.contact[2 * s + l].extend(bools(&b, &format!("contact_{side}_{loc}"), path)?);
            }
        }
    }
    Ok(t)
}
