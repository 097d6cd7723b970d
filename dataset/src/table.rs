//! Reading and writing Parquet tables: every file of a dataset goes through
//! here, written under a temporary name and renamed into place.

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{Array, ArrayRef, FixedSizeListArray, Float32Array, RecordBatch};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::{ArrowWriter, ProjectionMask};
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::properties::{WriterProperties, WriterPropertiesBuilder};

use crate::error::DatasetError;

/// A Parquet or Arrow problem with the file it concerns.
pub fn parquet_error(path: &Path, e: impl std::fmt::Display) -> DatasetError {
    DatasetError::Parquet {
        path: path.display().to_string(),
        what: e.to_string(),
    }
}

/// A library error (Parquet, Arrow, JSON, zip) with the file it concerns,
/// kept as the source.
pub fn table_error(path: &Path, e: impl std::error::Error + Send + Sync + 'static) -> DatasetError {
    DatasetError::Table {
        path: path.display().to_string(),
        source: Box::new(e),
    }
}

fn io_error(path: &Path, e: std::io::Error) -> DatasetError {
    DatasetError::Io {
        path: path.display().to_string(),
        source: e,
    }
}

/// Every record batch of a file.
pub fn read(path: &Path) -> Result<Vec<RecordBatch>, DatasetError> {
    let file = File::open(path).map_err(|e| io_error(path, e))?;
    ParquetRecordBatchReaderBuilder::try_new(file)
        .and_then(|b| b.build())
        .map_err(|e| table_error(path, e))?
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| table_error(path, e))
}

/// The record batches of `columns` only (a Parquet projection: the other
/// columns are never decoded), each batch's columns in the file's order. A
/// column the file lacks is an error naming the file, the column and the
/// columns it has. When `widths` names a column, its values per row must be
/// that width: a fixed-size list's length, 0 for a plain column (the
/// convention of `take::COLUMNS`).
pub fn read_columns(
    path: &Path,
    columns: &[&str],
    widths: &[(&str, usize)],
) -> Result<Vec<RecordBatch>, DatasetError> {
    let file = File::open(path).map_err(|e| io_error(path, e))?;
    let builder =
        ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| table_error(path, e))?;
    let schema = builder.schema().clone();
    let mut roots = Vec::with_capacity(columns.len());
    for name in columns {
        let at = schema.index_of(name).map_err(|_| {
            let have: Vec<&str> = schema.fields().iter().map(|f| f.name().as_str()).collect();
            parquet_error(
                path,
                format!("no column {name:?} (the file has {})", have.join(", ")),
            )
        })?;
        roots.push(at);
    }
    for (name, width) in widths {
        let Ok(field) = schema.field_with_name(name) else {
            continue;
        };
        let got = match field.data_type() {
            DataType::FixedSizeList(_, n) => *n as usize,
            _ => 0,
        };
        if got != *width {
            let shape = |n: usize| match n {
                0 => "one value (not a list) per frame".to_string(),
                n => format!("{n} values per frame"),
            };
            return Err(parquet_error(
                path,
                format!(
                    "column {name:?} has {}, expected {}",
                    shape(got),
                    shape(*width)
                ),
            ));
        }
    }
    let mask = ProjectionMask::roots(builder.parquet_schema(), roots);
    builder
        .with_projection(mask)
        .build()
        .map_err(|e| table_error(path, e))?
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| table_error(path, e))
}

/// A column of `b` as array type `T`, or an error naming the file, the column
/// and the `expected` type.
pub fn column<'a, T: Array + 'static>(
    b: &'a RecordBatch,
    name: &str,
    path: &Path,
    expected: &str,
) -> Result<&'a T, DatasetError> {
    b.column_by_name(name)
        .and_then(|c| c.as_any().downcast_ref::<T>())
        .ok_or_else(|| parquet_error(path, format!("expected a {expected} column {name:?}")))
}

/// A non-nullable fixed-size list column of float32, `width` values per row.
pub fn float_list(name: &str, width: usize, values: Vec<f32>) -> (Field, ArrayRef) {
    let item = Arc::new(Field::new("item", DataType::Float32, false));
    let array = FixedSizeListArray::new(
        item.clone(),
        width as i32,
        Arc::new(Float32Array::from(values)),
        None,
    );
    (
        Field::new(name, DataType::FixedSizeList(item, width as i32), false),
        Arc::new(array),
    )
}

/// The values of a string column over a file's batches.
pub fn strings(
    path: &Path,
    batches: &[RecordBatch],
    name: &str,
) -> Result<Vec<String>, DatasetError> {
    let mut out = Vec::new();
    for b in batches {
        let c = b
            .column_by_name(name)
            .and_then(|c| c.as_any().downcast_ref::<arrow_array::StringArray>())
            .ok_or_else(|| parquet_error(path, format!("expected a string column {name:?}")))?;
        out.extend((0..arrow_array::Array::len(c)).map(|i| c.value(i).to_string()));
    }
    Ok(out)
}

/// Properties with zstd level 3, the dataset's compression.
pub fn zstd() -> WriterPropertiesBuilder {
    WriterProperties::builder().set_compression(Compression::ZSTD(
        ZstdLevel::try_new(3).expect("valid level"),
    ))
}

/// Writes one batch of `columns` (with their `fields`) to `path`, under a
/// temporary name renamed when complete, so no half file is ever seen.
pub fn write(
    path: &Path,
    fields: Vec<Field>,
    columns: Vec<ArrayRef>,
    props: WriterProperties,
) -> Result<(), DatasetError> {
    let schema = Arc::new(Schema::new(fields));
    let batch = RecordBatch::try_new(schema.clone(), columns).map_err(|e| table_error(path, e))?;
    let part = path.with_extension("parquet.part");
    let file = File::create(&part).map_err(|e| io_error(&part, e))?;
    let mut writer =
        ArrowWriter::try_new(file, schema, Some(props)).map_err(|e| table_error(&part, e))?;
    writer.write(&batch).map_err(|e| table_error(&part, e))?;
    writer.close().map_err(|e| table_error(&part, e))?;
    std::fs::rename(&part, path).map_err(|e| io_error(path, e))
}
