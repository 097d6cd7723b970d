//! A CSV record built from displayed values, for the per-frame tables the
//! workspace writes (the aligned take, the simulator's truth).

use std::fmt::{Display, Write as _};

/// One CSV record whose fields are values as Rust displays them (shortest
/// round trip for floats); its buffers are kept from row to row.
#[derive(Debug, Default)]
pub struct CsvRow {
    record: csv::ByteRecord,
    text: String,
}

impl CsvRow {
    /// Empties the record for the next row, keeping its buffers.
    pub fn clear(&mut self) {
        self.record.clear();
    }

    /// Appends `value` as displayed.
    pub fn push(&mut self, value: impl Display) {
        self.text.clear();
        write!(self.text, "{value}").expect("formatting into a String cannot fail");
        self.record.push_field(self.text.as_bytes());
    }

    /// Appends a value, or an empty field where it is NaN or infinite (missing).
    pub fn push_finite(&mut self, value: f32) {
        if value.is_finite() {
            self.push(value);
        } else {
            self.record.push_field(b"");
        }
    }

    /// The record as built so far, for `csv::Writer::write_byte_record`.
    pub fn record(&self) -> &csv::ByteRecord {
        &self.record
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_are_displayed_values_and_missing_ones_are_empty() {
        let mut row = CsvRow::default();
        row.push(0.1f32);
        row.push(1u8);
        row.push_finite(f32::NAN);
        row.push_finite(f32::INFINITY);
        row.push_finite(-2.5);
        let fields: Vec<&[u8]> = row.record().iter().collect();
        assert_eq!(fields, [&b"0.1"[..], b"1", b"", b"", b"-2.5"]);
        row.clear();
        row.push("x");
        assert_eq!(row.record().iter().collect::<Vec<_>>(), [&b"x"[..]]);
    }
}
