//! `underfoot inspect`: what a file is and what it holds.

use std::fs::File;
use std::io::Read;
use std::path::Path;

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};
use underfoot_drivers::Side;
use underfoot_drivers::mvnx::MvnxReader;
use underfoot_drivers::opengo::{OpenGoFormat, read_opengo};
use underfoot_drivers::underpressure::{read_subjects, read_sync};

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
        return crate::xbus::inspect_messages(path, as_json);
    }
    anyhow::ensure!(
        !messages,
        "--messages lists the messages of a raw capture: use it with --format xbus"
    );
    let forced = format.map(|f| match f {
        Format::Mvnx => "mvnx",
        _ => "opengo-txt",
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

/// The file's format, sniffed from its first bytes (not its name).
fn sniff(path: &Path) -> Result<&'static str> {
    let mut head = vec![0; 4096];
    let n = File::open(path)?.read(&mut head)?;
    let head = String::from_utf8_lossy(&head[..n]);
    let first = head
        .lines()
        .next()
        .unwrap_or("")
        .trim_start_matches('\u{feff}');
    Ok(if head.contains("<mvnx") {
        "mvnx"
    } else if first.starts_with('#') {
        "opengo-txt"
    } else if first.trim() == "obj,start,stop" {
        "underpressure-sync-csv"
    } else if first.starts_with("Id,") {
        "underpressure-subjects-csv"
    } else {
        bail!(
            "unknown format: expected MVNX (XML with <mvnx>), an OpenGo text export (`#` header lines), sync.csv or subjects.csv"
        )
    })
}

/// Summarises as `kind` where given, else as the sniffed format.
pub fn summarise(path: &Path, kind: Option<&'static str>) -> Result<Value> {
    let kind = match kind {
        Some(k) => k,
        None => sniff(path)?,
    };
    Ok(match kind {
        "mvnx" => mvnx(path)?,
        "opengo-txt" => opengo(path)?,
        "underpressure-sync-csv" => {
            let s = read_sync(path)?;
            let span = |s: underfoot_drivers::underpressure::Span| json!({"start": s.start, "stop": s.stop});
            json!({
                "format": "underpressure-sync-csv",
                "mocap": span(s.mocap), "left_insole": span(s.left_insole), "right_insole": span(s.right_insole),
                "frames": s.output_frames(240.0, 100.0),
                "frame_rate_hz": 100.0,
            })
        }
        _ => {
            let subjects = read_subjects(path)?;
            json!({
                "format": "underpressure-subjects-csv",
                "subjects": subjects.iter().map(|s| json!({
                    "id": s.id, "sex": s.sex.code(), "age_years": s.age_years, "height_cm": s.height_cm,
                    "shoe_length_cm": s.shoe_length_cm, "arm_span_cm": s.arm_span_cm, "weight_kg": s.weight_kg,
                    "insole_size": s.insole_size,
                })).collect::<Vec<_>>(),
            })
        }
    })
}

fn mvnx(path: &Path) -> Result<Value> {
    let mut reader = MvnxReader::open(path)?;
    let mut frames = 0usize;
    let mut nan_values = 0usize;
    let mut first_ms = None;
    let mut last_ms = 0.0;
    let mut elements: Vec<&'static str> = Vec::new();
    for frame in &mut reader {
        let frame = frame?;
        if frames == 0 {
            elements = frame.elements.iter().map(|(e, _)| e.tag()).collect();
        }
        frames += 1;
        first_ms.get_or_insert(frame.time_ms);
        last_ms = frame.time_ms;
        nan_values += frame
            .elements
            .iter()
            .flat_map(|(_, v)| v)
            .filter(|v| v.is_nan())
            .count();
    }
    let h = reader.header();
    let rate = h.frame_rate_hz;
    Ok(json!({
        "format": "mvnx",
        "version": h.version,
        "mvn_version": h.mvn_version,
        "frame_rate_hz": rate,
        "frames": frames,
        "duration_s": if rate > 0.0 { frames as f64 / rate } else { 0.0 },
        "first_time_s": first_ms.map(|t| t / 1000.0),
        "last_time_s": first_ms.map(|_| last_ms / 1000.0),
        "segments": h.segments.iter().map(|s| s.label.clone()).collect::<Vec<_>>(),
        "sensors": h.sensors,
        "joints": h.joints.iter().map(|j| j.label.clone()).collect::<Vec<_>>(),
        "calibration_frames": reader.calibration().iter().map(|f| f.frame_type.as_str().to_string()).collect::<Vec<_>>(),
        "elements": elements,
        "full_body": h.body_columns().is_ok(),
        "missing_values": nan_values,
    }))
}

fn opengo(path: &Path) -> Result<Value> {
    let e = read_opengo(path)?;
    let h = &e.header;
    let rate = e.frame_rate_hz();
    let per_side =
        |f: &dyn Fn(Side) -> Value| json!({"left": f(Side::Left), "right": f(Side::Right)});
    let duration = match (e.time_s.first(), e.time_s.last(), rate) {
        (Some(a), Some(b), Some(r)) => b - a + 1.0 / r,
        _ => 0.0,
    };
    Ok(json!({
        "format": "opengo-txt",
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
