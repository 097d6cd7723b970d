//! Finalising takes a crash left open: each log is rewritten up to its last
//! whole chunk with a summary, and the manifest says what was kept.

use std::path::Path;

use chrono::{DateTime, SecondsFormat, Utc};
use serde::Serialize;

use crate::config::Compression;
use crate::error::AcqError;
use crate::manifest::{Manifest, TakeStatus};
use crate::rawlog::{Recovery, recover};

#[derive(Clone, Debug, Serialize)]
pub struct RecoveredTake {
    pub take: String,
    pub recovery: Recovery,
}

/// Recovers every take still marked `recording` (or only `take`).
pub fn recover_session(dir: &Path, take: Option<&str>) -> Result<Vec<RecoveredTake>, AcqError> {
    let mut manifest = Manifest::load(dir)?;
    let names: Vec<String> = manifest
        .takes
        .iter()
        .filter(|t| match take {
            Some(n) => t.name == n,
            None => t.status == TakeStatus::Recording,
        })
        .map(|t| t.name.clone())
        .collect();
    if let Some(n) = take
        && names.is_empty()
    {
        return Err(AcqError::Other(format!(
            "take `{n}` is not in {}",
            Manifest::path(dir).display()
        )));
    }
    let mut out = Vec::new();
    for name in names {
        let entry = manifest.take(&name).cloned().expect("listed above");
        if entry.status == TakeStatus::Complete {
            return Err(AcqError::Other(format!(
                "take `{name}` is complete: nothing to recover"
            )));
        }
        let path = dir.join(&entry.file);
        let r = recover(&path, Compression::Zstd)?;
        let t = manifest.take_mut(&name).expect("listed above");
        t.status = TakeStatus::Recovered;
        if let Some(ns) = r.scan.last_log_time_ns {
            let at = DateTime::<Utc>::from_timestamp_nanos(ns as i64);
            t.stop_utc = Some(at.to_rfc3339_opts(SecondsFormat::Millis, true));
        }
        for d in &mut t.devices {
            d.raw_records = r
                .per_topic
                .get(&format!("{}/raw", d.name))
                .copied()
                .unwrap_or(0);
        }
        t.notes.push(format!(
            "recovered: kept {} messages in {} chunks, {} of {} bytes readable ({})",
            r.scan.messages,
            r.scan.chunks,
            r.scan.readable_bytes,
            r.scan.file_bytes,
            r.scan
                .stopped_by
                .as_deref()
                .unwrap_or("the file ended cleanly"),
        ));
        manifest.save(dir)?;
        out.push(RecoveredTake {
            take: name,
            recovery: r,
        });
    }
    Ok(out)
}
