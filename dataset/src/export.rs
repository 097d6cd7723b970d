//! Exports of a split as fixed-length windows, for training elsewhere: sharded
//! Parquet in Hugging Face datasets' naming with a dataset card.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{ArrayRef, BooleanArray, FixedSizeListArray, Int32Array, StringArray};
use arrow_schema::{DataType, Field};

use crate::error::DatasetError;
use crate::layout;
use crate::reader::{Dataset, TakeRow};
use crate::split::Split;
use crate::table::{float_list, parquet_error, table_error, write, zstd};

/// What an export writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum ExportFormat {
    /// Sharded Parquet with a dataset card (Hugging Face datasets' layout).
    Parquet,
    /// One NumPy `.npz` archive per split (uncompressed).
    Npz,
}

/// Which windows an export holds: the validation windows are held out of the
/// training takes, so `Train` and `Validation` never share a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum ExportSplit {
    Train,
    Validation,
    Test,
}

impl ExportSplit {
    /// The name in the shard files and the dataset card.
    pub fn as_str(self) -> &'static str {
        match self {
            ExportSplit::Train => "train",
            ExportSplit::Validation => "validation",
            ExportSplit::Test => "test",
        }
    }
}

impl std::fmt::Display for ExportSplit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct ExportOptions {
    pub split: ExportSplit,
    pub format: ExportFormat,
    /// Frames per window (240 = 2.4 s, UnderPressure's training windows).
    pub window: usize,
    pub stride: usize,
    /// Windows per shard.
    pub shard_windows: usize,
}

#[derive(Default)]
struct Windows {
    subject: Vec<String>,
    take: Vec<String>,
    activity: Vec<String>,
    start: Vec<i32>,
    position: Vec<f32>,
    orientation: Vec<f32>,
    vgrf: Vec<f32>,
    force: Vec<f32>,
    contact: Vec<bool>,
}

impl Windows {
    fn len(&self) -> usize {
        self.start.len()
    }
}

fn write_shard(path: &Path, w: Windows, window: usize) -> Result<(), DatasetError> {
    let bool_item = Arc::new(Field::new("item", DataType::Boolean, false));
    let contact = FixedSizeListArray::new(
        bool_item.clone(),
        (4 * window) as i32,
        Arc::new(BooleanArray::from(w.contact)),
        None,
    );
    let mut fields = vec![
        Field::new("subject", DataType::Utf8, false),
        Field::new("take", DataType::Utf8, false),
        Field::new("activity", DataType::Utf8, false),
        Field::new("start_frame", DataType::Int32, false),
    ];
    let mut columns: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from(w.subject)),
        Arc::new(StringArray::from(w.take)),
        Arc::new(StringArray::from(w.activity)),
        Arc::new(Int32Array::from(w.start)),
    ];
    for (f, c) in [
        float_list("position", window * 69, w.position),
        float_list("orientation", window * 92, w.orientation),
        float_list("vgrf", window * 32, w.vgrf),
        float_list("force", window * 2, w.force),
    ] {
        fields.push(f);
        columns.push(c);
    }
    fields.push(Field::new(
        "contact",
        DataType::FixedSizeList(bool_item, (4 * window) as i32),
        false,
    ));
    columns.push(Arc::new(contact));
    write(path, fields, columns, zstd().build())
}

/// Exports a split's windows under `out`: `data/<split>-NNNNN-of-MMMMM.parquet`
/// and a `README.md` dataset card with the `configs` block. Each row is one
/// window: `position` (window x 69, m), `orientation` (window x 92), `vgrf`
/// (window x 32, left cells 1-16 then right, body weights), `force` (window x 2),
/// `contact` (window x 4: left heel, left toe, right heel, right toe), frame-major.
pub fn export(
    dataset: &Path,
    out: &Path,
    options: &ExportOptions,
) -> Result<Vec<PathBuf>, DatasetError> {
    let d = Dataset::open(dataset)?;
    // The validation windows are held out of `train` and are the `validation` split.
    let validation = options.split == ExportSplit::Validation;
    let wanted = match options.split {
        ExportSplit::Train | ExportSplit::Validation => Split::Train,
        ExportSplit::Test => Split::Test,
    };
    let rows: Vec<&TakeRow> = d.split(wanted).collect();
    if rows.is_empty() {
        return Err(parquet_error(
            &dataset.join(layout::TAKES),
            format!("no take in split {:?}", options.split.as_str()),
        ));
    }
    let (w, stride) = (options.window.max(1), options.stride.max(1));
    let mut all = Windows::default();
    for row in &rows {
        let t = d.take(row)?;
        let held_here: Vec<(usize, usize)> = d
            .validation_windows()
            .iter()
            .filter(|h| h.subject == row.subject && h.take == row.take)
            .map(|h| (h.start_frame, h.frames))
            .collect();
        let starts: Vec<usize> = if validation {
            held_here
                .iter()
                .map(|h| h.0)
                .filter(|s| s + w <= t.frames)
                .collect()
        } else {
            let overlaps = |s: usize| held_here.iter().any(|&(h, len)| s < h + len && h < s + w);
            (0..)
                .map(|k| k * stride)
                .take_while(|s| s + w <= t.frames)
                .filter(|s| wanted != Split::Train || !overlaps(*s))
                .collect()
        };
        for start in starts {
            all.subject.push(row.subject.clone());
            all.take.push(row.take.clone());
            all.activity.push(row.activity.clone());
            all.start.push(start as i32);
            all.position
                .extend_from_slice(&t.position[start * 69..(start + w) * 69]);
            all.orientation
                .extend_from_slice(&t.orientation[start * 92..(start + w) * 92]);
            for k in start..start + w {
                all.vgrf.extend_from_slice(&t.vgrf[0][k * 16..(k + 1) * 16]);
                all.vgrf.extend_from_slice(&t.vgrf[1][k * 16..(k + 1) * 16]);
                all.force.extend([t.force[0][k], t.force[1][k]]);
                all.contact.extend([
                    t.contact[0][k],
                    t.contact[1][k],
                    t.contact[2][k],
                    t.contact[3][k],
                ]);
            }
        }
    }
    if options.format == ExportFormat::Npz {
        std::fs::create_dir_all(out).map_err(|e| DatasetError::Io {
            path: out.display().to_string(),
            source: e,
        })?;
        let path = out.join(format!("{}.npz", options.split));
        write_npz(&path, &all, w)?;
        return Ok(vec![path]);
    }
    let data = out.join("data");
    std::fs::create_dir_all(&data).map_err(|e| DatasetError::Io {
        path: data.display().to_string(),
        source: e,
    })?;
    let per = options.shard_windows.max(1);
    let total = all.len();
    let shards = total.div_ceil(per).max(1);
    let mut paths = Vec::new();
    for s in 0..shards {
        let (a, b) = (s * per, ((s + 1) * per).min(total));
        let shard = Windows {
            subject: all.subject[a..b].to_vec(),
            take: all.take[a..b].to_vec(),
            activity: all.activity[a..b].to_vec(),
            start: all.start[a..b].to_vec(),
            position: all.position[a * w * 69..b * w * 69].to_vec(),
            orientation: all.orientation[a * w * 92..b * w * 92].to_vec(),
            vgrf: all.vgrf[a * w * 32..b * w * 32].to_vec(),
            force: all.force[a * w * 2..b * w * 2].to_vec(),
            contact: all.contact[a * w * 4..b * w * 4].to_vec(),
        };
        let path = data.join(format!("{}-{s:05}-of-{shards:05}.parquet", options.split));
        write_shard(&path, shard, w)?;
        paths.push(path);
    }
    let card = format!(
        "---\nconfigs:\n- config_name: default\n  data_files:\n  - split: {split}\n    path: data/{split}-*.parquet\n---\n\n# underfoot export: {split}\n\n{total} windows of {w} frames at 100 Hz (stride {stride}) from {takes} takes, in {shards} shard(s).\n\nColumns: `subject`, `take`, `activity`, `start_frame`; `position` ({w} x 69, metres, Z up, 23 segments x (x, y, z)), `orientation` ({w} x 92, quaternions w, x, y, z), `vgrf` ({w} x 32, body-weight fractions, left cells 1-16 then right), `force` ({w} x 2, body weights), `contact` ({w} x 4: left heel, left toe, right heel, right toe), frame-major.\n",
        split = options.split,
        takes = rows.len(),
    );
    let readme = out.join("README.md");
    std::fs::write(&readme, card).map_err(|e| DatasetError::Io {
        path: readme.display().to_string(),
        source: e,
    })?;
    Ok(paths)
}

/// One `.npy` array: a version 1.0 header, then the raw little-endian data.
fn npy(descr: &str, shape: &[usize], data: &[u8]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    // Magic (6) + version (2) + length (2) + header, padded to 64 bytes, newline-ended.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Fixed-width UTF-32 strings, as NumPy's `<U` arrays hold them.
fn unicode(v: &[String]) -> (String, Vec<u8>) {
    let width = v
        .iter()
        .map(|s| s.chars().count())
        .max()
        .unwrap_or(1)
        .max(1);
    let mut bytes = Vec::with_capacity(v.len() * width * 4);
    for s in v {
        let mut n = 0;
        for c in s.chars() {
            bytes.extend_from_slice(&(c as u32).to_le_bytes());
            n += 1;
        }
        bytes.extend(std::iter::repeat_n(0u8, (width - n) * 4));
    }
    (format!("<U{width}"), bytes)
}

fn write_npz(path: &Path, w: &Windows, window: usize) -> Result<(), DatasetError> {
    use std::io::Write;
    use zip::write::SimpleFileOptions;
    let n = w.len();
    let io = |e: std::io::Error| DatasetError::Io {
        path: path.display().to_string(),
        source: e,
    };
    let part = path.with_extension("npz.part");
    let file = File::create(&part).map_err(io)?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .large_file(true);
    let (sd, sb) = unicode(&w.subject);
    let (td, tb) = unicode(&w.take);
    let (ad, ab) = unicode(&w.activity);
    let starts: Vec<u8> = w.start.iter().flat_map(|x| x.to_le_bytes()).collect();
    let contact: Vec<u8> = w.contact.iter().map(|b| u8::from(*b)).collect();
    let arrays: Vec<(&str, Vec<u8>)> = vec![
        ("subject.npy", npy(&sd, &[n], &sb)),
        ("take.npy", npy(&td, &[n], &tb)),
        ("activity.npy", npy(&ad, &[n], &ab)),
        ("start_frame.npy", npy("<i4", &[n], &starts)),
        (
            "position.npy",
            npy("<f4", &[n, window, 69], &f32_bytes(&w.position)),
        ),
        (
            "orientation.npy",
            npy("<f4", &[n, window, 92], &f32_bytes(&w.orientation)),
        ),
        (
            "vgrf.npy",
            npy("<f4", &[n, window, 32], &f32_bytes(&w.vgrf)),
        ),
        (
            "force.npy",
            npy("<f4", &[n, window, 2], &f32_bytes(&w.force)),
        ),
        ("contact.npy", npy("|b1", &[n, window, 4], &contact)),
    ];
    for (name, bytes) in arrays {
        zip.start_file(name, opts)
            .map_err(|e| table_error(path, e))?;
        zip.write_all(&bytes).map_err(io)?;
    }
    zip.finish().map_err(|e| table_error(path, e))?;
    std::fs::rename(&part, path).map_err(io)
}
