//! `underfoot inspect`: what a file is and what it holds.

use std::path::Path;

use anyhow::{Context, Result};
use serde_json::Value;
use underfoot_drivers::format::FileFormat;
use underfoot_drivers::summary::FileSummary;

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
    let summary = FileSummary::read(path, forced)
        .with_context(|| format!("cannot inspect {}", path.display()))?;
    if as_json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        print_text(&written::json(&summary));
    }
    Ok(())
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
