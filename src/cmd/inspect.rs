//! `underfoot inspect`: what a file is and what it holds.

use std::path::Path;

use anyhow::{Context, Result};
use serde_json::{Value, json};
use underfoot_drivers::Side;
use underfoot_drivers::format::{FileFormat, sniff_file};
use underfoot_drivers::mvnx::MvnxReader;
use underfoot_drivers::opengo::{OpenGoFormat, read_opengo};
use underfoot_drivers::underpressure::{read_subjects, read_sync};

use crate::written;

/// Formats named on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Mvnx,
    Opengo,
    /// A raw capture of an Xsens tracker's serial bytes.
    Xbus,
}

pub fn run(path: &Path, as_json: bool, format: Option<Format>, messages: bool) -> Result<()> {
    if format == Some(Format::Xbus) {
        anyhow::ensure!(
            messages,
            "an Xbus capture is listed message by message: add --messages"
        );
        return crate::device::xbus::inspect_messages(path, as_json);
    }
    anyhow::ensure!(
        !messages,
        "--messages lists the messages of a raw capture: use it with --format xbus"
    );
    let forced = format.map(|f| match f {
        Format::Mvnx => FileFormat::Mvnx,
        _ => FileFormat::OpenGoText,
    });
    let summary =
        summarise(path, forced).with_context(|| format!("cannot inspect {}", path.display()))?;
    if as_json {
        println!("{summary}");
    } else {
        print_text(&summary);
    }
    Ok(())
}

/// Summarises as `kind` where given, else as the sniffed format.
pub fn summarise(path: &Path, kind: Option<FileFormat>) -> Result<Value> {
    let kind = match kind {
        Some(k) => k,
        None => sniff_file(path)?,
    };
    Ok(match kind {
        FileFormat::Mvnx => mvnx(path)?,
        FileFormat::OpenGoText => opengo(path)?,
        FileFormat::UnderPressureSync => {
            let s = read_sync(path)?;
            let span = |s: underfoot_drivers::underpressure::Span| json!({"start": s.start, "stop": s.stop});
            json!({
                "format": kind.name(),
                "mocap": span(s.mocap), "left_insole": span(s.left_insole), "right_insole": span(s.right_insole),
                "frames": s.output_frames(240.0, 100.0),
                "frame_rate_hz": 100.0,
            })
        }
        FileFormat::UnderPressureSubjects => {
            let subjects = read_subjects(path)?;
            json!({
                "format": kind.name(),
                "subjects": subjects.iter().map(|s| json!({
                    "id": s.id, "sex": s.sex.map(|x| x.code()), "age_years": s.age_years, "height_cm": written::json(&s.height_cm),
                    "shoe_length_cm": written::json(&s.shoe_length_cm), "arm_span_cm": written::json(&s.arm_span_cm),
                    "weight_kg": written::json(&s.weight_kg),
                    "insole_size": s.insole_size,
                })).collect::<Vec<_>>(),
            })
        }
    })
}

fn mvnx(path: &Path) -> Result<Value> {
    let mut reader = MvnxReader::open(path)?;
    let tally = reader.tally()?;
    let frames = tally.frames;
    let h = reader.header();
    let rate = h.frame_rate_hz;
    Ok(json!({
        "format": FileFormat::Mvnx.name(),
        "version": h.version,
        "mvn_version": h.mvn_version,
        "frame_rate_hz": rate,
        "frames": frames,
        "duration_s": if rate > 0.0 { frames as f64 / rate } else { 0.0 },
        "first_time_s": tally.time_span_ms.map(|(first, _)| first / 1000.0),
        "last_time_s": tally.time_span_ms.map(|(_, last)| last / 1000.0),
        "segments": h.segments.iter().map(|s| s.label.clone()).collect::<Vec<_>>(),
        "sensors": h.sensors,
        "joints": h.joints.iter().map(|j| j.label.clone()).collect::<Vec<_>>(),
        "calibration_frames": reader.calibration().iter().map(|f| f.frame_type.as_str().to_string()).collect::<Vec<_>>(),
        "elements": tally.elements.iter().map(|e| e.tag()).collect::<Vec<_>>(),
        "full_body": h.body_columns().is_ok(),
        "missing_values": tally.missing_values,
    }))
}

fn opengo(path: &Path) -> Result<Value> {
    let e = read_opengo(path)?;
    let h = &e.header;
    let rate = e.frame_rate_hz();
    let per_side =
        |f: &dyn Fn(Side) -> Value| json!({"left": f(Side::Left), "right": f(Side::Right)});
    let duration = match (e.time_s.first(), e.time_s.last(), rate) {
        // To the microsecond: the times are written to the 10 ms, and the sum
        // would otherwise print 27.330000000000002.
        (Some(a), Some(b), Some(r)) => ((b - a + 1.0 / r) * 1e6).round() / 1e6,
        _ => 0.0,
    };
    Ok(json!({
        "format": FileFormat::OpenGoText.name(),
        "version": match h.format { OpenGoFormat::Current => "current", OpenGoFormat::Legacy => "legacy" },
        "frame_rate_hz": rate,
        "frames": e.rows(),
        "duration_s": duration,
        "start_time": h.start_time.map(|t| t.to_string()),
        "insole_size": h.insole_size,
        "sides": e.sides().iter().map(|s| s.name()).collect::<Vec<_>>(),
        "serial_numbers": per_side(&|s| json!(h.serial(s))),
        "missing_rows": per_side(&|s| json!(e.missing_rows(s))),
        "missing_values": per_side(&|s| json!(e.channels.iter().filter(|c| c.side == s).map(|c| c.missing_count()).sum::<usize>())),
        "extra_columns": e.extras.iter().map(|x| x.name.clone()).collect::<Vec<_>>(),
    }))
}

fn print_text(v: &Value) {
    let Some(obj) = v.as_object() else { return };
    for (key, value) in obj {
        let text = match value {
            Value::String(s) => s.clone(),
            Value::Array(items) if items.iter().all(Value::is_string) => {
                format!(
                    "{} [{}]",
                    items.len(),
                    items
                        .iter()
                        .filter_map(Value::as_str)
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            }
            other => other.to_string(),
        };
        println!("{key:>20}: {text}");
    }
}
