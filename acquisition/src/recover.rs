//! Finalising takes a crash left open: each log is rewritten up to its last
//! whole chunk with a summary, and the manifest says what was kept.
//!
//! A take is recovered at most once and never while it is live: each take is
//! worked on under its lock (`<take>.mcap.lock`, see [`crate::lock`]), which
//! a running recorder holds for the whole take, and the manifest is read
//! again once the lock is held, so that what another process finished in
//! the meantime is seen. What a crash left halfway (a `.recovering` copy, an
//! `.interrupted` original with a manifest still saying `recording`, a log
//! shorter than the `.interrupted` file beside it) is resolved to the fuller
//! file, and the report says what was done.

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use chrono::{DateTime, SecondsFormat, Utc};
use serde::Serialize;

use crate::config::Compression;
use crate::error::AcqError;
use crate::lock::{self, TakeLock, read_manifest, update_manifest};
use crate::manifest::{Manifest, TakeEntry, TakeStatus};
use crate::rawlog::{
    Recovery, ScanSummary, count_topics, interrupted_path, partial_path, recover, recovering_path,
    rewrite, sync_dir_of,
};

/// What one `recover` did, take by take.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RecoverReport {
    pub recovered: Vec<RecoveredTake>,
    /// Takes left as they were, each with why.
    pub skipped: Vec<SkippedTake>,
}

#[derive(Clone, Debug, Serialize)]
pub struct RecoveredTake {
    pub take: String,
    pub recovery: Recovery,
    /// What an earlier, unfinished recovery (or an older recorder) had left
    /// and what was done about it, one sentence each.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub resolved: Vec<String>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SkipReason {
    /// A recorder (or another `recover`) holds the take's lock.
    Locked,
    /// Recovered before: recovering again would rewrite the copy and lose
    /// the original.
    AlreadyRecovered,
    /// Finished by its recorder.
    Complete,
}

#[derive(Clone, Debug, Serialize)]
pub struct SkippedTake {
    pub take: String,
    pub reason: SkipReason,
    /// The sentence the command prints.
    pub message: String,
}

/// Recovers every take a crash left open (marked `recording`, or with what
/// an interrupted recovery left beside it), or only `take`, whatever its
/// state. A take being recorded is skipped and not touched.
pub fn recover_session(dir: &Path, take: Option<&str>) -> Result<RecoverReport, AcqError> {
    // Loaded plainly first, so that a folder with no session names
    // `session.json` rather than the lock file beside it.
    Manifest::load(dir)?;
    let manifest = read_manifest(dir)?;
    let names: Vec<String> = match take {
        Some(n) => {
            if manifest.take(n).is_none() {
                return Err(AcqError::Other(format!(
                    "take `{n}` is not in {}",
                    Manifest::path(dir).display()
                )));
            }
            vec![n.to_string()]
        }
        None => manifest
            .takes
            .iter()
            .filter(|t| needs_looking_at(dir, t))
            .map(|t| t.name.clone())
            .collect(),
    };
    let mut report = RecoverReport::default();
    for name in names {
        match recover_take(dir, &name, take.is_some())? {
            Done::Recovered(r) => report.recovered.push(*r),
            Done::Skipped(s) => report.skipped.push(s),
            Done::Nothing => {}
        }
    }
    Ok(report)
}

/// Whether a take may need `recover` when no take is named: cheap checks
/// only (file names, the log's last bytes), since a session holds many
/// finished takes.
fn needs_looking_at(dir: &Path, t: &TakeEntry) -> bool {
    let path = dir.join(&t.file);
    let left_over = interrupted_path(&path).exists();
    match t.status {
        TakeStatus::Recording => true,
        _ if recovering_path(&path).exists() => true,
        TakeStatus::Recovered => left_over && !ends_with_magic(&path),
        TakeStatus::Complete | TakeStatus::Failed => left_over,
    }
}

/// True when the file ends with the MCAP magic (a finished log), read from
/// its last 8 bytes.
fn ends_with_magic(path: &Path) -> bool {
    let check = || -> std::io::Result<bool> {
        let mut f = File::open(path)?;
        let len = f.metadata()?.len();
        if len < 16 {
            return Ok(false);
        }
        f.seek(SeekFrom::Start(len - 8))?;
        let mut tail = [0u8; 8];
        f.read_exact(&mut tail)?;
        Ok(tail == *mcap::MAGIC)
    };
    check().unwrap_or(false)
}

enum Done {
    Recovered(Box<RecoveredTake>),
    Skipped(SkippedTake),
    Nothing,
}

fn skipped(take: &str, reason: SkipReason, message: String) -> Done {
    Done::Skipped(SkippedTake {
        take: take.to_string(),
        reason,
        message,
    })
}

/// Recovers (or resolves, or skips) one take under its lock. `named`: the
/// operator asked for this take, so even a take with nothing to do is
/// reported.
fn recover_take(dir: &Path, name: &str, named: bool) -> Result<Done, AcqError> {
    let Some(first) = read_manifest(dir)?.take(name).cloned() else {
        return Ok(Done::Nothing);
    };
    let path = dir.join(&first.file);
    let _lock = match TakeLock::try_acquire(name, &path, &lock::holder("recover")) {
        Ok(l) => l,
        Err(AcqError::TakeLocked { holder, .. }) => {
            let message = match holder {
                Some(h) if h.starts_with("recorder") => {
                    format!("being recorded (locked by a running {h}): not touched")
                }
                Some(h) => format!("being recovered (locked by {h}): not touched"),
                None => "locked by another process (a recorder or a recover): not touched".into(),
            };
            return Ok(skipped(name, SkipReason::Locked, message));
        }
        Err(e) => return Err(e),
    };
    // Whatever held the lock before may have finished the take meanwhile.
    let Some(entry) = read_manifest(dir)?.take(name).cloned() else {
        return Ok(Done::Nothing);
    };
    let path = dir.join(&entry.file);
    let original = interrupted_path(&path);
    let tmp = recovering_path(&path);
    let mut resolved = Vec::new();
    if tmp.exists() {
        // Written before anything was renamed: the files it came from are
        // still there, so it is only a partial copy.
        fs::remove_file(&tmp).map_err(|e| AcqError::io(&tmp, e))?;
        resolved.push(format!(
            "removed {}, a copy an earlier recovery did not finish",
            tmp.display()
        ));
    }
    if original.exists() {
        return resolve(dir, &entry, &path, &original, named, resolved);
    }
    let tell = named || !resolved.is_empty();
    let nothing = |reason, message: String| {
        if tell {
            Ok(skipped(name, reason, message))
        } else {
            Ok(Done::Nothing)
        }
    };
    match entry.status {
        TakeStatus::Complete => nothing(
            SkipReason::Complete,
            "finished by its recorder: nothing to recover".into(),
        ),
        TakeStatus::Recovered => nothing(
            SkipReason::AlreadyRecovered,
            format!(
                "already recovered ({}): not recovered again",
                path.display()
            ),
        ),
        TakeStatus::Recording | TakeStatus::Failed => {
            let (scan, per_topic) = count_topics(&path)?;
            let recovery = if scan.complete {
                // The recorder finished its file but died before saving
                // the manifest: there is nothing to rewrite.
                resolved.push(format!(
                    "{} was already finished; only the manifest was updated",
                    path.display()
                ));
                Recovery {
                    file: path.clone(),
                    original: None,
                    scan,
                    per_topic,
                }
            } else {
                recover(&path, Compression::Zstd)?
            };
            done(dir, name, recovery, resolved, true)
        }
    }
}

/// A take with an `.interrupted` file beside its log: the fuller of the two
/// becomes (or stays) the take's log, finished, and the manifest says so.
fn resolve(
    dir: &Path,
    entry: &TakeEntry,
    path: &Path,
    original: &Path,
    named: bool,
    mut resolved: Vec<String>,
) -> Result<Done, AcqError> {
    let name = entry.name.as_str();
    let (kept, kept_topics) = count_topics(original)?;
    // A log that is missing or unreadable holds nothing to keep.
    let log = if path.exists() {
        count_topics(path).ok()
    } else {
        None
    };
    match log {
        Some((scan, per_topic)) if scan.complete && scan.messages >= kept.messages => {
            // The normal state after a recovery: the log is the finished
            // copy of everything readable in the original.
            match entry.status {
                TakeStatus::Recording | TakeStatus::Failed => {
                    resolved.push(format!(
                        "{} was already recovered from {} ({} messages) but the manifest still said `{}`: it now says `recovered`",
                        path.display(),
                        original.display(),
                        scan.messages,
                        entry.status
                    ));
                    recovered_from(dir, name, path, original, (scan, per_topic), resolved)
                }
                status if named || !resolved.is_empty() => {
                    let reason = if status == TakeStatus::Complete {
                        SkipReason::Complete
                    } else {
                        SkipReason::AlreadyRecovered
                    };
                    Ok(skipped(
                        name,
                        reason,
                        format!(
                            "already {}: {} holds {} messages, {} no more: not recovered again",
                            status,
                            path.display(),
                            scan.messages,
                            original.display()
                        ),
                    ))
                }
                _ => Ok(Done::Nothing),
            }
        }
        log if kept.complete => {
            // A finished file under the `.interrupted` name holding more
            // than the log: a recorder finished it after an older `recover`
            // had replaced the log under it. It becomes the log again.
            let partial = partial_path(path);
            let shorter = match &log {
                Some((s, _)) => format!("only {} messages", s.messages),
                None => "nothing readable".into(),
            };
            if path.exists() {
                if partial.exists() {
                    return Err(AcqError::Other(format!(
                        "{} holds more than {} but {} is in the way: move it away and run recover again",
                        original.display(),
                        path.display(),
                        partial.display()
                    )));
                }
                fs::rename(path, &partial).map_err(|e| AcqError::io(path, e))?;
                sync_dir_of(path)?;
            }
            fs::rename(original, path).map_err(|e| AcqError::io(original, e))?;
            sync_dir_of(path)?;
            resolved.push(format!(
                "{} is finished and holds {} messages, {} {shorter}: it is the take's log again{}",
                original.display(),
                kept.messages,
                path.display(),
                if log.is_some() {
                    format!(" (the shorter copy is kept as {})", partial.display())
                } else {
                    String::new()
                }
            ));
            let recovery = Recovery {
                file: path.to_path_buf(),
                original: None,
                scan: kept,
                per_topic: kept_topics,
            };
            // A take its recorder finished stays `complete`.
            let recovered = entry.status != TakeStatus::Complete;
            done(dir, name, recovery, resolved, recovered)
        }
        log => {
            // The original is torn and the log holds less (a crash between
            // the two renames of a recovery without hard links leaves no
            // log at all): recover from the original again.
            let what = match &log {
                None if path.exists() => "is not a readable log".to_string(),
                None => "is missing".to_string(),
                Some((s, _)) if !s.complete => {
                    format!("is not finished ({} messages)", s.messages)
                }
                Some((s, _)) => format!("holds only {} messages", s.messages),
            };
            let tmp = recovering_path(path);
            let (scan, per_topic) = rewrite(original, &tmp, Compression::Zstd)?;
            fs::rename(&tmp, path).map_err(|e| AcqError::io(path, e))?;
            sync_dir_of(path)?;
            resolved.push(format!(
                "{} {what}: recovered again from {} ({} messages)",
                path.display(),
                original.display(),
                scan.messages
            ));
            recovered_from(dir, name, path, original, (scan, per_topic), resolved)
        }
    }
}

/// The take's log `path` is the finished copy of `original`, holding the
/// messages `scan` and `per_topic` count: the take is recovered.
fn recovered_from(
    dir: &Path,
    name: &str,
    path: &Path,
    original: &Path,
    (scan, per_topic): (ScanSummary, BTreeMap<String, u64>),
    resolved: Vec<String>,
) -> Result<Done, AcqError> {
    let recovery = Recovery {
        file: path.to_path_buf(),
        original: Some(original.to_path_buf()),
        scan,
        per_topic,
    };
    done(dir, name, recovery, resolved, true)
}

/// Writes what was kept into the take's entry (`recovered`: its status
/// becomes `recovered`, else it keeps its own), under the manifest lock.
/// Records `recovery` in the manifest (see [`mark_recovered`]) and reports it.
fn done(
    dir: &Path,
    name: &str,
    recovery: Recovery,
    resolved: Vec<String>,
    recovered: bool,
) -> Result<Done, AcqError> {
    mark_recovered(dir, name, &recovery, recovered)?;
    Ok(Done::Recovered(Box::new(RecoveredTake {
        take: name.to_string(),
        recovery,
        resolved,
    })))
}

fn mark_recovered(dir: &Path, name: &str, r: &Recovery, recovered: bool) -> Result<(), AcqError> {
    let note = format!(
        "recovered: kept {} messages in {} chunks, {} of {} bytes readable ({})",
        r.scan.messages,
        r.scan.chunks,
        r.scan.readable_bytes,
        r.scan.file_bytes,
        r.scan
            .stopped_by
            .as_deref()
            .unwrap_or("the file ended cleanly"),
    );
    let missing = || Manifest::new(serde_json::Value::Null, String::new());
    update_manifest(dir, missing, |m| {
        let Some(t) = m.take_mut(name) else {
            return Err(AcqError::Manifest {
                path: Manifest::path(dir),
                what: format!("take `{name}` left the manifest during its recovery"),
            });
        };
        if recovered {
            t.status = TakeStatus::Recovered;
            if let Some(ns) = r.scan.last_log_time_ns {
                let at = DateTime::<Utc>::from_timestamp_nanos(ns as i64);
                t.stop_utc = Some(at.to_rfc3339_opts(SecondsFormat::Millis, true));
            }
        }
        for d in &mut t.devices {
            d.raw_records = r
                .per_topic
                .get(&format!("{}/raw", d.name))
                .copied()
                .unwrap_or(0);
        }
        t.notes.push(note);
        Ok(())
    })?;
    Ok(())
}

/// What `underfoot recover` prints of a report on the session folder
/// `session`: each take skipped and why, each take recovered with what was
/// kept and resolved and its messages per topic, a line each.
pub struct RecoverLines<'a> {
    pub session: &'a Path,
    pub report: &'a RecoverReport,
}

impl std::fmt::Display for RecoverLines<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let done = self.report;
        if done.recovered.is_empty() && done.skipped.is_empty() {
            writeln!(f, "{}: no interrupted take", self.session.display())?;
        }
        for s in &done.skipped {
            writeln!(f, "take {}: {}", s.take, s.message)?;
        }
        for t in &done.recovered {
            let s = &t.recovery.scan;
            let original = match &t.recovery.original {
                Some(o) => format!("; the original is {}", o.display()),
                None => String::new(),
            };
            writeln!(
                f,
                "take {}: kept {} messages in {} chunks ({} of {} bytes readable){original}",
                t.take, s.messages, s.chunks, s.readable_bytes, s.file_bytes,
            )?;
            for r in &t.resolved {
                writeln!(f, "  {r}")?;
            }
            for (topic, n) in &t.recovery.per_topic {
                writeln!(f, "  {topic}: {n}")?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod text_tests {
    use super::*;

    #[test]
    fn nothing_to_recover_is_said_once() {
        let report = RecoverReport::default();
        let lines = RecoverLines {
            session: Path::new("day1"),
            report: &report,
        };
        assert_eq!(lines.to_string(), "day1: no interrupted take\n");
    }

    #[test]
    fn a_recovered_take_says_what_it_kept_and_where_the_original_is() {
        let report = RecoverReport {
            recovered: vec![RecoveredTake {
                take: "walk".into(),
                recovery: Recovery {
                    file: "day1/walk.mcap".into(),
                    original: Some("day1/walk.mcap.interrupted".into()),
                    scan: ScanSummary {
                        file_bytes: 5000,
                        readable_bytes: 4096,
                        chunks: 3,
                        messages: 120,
                        ..ScanSummary::default()
                    },
                    per_topic: BTreeMap::from([("suit".to_string(), 100), ("insoles".into(), 20)]),
                },
                resolved: vec!["a .recovering copy was removed".into()],
            }],
            skipped: vec![SkippedTake {
                take: "run".into(),
                reason: SkipReason::Complete,
                message: "complete, nothing to recover".into(),
            }],
        };
        let lines = RecoverLines {
            session: Path::new("day1"),
            report: &report,
        };
        assert_eq!(
            lines.to_string(),
            "take run: complete, nothing to recover\n\
             take walk: kept 120 messages in 3 chunks (4096 of 5000 bytes readable); the original is day1/walk.mcap.interrupted\n\
             \x20 a .recovering copy was removed\n\
             \x20 insoles: 20\n\
             \x20 suit: 100\n"
        );
    }
}
