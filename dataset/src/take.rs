//! One take of the dataset: derived quantities from an aligned take, and the
//! Parquet file with its metadata.

use std::collections::HashMap;
use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{ArrayRef, BooleanArray, Float32Array, Float64Array, Int32Array};
use arrow_schema::{DataType, Field};
use parquet::file::metadata::KeyValue;
use serde::Serialize;
use sha2::{Digest, Sha256};
use underfoot_drivers::insole::{areas_are_published, outline_m};
use underfoot_drivers::opengo::gaps::{GapFill, fill_values};
use underfoot_drivers::{CELL_COUNT, SEGMENT_COUNT, Segment, Subject};
use underfoot_sync::{AlignedTake, SyncReport};

use crate::contact::{ContactParams, contacts};
use crate::error::DatasetError;
use crate::table::{float_list, table_error, write, zstd};
use crate::vgrf::{centre_of_pressure_mm, vgrf};

/// Version of the take files' schema; bumped on any change of columns or metadata,
/// or of how their values are derived, so that a rebuild replaces older takes
/// (2: the published Γ, positions by forward kinematics, the published `sync.csv`
/// mapping; 3: detected alignments matched on the vertical force, angular rates
/// NaN where the export has none; 4: every column's unit as its Arrow field's
/// `unit` metadata).
pub const SCHEMA_VERSION: u32 = 4;

/// Rows per Parquet row group: a minute at 100 Hz.
const ROW_GROUP: usize = 6000;

/// What the dataset derives from an aligned take, per frame and side (left, right).
#[derive(Clone, Debug)]
pub struct Derived {
    pub pressure: [Vec<[f32; CELL_COUNT]>; 2],
    pub vgrf: [Vec<[f32; CELL_COUNT]>; 2],
    /// Per-foot total vGRF, body weights.
    pub force: [Vec<f32>; 2],
    /// Centre of pressure in the insole frame, mm (X toward the toes, Y medial);
    /// NaN when the foot carries nothing.
    pub cop_mm: [Vec<[f32; 2]>; 2],
    pub acc: [Vec<[f32; 3]>; 2],
    pub gyro: [Vec<[f32; 3]>; 2],
    /// Filled by the sync (short gaps) or here (long gaps, edges replicated).
    pub filled: [Vec<bool>; 2],
    /// Heel, toe per side.
    pub contact: [[Vec<bool>; 2]; 2],
}

/// Fills the NaN runs of one aligned channel with the drivers' gap filling (one
/// implementation for raw exports and aligned takes); returns which entries were
/// filled. A channel with no value at all becomes zeros, all flagged.
fn fill(values: &mut [f32], time_s: &[f64], method: GapFill) -> Vec<bool> {
    let present: Vec<bool> = values.iter().map(|v| v.is_finite()).collect();
    if !present.iter().any(|p| *p) {
        values.iter_mut().for_each(|v| *v = 0.0);
        return vec![true; values.len()];
    }
    let (filled_values, filled) = fill_values(values, &present, time_s, method);
    values.copy_from_slice(&filled_values);
    filled
}

/// Derives every per-frame quantity of a take for a subject.
pub fn derive(
    take: &AlignedTake,
    subject: &Subject,
    params: &ContactParams,
    gap_fill: GapFill,
) -> Result<Derived, DatasetError> {
    let n = take.frames();
    let (length_m, width_m) =
        outline_m(subject.insole_size).ok_or_else(|| DatasetError::Subject {
            id: subject.id.clone(),
            what: format!("insole size {} has no outline", subject.insole_size),
        })?;
    let mut out_pressure: [Vec<[f32; CELL_COUNT]>; 2] = Default::default();
    let mut out_vgrf: [Vec<[f32; CELL_COUNT]>; 2] = Default::default();
    let mut force: [Vec<f32>; 2] = Default::default();
    let mut cop_mm: [Vec<[f32; 2]>; 2] = Default::default();
    let mut acc: [Vec<[f32; 3]>; 2] = Default::default();
    let mut gyro: [Vec<[f32; 3]>; 2] = Default::default();
    let mut filled: [Vec<bool>; 2] = Default::default();
    for (s, ins) in take.insoles.iter().enumerate() {
        let mut mask: Vec<bool> = ins.filled.clone();
        // Channel by channel: pressures, accelerations, angular rates.
        let mut columns: Vec<Vec<f32>> = Vec::with_capacity(CELL_COUNT + 6);
        for c in 0..CELL_COUNT {
            columns.push(ins.pressure_n_cm2.iter().map(|p| p[c]).collect());
        }
        for a in 0..3 {
            columns.push(ins.acceleration_g.iter().map(|v| v[a]).collect());
        }
        for a in 0..3 {
            columns.push(ins.angular_rate_dps.iter().map(|v| v[a]).collect());
        }
        for col in &mut columns {
            for (m, f) in mask.iter_mut().zip(fill(col, &take.time_s, gap_fill)) {
                *m |= f;
            }
        }
        let pressure: Vec<[f32; CELL_COUNT]> = (0..n)
            .map(|k| std::array::from_fn(|c| columns[c][k]))
            .collect();
        let v: Vec<[f32; CELL_COUNT]> = pressure
            .iter()
            .map(|p| vgrf(p, subject.insole_size, subject.weight_kg))
            .collect::<Result<_, _>>()
            .map_err(|e| DatasetError::Subject {
                id: subject.id.clone(),
                what: e.to_string(),
            })?;
        force[s] = v.iter().map(|f| f.iter().sum()).collect();
        cop_mm[s] = v
            .iter()
            .map(|f| centre_of_pressure_mm(f, length_m, width_m))
            .collect();
        acc[s] = (0..n)
            .map(|k| [columns[16][k], columns[17][k], columns[18][k]])
            .collect();
        gyro[s] = (0..n)
            .map(|k| [columns[19][k], columns[20][k], columns[21][k]])
            .collect();
        out_pressure[s] = pressure;
        out_vgrf[s] = v;
        filled[s] = mask;
    }
    // Γ sees both feet at once: the published rescaling uses their sum.
    let [left, right] = contacts([&out_vgrf[0], &out_vgrf[1]], params);
    let contact = [[left.heel, left.toe], [right.heel, right.toe]];
    Ok(Derived {
        pressure: out_pressure,
        vgrf: out_vgrf,
        force,
        cop_mm,
        acc,
        gyro,
        filled,
        contact,
    })
}

/// A source file of a take, identified by content.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct SourceFile {
    pub path: String,
    pub bytes: u64,
    pub sha256: String,
}

impl SourceFile {
    pub fn of(path: &Path) -> Result<SourceFile, DatasetError> {
        let io = |e| DatasetError::Io {
            path: path.display().to_string(),
            source: e,
        };
        let mut file = File::open(path).map_err(io)?;
        let mut hasher = Sha256::new();
        let bytes = std::io::copy(&mut file, &mut hasher).map_err(io)?;
        Ok(SourceFile {
            path: path.display().to_string(),
            bytes,
            sha256: format!("{:x}", hasher.finalize()),
        })
    }
}

/// The metadata every take file carries (key `underfoot`, JSON); read back by
/// [`crate::take_metadata`].
#[derive(Clone, Debug, Serialize)]
pub struct TakeMetadata<'a> {
    pub schema_version: u32,
    pub underfoot_version: &'static str,
    pub subject: &'a Subject,
    pub take: &'a str,
    pub activity: Option<&'a str>,
    pub frame_rate_hz: f64,
    pub units: Vec<(&'static str, &'static str)>,
    pub segments: Vec<&'static str>,
    pub skeleton_offsets_m: Vec<[f32; 3]>,
    pub sync: &'a SyncReport,
    pub contact_params: &'a ContactParams,
    /// How insole gaps longer than the sync fills were filled.
    pub gap_fill: &'static str,
    /// "published" for Moticon's size-4 and size-6 cell areas, "derived" for
    /// sizes scaled from them by the outline chart.
    pub cell_areas: &'static str,
    pub sources: &'a [SourceFile],
}

/// The metadata's name of a cell-area source for an insole size.
pub fn cell_areas_source(size: u8) -> &'static str {
    if areas_are_published(size) {
        "published"
    } else {
        "derived"
    }
}

/// The take files' columns and, for lists, their widths (0 for scalars).
pub const COLUMNS: [(&str, usize); 22] = [
    ("frame", 0),
    ("time_s", 0),
    ("position", 69),
    ("orientation", 92),
    ("pressure_left", 16),
    ("pressure_right", 16),
    ("vgrf_left", 16),
    ("vgrf_right", 16),
    ("force_left", 0),
    ("force_right", 0),
    ("cop_left", 2),
    ("cop_right", 2),
    ("acc_left", 3),
    ("acc_right", 3),
    ("gyro_left", 3),
    ("gyro_right", 3),
    ("filled_left", 0),
    ("filled_right", 0),
    ("contact_left_heel", 0),
    ("contact_left_toe", 0),
    ("contact_right_heel", 0),
    ("contact_right_toe", 0),
];

/// Units of every column of a take file.
pub const UNITS: [(&str, &str); 22] = [
    ("frame", "index at 100 Hz"),
    ("time_s", "s, suit clock"),
    ("position", "m, Z up, 23 segments x (x, y, z)"),
    ("orientation", "unit quaternion, 23 segments x (w, x, y, z)"),
    ("pressure_left", "N/cm2, cells 1-16"),
    ("pressure_right", "N/cm2, cells 1-16"),
    ("vgrf_left", "body-weight fraction, cells 1-16"),
    ("vgrf_right", "body-weight fraction, cells 1-16"),
    ("force_left", "body-weight fraction"),
    ("force_right", "body-weight fraction"),
    ("cop_left", "mm, insole frame (x toward the toes, y medial)"),
    (
        "cop_right",
        "mm, insole frame (x toward the toes, y medial)",
    ),
    ("acc_left", "g, insole frame, gravity included"),
    ("acc_right", "g, insole frame, gravity included"),
    ("gyro_left", "dps, insole frame"),
    ("gyro_right", "dps, insole frame"),
    ("filled_left", "true where interpolated"),
    ("filled_right", "true where interpolated"),
    ("contact_left_heel", "contact function, heel"),
    ("contact_left_toe", "contact function, toes"),
    ("contact_right_heel", "contact function, heel"),
    ("contact_right_toe", "contact function, toes"),
];

/// The Arrow field metadata of a take file's column: its unit from [`UNITS`]
/// under the key `unit`, where Python users look
/// (`pyarrow.parquet.read_table(f).schema.field(name).metadata`).
pub fn unit_metadata(column: &str) -> HashMap<String, String> {
    UNITS
        .iter()
        .filter(|(c, _)| *c == column)
        .map(|(_, unit)| ("unit".to_string(), unit.to_string()))
        .collect()
}

fn flat<const N: usize>(rows: &[[f32; N]]) -> Vec<f32> {
    rows.iter().flat_map(|r| r.iter().copied()).collect()
}

/// Writes a take file (zstd, row groups of a minute) under a temporary name and
/// renames it into place.
pub fn write_take(
    path: &Path,
    take: &AlignedTake,
    derived: &Derived,
    meta: &TakeMetadata<'_>,
) -> Result<(), DatasetError> {
    let n = take.frames();
    let mut fields = vec![
        Field::new("frame", DataType::Int32, false),
        Field::new("time_s", DataType::Float64, false),
    ];
    let mut columns: Vec<ArrayRef> = vec![
        Arc::new(Int32Array::from_iter_values(0..n as i32)),
        Arc::new(Float64Array::from(take.time_s.clone())),
    ];
    let mut push = |(f, c): (Field, ArrayRef)| {
        fields.push(f);
        columns.push(c);
    };
    push(float_list(
        "position",
        3 * SEGMENT_COUNT,
        take.positions_m
            .iter()
            .flat_map(|p| p.iter().flat_map(|v| v.to_array()))
            .collect(),
    ));
    push(float_list(
        "orientation",
        4 * SEGMENT_COUNT,
        take.orientations
            .iter()
            .flat_map(|q| q.iter().flat_map(|q| [q.w, q.x, q.y, q.z]))
            .collect(),
    ));
    let sides = ["left", "right"];
    for (s, side) in sides.iter().enumerate() {
        push(float_list(
            &format!("pressure_{side}"),
            CELL_COUNT,
            flat(&derived.pressure[s]),
        ));
    }
    for (s, side) in sides.iter().enumerate() {
        push(float_list(
            &format!("vgrf_{side}"),
            CELL_COUNT,
            flat(&derived.vgrf[s]),
        ));
    }
    for (s, side) in sides.iter().enumerate() {
        push((
            Field::new(format!("force_{side}"), DataType::Float32, false),
            Arc::new(Float32Array::from(derived.force[s].clone())),
        ));
    }
    for (s, side) in sides.iter().enumerate() {
        push(float_list(
            &format!("cop_{side}"),
            2,
            flat(&derived.cop_mm[s]),
        ));
    }
    for (s, side) in sides.iter().enumerate() {
        push(float_list(&format!("acc_{side}"), 3, flat(&derived.acc[s])));
    }
    for (s, side) in sides.iter().enumerate() {
        push(float_list(
            &format!("gyro_{side}"),
            3,
            flat(&derived.gyro[s]),
        ));
    }
    for (s, side) in sides.iter().enumerate() {
        push((
            Field::new(format!("filled_{side}"), DataType::Boolean, false),
            Arc::new(BooleanArray::from(derived.filled[s].clone())),
        ));
    }
    for (s, side) in sides.iter().enumerate() {
        for (l, loc) in ["heel", "toe"].iter().enumerate() {
            push((
                Field::new(format!("contact_{side}_{loc}"), DataType::Boolean, false),
                Arc::new(BooleanArray::from(derived.contact[s][l].clone())),
            ));
        }
    }
    let fields = fields
        .into_iter()
        .map(|f| {
            let unit = unit_metadata(f.name());
            f.with_metadata(unit)
        })
        .collect();
    let json = serde_json::to_string(meta).map_err(|e| table_error(path, e))?;
    let props = zstd()
        .set_max_row_group_row_count(Some(ROW_GROUP))
        .set_key_value_metadata(Some(vec![KeyValue::new(
            crate::take_metadata::METADATA_KEY.to_string(),
            json,
        )]))
        .build();
    write(path, fields, columns, props)
}

/// Segment labels in the body model's order (the position/orientation layout).
pub fn segment_names() -> Vec<&'static str> {
    Segment::ALL.iter().map(|s| s.label()).collect()
}
