//! The session manifest `<dir>/session.json`: every take, its devices, their
//! counters and gaps. Rewritten atomically (a temporary file, fsync, rename)
//! after every state change, so a crash leaves the last state whole.

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::{SessionConfig, SubjectConfig};
use crate::error::AcqError;

pub const MANIFEST_FILE: &str = "session.json";

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// `underfoot-session/1`.
    pub format: String,
    /// The `[subject]` of the config the session was first opened with.
    /// Each take records its own ([`TakeEntry::subject`]); this one is only
    /// the fallback for takes of manifests written before that.
    pub subject: serde_json::Value,
    /// The config the session ran with, as TOML text, for provenance.
    pub config: String,
    pub takes: Vec<TakeEntry>,
    /// Free notes (the operator's, and the recorder's warnings).
    #[serde(default)]
    pub notes: Vec<String>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TakeStatus {
    Recording,
    Complete,
    Recovered,
    /// Stopped by an error (a full disk); the file holds what was flushed.
    Failed,
}

/// As `session.json` spells it.
impl std::fmt::Display for TakeStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            TakeStatus::Recording => "recording",
            TakeStatus::Complete => "complete",
            TakeStatus::Recovered => "recovered",
            TakeStatus::Failed => "failed",
        })
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TakeEntry {
    pub name: String,
    /// The take's raw log, relative to the session folder.
    pub file: String,
    /// RFC 3339 UTC.
    pub start_utc: String,
    pub stop_utc: Option<String>,
    pub status: TakeStatus,
    /// The `[subject]` as configured when the take started: a config changed
    /// between takes applies to the next take, not to those recorded. `None`
    /// in manifests written before subjects were recorded per take (the
    /// export then reads the take log's metadata, else the session's
    /// `subject`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub subject: Option<SubjectConfig>,
    pub devices: Vec<DeviceEntry>,
    /// Sync jumps the recorder saw live, per device.
    #[serde(default)]
    pub jumps: Vec<JumpSeen>,
    /// Why a take failed, what recovery kept, the operator's remarks.
    #[serde(default)]
    pub notes: Vec<String>,
}

impl TakeEntry {
    /// The entry of a take starting at `start_utc` (RFC 3339) with the
    /// config's subject and devices, each device listed from the start, so
    /// that a take killed before its first manifest refresh still names its
    /// devices and its subject.
    pub fn recording(
        name: &str,
        file: String,
        start_utc: String,
        config: &SessionConfig,
    ) -> TakeEntry {
        TakeEntry {
            name: name.to_string(),
            file,
            start_utc,
            stop_utc: None,
            status: TakeStatus::Recording,
            subject: Some(config.subject.clone()),
            devices: config
                .devices
                .iter()
                .map(|d| DeviceEntry::new(&d.name, d.kind.as_str()))
                .collect(),
            jumps: Vec::new(),
            notes: Vec::new(),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DeviceEntry {
    pub name: String,
    pub kind: String,
    /// Samples received (messages for MVN, datagrams for OpenGo, frames for Xbus, notifications for BLE).
    pub received: u64,
    pub lost: u64,
    pub malformed: u64,
    #[serde(default)]
    pub out_of_order: u64,
    #[serde(default)]
    pub duplicated: u64,
    /// Raw records in the take's log.
    #[serde(default)]
    pub raw_records: u64,
    pub gaps: Vec<Gap>,
}

impl DeviceEntry {
    /// A device before its first sample.
    pub fn new(name: &str, kind: &str) -> DeviceEntry {
        DeviceEntry {
            name: name.to_string(),
            kind: kind.to_string(),
            received: 0,
            lost: 0,
            malformed: 0,
            out_of_order: 0,
            duplicated: 0,
            raw_records: 0,
            gaps: Vec::new(),
        }
    }
}

/// A stretch with no data from a device, seconds since the take's start
/// (host clock); `stop_s` is `None` while it lasts.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gap {
    pub start_s: f64,
    pub stop_s: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JumpSeen {
    pub device: String,
    /// Seconds since the take's start, host clock.
    pub takeoff_s: f64,
    pub landing_s: f64,
}

impl Manifest {
    pub fn new(subject: serde_json::Value, config: String) -> Manifest {
        Manifest {
            format: "underfoot-session/1".into(),
            subject,
            config,
            takes: Vec::new(),
            notes: Vec::new(),
        }
    }

    pub fn path(dir: &Path) -> PathBuf {
        dir.join(MANIFEST_FILE)
    }

    pub fn load(dir: &Path) -> Result<Manifest, AcqError> {
        let path = Manifest::path(dir);
        let text = fs::read_to_string(&path).map_err(|e| AcqError::io(&path, e))?;
        serde_json::from_str(&text).map_err(|e| AcqError::Manifest {
            path,
            what: format!("expected an underfoot session manifest: {e}"),
        })
    }

    /// Loads the manifest of `dir`, or starts one.
    pub fn load_or_new(
        dir: &Path,
        subject: serde_json::Value,
        config: String,
    ) -> Result<Manifest, AcqError> {
        if Manifest::path(dir).exists() {
            Manifest::load(dir)
        } else {
            Ok(Manifest::new(subject, config))
        }
    }

    pub fn take(&self, name: &str) -> Option<&TakeEntry> {
        self.takes.iter().find(|t| t.name == name)
    }

    pub fn take_mut(&mut self, name: &str) -> Option<&mut TakeEntry> {
        self.takes.iter_mut().find(|t| t.name == name)
    }

    /// Writes `session.json` atomically: never half a manifest on disk.
    pub fn save(&self, dir: &Path) -> Result<(), AcqError> {
        let path = Manifest::path(dir);
        let tmp = dir.join(format!(".{MANIFEST_FILE}.tmp"));
        let mut text = serde_json::to_vec_pretty(self).map_err(|e| AcqError::Manifest {
            path: path.clone(),
            what: e.to_string(),
        })?;
        text.push(b'\n');
        let write = || -> std::io::Result<()> {
            let mut f = File::create(&tmp)?;
            f.write_all(&text)?;
            f.sync_all()?;
            drop(f);
            fs::rename(&tmp, &path)?;
            // The rename itself is durable once the folder is synced.
            File::open(dir)?.sync_all()
        };
        write().map_err(|e| AcqError::io(&path, e))
    }
}

/// A take name usable as a file name: letters, digits, `-`, `_` and `.`.
pub fn check_take_name(name: &str) -> Result<(), AcqError> {
    let ok = !name.is_empty()
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if ok {
        Ok(())
    } else {
        Err(AcqError::TakeName {
            name: name.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saves_atomically_and_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let mut m = Manifest::new(serde_json::json!({"id": "S1"}), "x = 1".into());
        m.takes.push(TakeEntry {
            name: "walk_1".into(),
            file: "walk_1.mcap".into(),
            start_utc: "2026-12-15T10:00:00Z".into(),
            stop_utc: None,
            status: TakeStatus::Recording,
            subject: None,
            devices: vec![DeviceEntry {
                name: "suit".into(),
                kind: "mvn".into(),
                received: 10,
                lost: 1,
                malformed: 0,
                out_of_order: 0,
                duplicated: 0,
                raw_records: 12,
                gaps: vec![Gap {
                    start_s: 1.5,
                    stop_s: Some(3.5),
                }],
            }],
            jumps: Vec::new(),
            notes: Vec::new(),
        });
        m.save(dir.path()).unwrap();
        assert!(!dir.path().join(".session.json.tmp").exists());
        let back = Manifest::load(dir.path()).unwrap();
        assert_eq!(back, m);
        let v: serde_json::Value =
            serde_json::from_slice(&fs::read(dir.path().join("session.json")).unwrap()).unwrap();
        assert_eq!(v["takes"][0]["status"], "recording");
        assert_eq!(v["takes"][0]["devices"][0]["gaps"][0]["start_s"], 1.5);
    }

    #[test]
    fn take_names_must_be_file_names() {
        assert!(check_take_name("walk_1").is_ok());
        for bad in ["", "../x", "a b", ".hidden"] {
            assert!(check_take_name(bad).is_err(), "{bad}");
        }
    }
}
