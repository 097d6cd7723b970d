use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::Path;

use chrono::NaiveDateTime;

use super::error::{OpenGoError, OpenGoErrorKind};
use super::model::{Channel, ExtraColumn, OpenGoExport, OpenGoFormat, OpenGoHeader, Quantity};
use crate::body::Side;

/// Which of the columns this reader does not interpret to keep.
#[derive(Clone, Debug, PartialEq, Default)]
pub enum ExtraColumns {
    #[default]
    All,
    None,
    /// Keep these, by full header name (e.g. `left steps[]`).
    Named(Vec<String>),
}

#[derive(Clone, Debug, PartialEq, Default)]
pub struct ReadOptions {
    pub extra_columns: ExtraColumns,
}

/// Reads an export with the default options (every column kept).
pub fn read_opengo(path: impl AsRef<Path>) -> Result<OpenGoExport, OpenGoError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    let file = File::open(path).map_err(|e| OpenGoError {
        file: name.clone(),
        line: 0,
        kind: e.into(),
    })?;
    read_opengo_from(
        BufReader::with_capacity(1 << 16, file),
        &name,
        &ReadOptions::default(),
    )
}

/// How a column's text becomes values.
enum Column {
    Time,
    Channel { index: usize, scale: f32 },
    Extra(usize),
    Skipped,
}

/// Reads an export from any buffered source; `file` names it in errors.
pub fn read_opengo_from(
    mut source: impl BufRead,
    file: &str,
    options: &ReadOptions,
) -> Result<OpenGoExport, OpenGoError> {
    let err = |line: usize, kind: OpenGoErrorKind| OpenGoError {
        file: file.to_string(),
        line,
        kind,
    };
    let mut header = OpenGoHeader::new(OpenGoFormat::Current);
    let mut raw = Vec::with_capacity(1024);
    let mut line_no = 0;
    let columns: Vec<Column>;
    let mut channels: Vec<Channel> = Vec::new();
    let mut extras: Vec<ExtraColumn> = Vec::new();

    // Header block, up to and including the column header line.
    loop {
        if !next_line(&mut source, &mut raw, &mut line_no).map_err(|k| err(line_no, k))? {
            return Err(err(line_no, OpenGoErrorKind::NoColumnHeader));
        }
        let line = std::str::from_utf8(&raw).map_err(|_| err(line_no, OpenGoErrorKind::NotUtf8))?;
        let line = line.trim_end_matches(['\n', '\r']);
        let Some(body) = line.strip_prefix('#') else {
            if line.trim().is_empty() {
                continue;
            }
            return Err(err(line_no, OpenGoErrorKind::NoColumnHeader));
        };
        let body = body.trim_start_matches(' ');
        let first = body.split('\t').next().unwrap_or("");
        if first == "time" || first.starts_with("time[") {
            columns = parse_columns(body, options, &mut channels, &mut extras)
                .and_then(|c| check_groups(&channels).map(|()| c))
                .map_err(|k| err(line_no, k))?;
            break;
        }
        parse_header_line(body, &mut header).map_err(|k| err(line_no, k))?;
    }

    let expected = columns.len();
    let mut time_s = Vec::new();
    loop {
        if !next_line(&mut source, &mut raw, &mut line_no).map_err(|k| err(line_no, k))? {
            break;
        }
        let mut line: &[u8] = &raw;
        while let [rest @ .., b'\n' | b'\r'] = line {
            line = rest;
        }
        if line.is_empty() {
            continue;
        }
        let mut found = 0;
        let mut time = None;
        for (i, field) in line.split(|b| *b == b'\t').enumerate() {
            found += 1;
            // Fields past the last column are counted and refused below (a
            // trailing tab excepted).
            let Some(column) = columns.get(i) else {
                continue;
            };
            match column {
                Column::Time => {
                    if field.is_empty() {
                        return Err(err(line_no, OpenGoErrorKind::MissingTime));
                    }
                    let t = fast_float2::parse::<f64, _>(field).map_err(|_| {
                        err(
                            line_no,
                            OpenGoErrorKind::NotNumber {
                                column: 1,
                                name: "time".into(),
                                value: lossy(field),
                            },
                        )
                    })?;
                    time = Some(t);
                }
                Column::Channel { index, scale } => {
                    let ch = &mut channels[*index];
                    if field.is_empty() {
                        ch.values.push(f32::NAN);
                        ch.present.push(false);
                    } else {
                        let v = fast_float2::parse::<f32, _>(field).map_err(|_| {
                            let name = format!("{} {}", ch.side, ch.quantity.column_name());
                            err(
                                line_no,
                                OpenGoErrorKind::NotNumber {
                                    column: i + 1,
                                    name,
                                    value: lossy(field),
                                },
                            )
                        })?;
                        ch.values.push(v * scale);
                        ch.present.push(true);
                    }
                }
                Column::Extra(index) => {
                    extras[*index].values.push(if field.is_empty() {
                        None
                    } else {
                        Some(lossy(field))
                    });
                }
                Column::Skipped => {}
            }
        }
        let trailing_tab = found == expected + 1 && line.last() == Some(&b'\t');
        if found != expected && !trailing_tab {
            return Err(err(
                line_no,
                OpenGoErrorKind::FieldCount { found, expected },
            ));
        }
        time_s.push(time.ok_or_else(|| err(line_no, OpenGoErrorKind::MissingTime))?);
    }
    Ok(OpenGoExport {
        header,
        time_s,
        channels,
        extras,
    })
}

/// Reads the next line into `raw` (its earlier bytes dropped), counting it in
/// `line_no`; `false` at the end of the source.
fn next_line(
    source: &mut impl BufRead,
    raw: &mut Vec<u8>,
    line_no: &mut usize,
) -> Result<bool, OpenGoErrorKind> {
    raw.clear();
    *line_no += 1;
    Ok(source.read_until(b'\n', raw)? != 0)
}

fn lossy(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn parse_columns(
    body: &str,
    options: &ReadOptions,
    channels: &mut Vec<Channel>,
    extras: &mut Vec<ExtraColumn>,
) -> Result<Vec<Column>, OpenGoErrorKind> {
    let mut columns = Vec::new();
    for (i, name) in body.split('\t').enumerate() {
        let column = i + 1;
        if i == 0 {
            let (base, unit) = split_unit(name);
            if base != "time" || !matches!(unit, None | Some("s")) {
                return Err(OpenGoErrorKind::NoTimeColumn(name.to_string()));
            }
            columns.push(Column::Time);
            continue;
        }
        match classify(column, name)? {
            Some((side, quantity, scale)) => {
                if channels
                    .iter()
                    .any(|c| c.side == side && c.quantity == quantity)
                {
                    return Err(OpenGoErrorKind::DuplicateColumn {
                        column,
                        name: name.to_string(),
                    });
                }
                channels.push(Channel {
                    side,
                    quantity,
                    values: Vec::new(),
                    present: Vec::new(),
                });
                columns.push(Column::Channel {
                    index: channels.len() - 1,
                    scale,
                });
            }
            None => {
                let keep = match &options.extra_columns {
                    super::ExtraColumns::All => true,
                    super::ExtraColumns::None => false,
                    super::ExtraColumns::Named(names) => names.iter().any(|n| n == name),
                };
                if keep {
                    extras.push(ExtraColumn {
                        name: name.to_string(),
                        values: Vec::new(),
                    });
                    columns.push(Column::Extra(extras.len() - 1));
                } else {
                    columns.push(Column::Skipped);
                }
            }
        }
    }
    Ok(columns)
}

/// The first column missing from a side's channel groups. Moticon's export
/// settings include or leave out whole groups (the IMU, the centre of
/// pressure), never one axis or one cell of them; a partial group is a file
/// cut or edited by hand, and would be read as a sensor that measured nothing.
/// A side with any column must have its 16 pressures.
fn check_groups(channels: &[Channel]) -> Result<(), OpenGoErrorKind> {
    let axes = |q: fn(u8) -> Quantity, n: u8| (0..n).map(q).collect::<Vec<_>>();
    let groups = [
        (
            (1..=16).map(Quantity::Pressure).collect(),
            true,
            "an insole's export holds its 16 pressure cells",
        ),
        (
            axes(Quantity::Acceleration, 3),
            false,
            "the side has other acceleration axes, and an export holds all three or none",
        ),
        (
            axes(Quantity::AngularRate, 3),
            false,
            "the side has other angular rate axes, and an export holds all three or none",
        ),
        (
            axes(Quantity::Cop, 2),
            false,
            "the side has the other centre-of-pressure axis, and an export holds both or none",
        ),
    ];
    for side in [Side::Left, Side::Right] {
        let has = |q: Quantity| channels.iter().any(|c| c.side == side && c.quantity == q);
        if !channels.iter().any(|c| c.side == side) {
            continue;
        }
        for (group, required, why) in &groups {
            let present = group.iter().filter(|q| has(**q)).count();
            if present == group.len() || (present == 0 && !*required) {
                continue;
            }
            let missing = group.iter().find(|q| !has(**q)).expect("counted above");
            return Err(OpenGoErrorKind::MissingColumn {
                side,
                column: missing.column_name(),
                why,
            });
        }
    }
    Ok(())
}

/// `quantity[unit]` -> (`quantity`, `unit`).
fn split_unit(name: &str) -> (&str, Option<&str>) {
    match (name.rfind('['), name.ends_with(']')) {
        (Some(open), true) => (
            name[..open].trim_end(),
            Some(&name[open + 1..name.len() - 1]),
        ),
        _ => (name.trim_end(), None),
    }
}

/// A per-side column's side, quantity and the factor to the reader's units;
/// `None` for columns kept as extras.
fn classify(column: usize, name: &str) -> Result<Option<(Side, Quantity, f32)>, OpenGoErrorKind> {
    let (base, unit) = split_unit(name);
    // Older exports prefix some columns with the input they came from.
    let base = base.strip_prefix("External Input ").unwrap_or(base);
    let (side, rest) = if let Some(r) = base.strip_prefix("left ") {
        (Side::Left, r)
    } else if let Some(r) = base.strip_prefix("right ") {
        (Side::Right, r)
    } else {
        return Ok(None);
    };
    let axis = |s: &str, n: u8| -> Option<u8> {
        match s {
            "X" | "x" => Some(0),
            "Y" | "y" => Some(1),
            "Z" | "z" if n == 3 => Some(2),
            _ => None,
        }
    };
    let quantity = if let Some(c) = rest.strip_prefix("pressure ") {
        match c.parse::<u8>() {
            Ok(c @ 1..=16) => Quantity::Pressure(c),
            _ => return Ok(None),
        }
    } else if let Some(a) = rest.strip_prefix("acceleration ").and_then(|a| axis(a, 3)) {
        Quantity::Acceleration(a)
    } else if let Some(a) = rest.strip_prefix("angular ").and_then(|a| axis(a, 3)) {
        Quantity::AngularRate(a)
    } else if rest == "total force" {
        Quantity::TotalForce
    } else if let Some(a) = rest
        .strip_prefix("center of pressure ")
        .and_then(|a| axis(a, 2))
    {
        Quantity::Cop(a)
    } else {
        return Ok(None);
    };
    let unit = unit.unwrap_or("");
    let (scale, what, expected) = match quantity {
        Quantity::Pressure(_) => (
            matches!(unit, "N/cm²" | "N/cm2").then_some(1.0),
            "pressure",
            "N/cm²",
        ),
        Quantity::Acceleration(_) => ((unit == "g").then_some(1.0), "acceleration", "g"),
        Quantity::AngularRate(_) => ((unit == "dps").then_some(1.0), "angular rate", "dps"),
        Quantity::TotalForce => ((unit == "N").then_some(1.0), "total force", "N"),
        // Percent of the normalised insole frame in older exports.
        Quantity::Cop(_) => (
            match unit {
                "-0.5...+0.5" => Some(1.0),
                "%" => Some(0.01),
                _ => None,
            },
            "centre of pressure",
            "-0.5...+0.5 or %",
        ),
    };
    match scale {
        Some(s) => Ok(Some((side, quantity, s))),
        None => Err(OpenGoErrorKind::UnknownUnit {
            column,
            name: name.to_string(),
            unit: unit.to_string(),
            quantity: what,
            expected,
        }),
    }
}

fn parse_header_line(body: &str, header: &mut OpenGoHeader) -> Result<(), OpenGoErrorKind> {
    if let Some(rest) = body.strip_prefix("Measurement") {
        header.format = OpenGoFormat::Legacy;
        header.measurement = Some(body.to_string());
        parse_measurement(rest, header)?;
        return Ok(());
    }
    let Some((key, value)) = body.split_once(':') else {
        if !body.trim().is_empty() {
            header.other.push((body.trim().to_string(), String::new()));
        }
        return Ok(());
    };
    let value = value.trim();
    let bad = |expected: &'static str| OpenGoErrorKind::Header {
        key: key.to_string(),
        expected,
        value: value.to_string(),
    };
    let text = || (!value.is_empty()).then(|| value.to_string());
    match key.trim() {
        "Start timestamp" => {
            header.start_timestamp_ms = Some(value.parse().map_err(|_| bad("Unix milliseconds"))?)
        }
        "Start time" => {
            header.start_time = Some(
                NaiveDateTime::parse_from_str(value, "%d.%m.%Y %H:%M:%S%.f")
                    .map_err(|_| bad("DD.MM.YYYY HH:MM:SS.fff"))?,
            )
        }
        "Duration" => {
            header.duration_s = Some(parse_duration(value).ok_or_else(|| bad("[HH:]MM:SS.fff"))?)
        }
        "Sensor insoles" => {
            for part in value.split(',') {
                let part = part.trim();
                if let Some(sn) = part.strip_prefix("Left ") {
                    header.left_serial = Some(sn.trim().to_string());
                } else if let Some(sn) = part.strip_prefix("Right ") {
                    header.right_serial = Some(sn.trim().to_string());
                } else if !part.is_empty() {
                    return Err(bad("`Left SN..., Right SN...`"));
                }
            }
        }
        "Size" => header.insole_size = Some(value.parse().map_err(|_| bad("an insole size 1..8"))?),
        "Recording type" => header.recording_type = text(),
        "Name" => header.name = text(),
        "Notes" => header.notes = text(),
        "Tag" => header.tag = text(),
        other => header.other.push((other.to_string(), value.to_string())),
    }
    Ok(())
}

/// `MM:SS.fff` or `HH:MM:SS.fff` -> seconds.
pub(crate) fn parse_duration(s: &str) -> Option<f64> {
    let mut total = 0.0;
    let parts: Vec<&str> = s.trim().split(':').collect();
    if parts.len() < 2 || parts.len() > 3 {
        return None;
    }
    for p in &parts {
        total = total * 60.0 + p.parse::<f64>().ok()?;
    }
    Some(total)
}

/// `# Measurement Www, DD Mon YYYY - HH:MM:SS.fff (MM:SS.fff) ... size N, ...`.
/// Only `size` is required; the date and duration are taken when they parse.
fn parse_measurement(rest: &str, header: &mut OpenGoHeader) -> Result<(), OpenGoErrorKind> {
    let rest = rest.trim();
    if let Some(open) = rest.find('(') {
        let date = rest[..open].trim().trim_start_matches(':').trim();
        header.start_time = NaiveDateTime::parse_from_str(date, "%a, %d %b %Y - %H:%M:%S%.f").ok();
        if let Some(close) = rest[open..].find(')') {
            header.duration_s = parse_duration(&rest[open + 1..open + close]);
        }
    }
    let lower = rest.to_ascii_lowercase();
    if let Some(at) = lower.find("size ") {
        let digits: String = lower[at + 5..]
            .chars()
            .take_while(|c| c.is_ascii_digit())
            .collect();
        header.insole_size = Some(digits.parse().map_err(|_| OpenGoErrorKind::Header {
            key: "Measurement".into(),
            expected: "`size N` with an insole size",
            value: rest.to_string(),
        })?);
    }
    Ok(())
}
