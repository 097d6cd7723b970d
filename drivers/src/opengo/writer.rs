use std::fmt::Write as _;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use super::model::{OpenGoExport, Quantity};

/// How many decimals values are written with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Decimals {
    /// As Moticon's software writes them: time, pressures and total force with 2,
    /// accelerations, angular rates and centres of pressure with 6. Exact for data
    /// on the insoles' quantisation grid.
    #[default]
    Moticon,
    /// The shortest text that reads back as the same `f32`/`f64`.
    Exact,
}

/// Writes an export in the current format (`# Start time` header block).
pub fn write_opengo(
    path: impl AsRef<Path>,
    export: &OpenGoExport,
    decimals: Decimals,
) -> io::Result<()> {
    let mut out = BufWriter::new(File::create(path)?);
    write_opengo_to(&mut out, export, decimals)?;
    out.flush()
}

pub fn write_opengo_to(
    out: &mut impl Write,
    export: &OpenGoExport,
    decimals: Decimals,
) -> io::Result<()> {
    let h = &export.header;
    let rows = export.rows();
    for c in &export.channels {
        if c.values.len() != rows || c.present.len() != rows {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!(
                    "{} {}: {} values for {rows} rows",
                    c.side,
                    c.quantity.column_name(),
                    c.values.len()
                ),
            ));
        }
    }
    if let Some(ts) = h.start_timestamp_ms {
        writeln!(out, "# Start timestamp: {ts}")?;
    }
    if let Some(t) = h.start_time {
        writeln!(out, "# Start time: {}", t.format("%d.%m.%Y %H:%M:%S%.3f"))?;
    }
    if let Some(d) = h.duration_s {
        let ms = (d * 1000.0).round() as i64;
        writeln!(
            out,
            "# Duration: {:02}:{:02}.{:03}",
            ms / 60_000,
            (ms / 1000) % 60,
            ms % 1000
        )?;
    }
    let serials: Vec<String> = [("Left", &h.left_serial), ("Right", &h.right_serial)]
        .iter()
        .filter_map(|(side, sn)| sn.as_ref().map(|sn| format!("{side} {sn}")))
        .collect();
    writeln!(out, "# Sensor insoles: {}", serials.join(", "))?;
    if let Some(size) = h.insole_size {
        writeln!(out, "# Size: {size}")?;
    }
    for (key, value) in [
        ("Recording type", &h.recording_type),
        ("Name", &h.name),
        ("Notes", &h.notes),
        ("Tag", &h.tag),
    ] {
        writeln!(out, "# {key}: {}", value.as_deref().unwrap_or(""))?;
    }
    let mut line = String::from("# time");
    for c in &export.channels {
        let _ = write!(line, "\t{} {}", c.side, c.quantity.column_name());
    }
    for e in &export.extras {
        let _ = write!(line, "\t{}", e.name);
    }
    writeln!(out, "{line}")?;
    for i in 0..rows {
        line.clear();
        match decimals {
            Decimals::Moticon => {
                let _ = write!(line, "{:.2}", export.time_s[i]);
            }
            Decimals::Exact => {
                let _ = write!(line, "{}", export.time_s[i]);
            }
        }
        for c in &export.channels {
            line.push('\t');
            if c.present[i] {
                let v = c.values[i];
                match (decimals, c.quantity) {
                    (Decimals::Exact, _) => write!(line, "{v}"),
                    (Decimals::Moticon, Quantity::Pressure(_) | Quantity::TotalForce) => {
                        write!(line, "{v:.2}")
                    }
                    (Decimals::Moticon, _) => write!(line, "{v:.6}"),
                }
                .expect("writing to a String cannot fail");
            }
        }
        for e in &export.extras {
            line.push('\t');
            if let Some(v) = e.values.get(i).and_then(|v| v.as_deref()) {
                line.push_str(v);
            }
        }
        line.push('\n');
        out.write_all(line.as_bytes())?;
    }
    Ok(())
}
