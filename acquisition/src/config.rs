//! The session config (TOML): who is recorded, with which devices, where to.
//!
//! The minimal form of the issue works as written; every further key has a
//! default. Paths are relative to the config file's folder.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::{Deserialize, Serialize};
use underfoot_drivers::subject::{Sex, Subject};

use crate::error::AcqError;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionConfig {
    pub subject: SubjectConfig,
    pub output: OutputConfig,
    #[serde(rename = "device", default)]
    pub devices: Vec<DeviceConfig>,
    #[serde(default)]
    pub operator: OperatorConfig,
}

/// The subject, as `subjects.csv` needs it. Sex, age and arm span are only
/// metadata: a take records and exports without them (empty cells of
/// `subjects.csv`, which `build` accepts with a warning).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SubjectConfig {
    pub id: String,
    /// Body weight with the suit and insoles on, kg (the vGRF normalisation).
    pub weight_kg: f32,
    pub height_m: f32,
    pub shoe_length_cm: f32,
    /// Moticon insole size (1..=8).
    pub insole_size: u8,
    /// "F" or "M".
    #[serde(default)]
    pub sex: Option<String>,
    #[serde(default)]
    pub age_years: Option<u32>,
    #[serde(default)]
    pub arm_span_cm: Option<f32>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Compression {
    #[default]
    Zstd,
    Lz4,
    None,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputConfig {
    /// Session folder, relative to the config file's folder.
    pub dir: PathBuf,
    /// Chunks are closed and the file fsynced this often, ms: what a crash can lose.
    #[serde(default = "default_flush_ms")]
    pub flush_ms: u64,
    #[serde(default)]
    pub compression: Compression,
    /// Target uncompressed chunk size, bytes (a chunk also closes at each flush).
    #[serde(default = "default_chunk_bytes")]
    pub chunk_bytes: u64,
}

fn default_flush_ms() -> u64 {
    250
}

fn default_chunk_bytes() -> u64 {
    4 << 20
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum DeviceKind {
    #[default]
    Mvn,
    OpenGo,
    Xbus,
    Ble,
}

impl DeviceKind {
    pub fn as_str(self) -> &'static str {
        match self {
            DeviceKind::Mvn => "mvn",
            DeviceKind::OpenGo => "opengo",
            DeviceKind::Xbus => "xbus",
            DeviceKind::Ble => "ble",
        }
    }

    pub fn is_insole(self) -> bool {
        matches!(self, DeviceKind::OpenGo | DeviceKind::Ble)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum NetTransport {
    #[default]
    Udp,
    Tcp,
}

/// One device. Which keys apply depends on `kind`; a key that the kind does
/// not use is an error, so that a typo is never silently ignored.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeviceConfig {
    pub name: String,
    pub kind: DeviceKind,
    /// mvn: udp or tcp.
    #[serde(default)]
    pub transport: Option<NetTransport>,
    /// mvn, opengo: the local port to listen on.
    #[serde(default)]
    pub port: Option<u16>,
    /// mvn, opengo: the local address to bind (all interfaces by default).
    #[serde(default)]
    pub address: Option<IpAddr>,
    /// opengo: the datagram layout (`time,left.pressure.1,...`; all 51 values by default).
    #[serde(default)]
    pub layout: Option<String>,
    /// opengo, ble: the insoles' sample rate, Hz (100 by default).
    #[serde(default)]
    pub rate_hz: Option<f64>,
    /// xbus: the serial port, e.g. /dev/ttyUSB0.
    #[serde(default)]
    pub path: Option<String>,
    /// xbus: baud rate (115200 by default).
    #[serde(default)]
    pub baud: Option<u32>,
    /// ble: the advertised name to connect to.
    #[serde(default)]
    pub ble_name: Option<String>,
    /// ble: the service UUID to scan for (ours by default).
    #[serde(default)]
    pub ble_service: Option<String>,
    /// Silence longer than this is a stall, ms (500 by default: reported within 1 s).
    #[serde(default)]
    pub stall_ms: Option<u64>,
}

impl DeviceConfig {
    pub fn transport(&self) -> NetTransport {
        self.transport.unwrap_or_default()
    }

    /// The address a network device listens on.
    pub fn listen_addr(&self) -> Option<SocketAddr> {
        let ip = self.address.unwrap_or(IpAddr::V4(Ipv4Addr::UNSPECIFIED));
        self.port.map(|p| SocketAddr::new(ip, p))
    }

    pub fn rate_hz(&self) -> f64 {
        self.rate_hz.unwrap_or(100.0)
    }

    pub fn baud(&self) -> u32 {
        self.baud.unwrap_or(115_200)
    }

    pub fn stall(&self) -> Duration {
        Duration::from_millis(self.stall_ms.unwrap_or(500))
    }

    fn check(&self) -> Result<(), String> {
        let bad = |key: &str| {
            Err(format!(
                "device `{}` ({}): `{key}` does not apply to this kind",
                self.name,
                self.kind.as_str()
            ))
        };
        let need = |key: &str| {
            Err(format!(
                "device `{}` ({}): `{key}` is required",
                self.name,
                self.kind.as_str()
            ))
        };
        if self.name.is_empty() || self.name.contains(['/', '\\']) || self.name.starts_with('.') {
            return Err(format!(
                "device name `{}`: expected a non-empty name without `/` (it names MCAP topics)",
                self.name
            ));
        }
        let net = matches!(self.kind, DeviceKind::Mvn | DeviceKind::OpenGo);
        if net && self.port.is_none() {
            return need("port");
        }
        if !net && self.port.is_some() {
            return bad("port");
        }
        if !net && self.address.is_some() {
            return bad("address");
        }
        if self.kind != DeviceKind::Mvn && self.transport.is_some() {
            return bad("transport");
        }
        if self.kind != DeviceKind::OpenGo && self.layout.is_some() {
            return bad("layout");
        }
        if !self.kind.is_insole() && self.rate_hz.is_some() {
            return bad("rate_hz");
        }
        if let Some(r) = self.rate_hz
            && !(r.is_finite() && r > 0.0)
        {
            return Err(format!(
                "device `{}`: rate_hz must be a positive number of Hz, got {r}",
                self.name
            ));
        }
        if self.kind == DeviceKind::Xbus && self.path.is_none() {
            return need("path");
        }
        if self.kind != DeviceKind::Xbus && (self.path.is_some() || self.baud.is_some()) {
            return bad(if self.path.is_some() { "path" } else { "baud" });
        }
        if self.kind != DeviceKind::Ble && (self.ble_name.is_some() || self.ble_service.is_some()) {
            return bad(if self.ble_name.is_some() {
                "ble_name"
            } else {
                "ble_service"
            });
        }
        if let Some(s) = &self.ble_service
            && uuid::Uuid::parse_str(s).is_err()
        {
            return Err(format!(
                "device `{}`: ble_service `{s}` is not a UUID",
                self.name
            ));
        }
        if let Some(l) = &self.layout {
            underfoot_drivers::opengo::UdpLayout::parse(l)
                .map_err(|e| format!("device `{}`: layout: {e}", self.name))?;
        }
        Ok(())
    }
}

/// How a capture day runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorConfig {
    /// The operator's name, kept in the manifest.
    #[serde(default)]
    pub name: Option<String>,
    /// Ask for the sync jumps at the start and end of each take (session mode).
    #[serde(default = "yes")]
    pub prompt_jumps: bool,
    /// Longest wait for a confirmed jump before the operator is told, seconds.
    #[serde(default = "default_jump_wait_s")]
    pub jump_wait_s: f64,
}

fn yes() -> bool {
    true
}

fn default_jump_wait_s() -> f64 {
    15.0
}

impl Default for OperatorConfig {
    fn default() -> Self {
        OperatorConfig {
            name: None,
            prompt_jumps: true,
            jump_wait_s: default_jump_wait_s(),
        }
    }
}

impl SessionConfig {
    /// Parses and checks a config; `name` is for messages.
    pub fn parse(text: &str, name: &str) -> Result<SessionConfig, AcqError> {
        let cfg: SessionConfig = toml::from_str(text).map_err(|e| AcqError::Config {
            file: name.to_string(),
            what: e.to_string(),
        })?;
        cfg.check().map_err(|what| AcqError::Config {
            file: name.to_string(),
            what,
        })?;
        Ok(cfg)
    }

    /// Reads a config file; the output folder becomes absolute (relative to
    /// the file's folder).
    pub fn load(path: &Path) -> Result<SessionConfig, AcqError> {
        let text = std::fs::read_to_string(path).map_err(|e| AcqError::io(path, e))?;
        let mut cfg = SessionConfig::parse(&text, &path.display().to_string())?;
        if cfg.output.dir.is_relative() {
            let base = path.parent().unwrap_or(Path::new("."));
            cfg.output.dir = base.join(&cfg.output.dir);
        }
        Ok(cfg)
    }

    fn check(&self) -> Result<(), String> {
        let s = &self.subject;
        for (field, v) in [
            ("weight_kg", s.weight_kg),
            ("height_m", s.height_m),
            ("shoe_length_cm", s.shoe_length_cm),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "subject.{field} must be a positive number, got {v}"
                ));
            }
        }
        if s.height_m > 3.0 {
            return Err(format!(
                "subject.height_m is {} m: expected metres (e.g. 1.78), not centimetres",
                s.height_m
            ));
        }
        if let Some(sex) = &s.sex
            && Sex::from_code(sex).is_none()
        {
            return Err(format!(
                "subject.sex: expected \"F\" or \"M\", got \"{sex}\""
            ));
        }
        let wait = self.operator.jump_wait_s;
        if !(wait.is_finite() && (0.0..=3600.0).contains(&wait)) {
            return Err(format!(
                "operator.jump_wait_s must be a number of seconds from 0 to 3600, got {wait}"
            ));
        }
        if self.output.flush_ms == 0 {
            return Err("output.flush_ms must be at least 1".into());
        }
        if self.devices.is_empty() {
            return Err("no [[device]]: a take needs at least one device".into());
        }
        for (i, d) in self.devices.iter().enumerate() {
            d.check()?;
            if self.devices[..i].iter().any(|o| o.name == d.name) {
                return Err(format!("device name `{}` appears twice", d.name));
            }
        }
        for (i, d) in self.devices.iter().enumerate() {
            if let Some(a) = d.listen_addr()
                && self.devices[..i].iter().any(|o| {
                    o.listen_addr().map(|b| b.port()) == Some(a.port())
                        && (o.kind == DeviceKind::Mvn && o.transport() == NetTransport::Tcp)
                            == (d.kind == DeviceKind::Mvn && d.transport() == NetTransport::Tcp)
                })
            {
                return Err(format!(
                    "device `{}`: port {} is already used by another device",
                    d.name,
                    a.port()
                ));
            }
        }
        Ok(())
    }

    pub fn flush_period(&self) -> Duration {
        Duration::from_millis(self.output.flush_ms)
    }

    /// The subject for `subjects.csv`: what the minimal config leaves out
    /// (sex, age, arm span) is unknown, written as empty cells.
    pub fn subject(&self) -> Result<Subject, String> {
        self.subject.to_subject()
    }
}

impl SubjectConfig {
    /// The `[subject]` table of a `subjects.csv` row: the inverse of
    /// [`SubjectConfig::to_subject`] (a simulated subject's config).
    pub fn from_subject(s: &Subject) -> SubjectConfig {
        SubjectConfig {
            id: s.id.clone(),
            weight_kg: s.weight_kg,
            height_m: s.height_cm / 100.0,
            shoe_length_cm: s.shoe_length_cm,
            insole_size: s.insole_size,
            sex: s.sex.map(|x| x.code().to_string()),
            age_years: s.age_years,
            arm_span_cm: s.arm_span_cm,
        }
    }

    /// The `subjects.csv` row of this `[subject]` table (what the export of a
    /// take reads back from the manifest). Sex, age and arm span stay unknown
    /// where the table leaves them out; an error only for a value that is
    /// given and implausible (the config check refuses those already).
    pub fn to_subject(&self) -> Result<Subject, String> {
        let s = self;
        let sex =
            match s.sex.as_deref() {
                None => None,
                Some(code) => Some(Sex::from_code(code).ok_or_else(|| {
                    format!("subject.sex: expected \"F\" or \"M\", got \"{code}\"")
                })?),
            };
        let subject = Subject {
            id: s.id.clone(),
            sex,
            age_years: s.age_years,
            height_cm: s.height_m * 100.0,
            shoe_length_cm: s.shoe_length_cm,
            arm_span_cm: s.arm_span_cm,
            weight_kg: s.weight_kg,
            insole_size: s.insole_size,
        };
        subject.validate().map_err(|e| e.to_string())?;
        Ok(subject)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_subject_table_reads_back_as_the_subject_it_was_made_of() {
        let subject = Subject {
            id: "S7".into(),
            sex: Some(Sex::Male),
            age_years: Some(31),
            height_cm: 175.0,
            shoe_length_cm: 28.5,
            arm_span_cm: None,
            weight_kg: 80.5,
            insole_size: 6,
        };
        let table = SubjectConfig::from_subject(&subject);
        assert_eq!(table.height_m, 1.75);
        assert_eq!(table.sex.as_deref(), Some("M"));
        assert_eq!(table.to_subject().unwrap(), subject);
    }

    const MINIMAL: &str = r#"
[subject]
id = "S1"
weight_kg = 72.5
height_m = 1.78
shoe_length_cm = 27.0
insole_size = 7

[output]
dir = "sessions/2026-12-15"   # relative to the config file's folder
flush_ms = 250

[[device]]
name = "suit"
kind = "mvn"        # mvn | opengo | xbus | ble
transport = "udp"   # udp | tcp for mvn
port = 9763

[[device]]
name = "insoles"
kind = "opengo"
port = 8888
"#;

    #[test]
    fn the_minimal_form_parses_as_written() {
        let c = SessionConfig::parse(MINIMAL, "session.toml").unwrap();
        assert_eq!(c.subject.id, "S1");
        assert_eq!(c.subject.weight_kg, 72.5);
        assert_eq!(c.output.flush_ms, 250);
        assert_eq!(c.output.compression, Compression::Zstd);
        assert_eq!(c.devices.len(), 2);
        assert_eq!(c.devices[0].kind, DeviceKind::Mvn);
        assert_eq!(c.devices[0].transport(), NetTransport::Udp);
        assert_eq!(
            c.devices[0].listen_addr(),
            Some("0.0.0.0:9763".parse().unwrap())
        );
        assert_eq!(c.devices[1].kind, DeviceKind::OpenGo);
        assert_eq!(c.devices[1].rate_hz(), 100.0);
        assert!(c.operator.prompt_jumps);
        // The minimal form records and exports: what it leaves out is unknown.
        let s = c.subject().unwrap();
        assert_eq!((s.sex, s.age_years, s.arm_span_cm), (None, None, None));
        assert_eq!(s.missing_fields(), ["sex", "age_years", "arm_span_cm"]);
        assert_eq!(s.height_cm, 178.0);
    }

    #[test]
    fn the_output_folder_is_relative_to_the_config_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("session.toml");
        std::fs::write(&path, MINIMAL).unwrap();
        let c = SessionConfig::load(&path).unwrap();
        assert_eq!(c.output.dir, dir.path().join("sessions/2026-12-15"));
    }

    #[test]
    fn keys_that_do_not_apply_are_errors_naming_the_device() {
        let text = MINIMAL.replace("port = 8888", "port = 8888\npath = \"/dev/ttyUSB0\"");
        let e = SessionConfig::parse(&text, "s.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("insoles") && e.contains("path"), "{e}");
        let text = MINIMAL.replace("flush_ms = 250", "flush_ms = 250\nflush = 3");
        let e = SessionConfig::parse(&text, "s.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("s.toml") && e.contains("flush"), "{e}");
    }

    #[test]
    fn bad_values_are_named() {
        for (from, to, word) in [
            ("weight_kg = 72.5", "weight_kg = -3.0", "weight_kg"),
            ("height_m = 1.78", "height_m = 178.0", "centimetres"),
            ("port = 8888", "port = 9763", "already used"),
            ("name = \"insoles\"", "name = \"suit\"", "twice"),
            ("kind = \"opengo\"", "kind = \"kinect\"", "kinect"),
        ] {
            let e = SessionConfig::parse(&MINIMAL.replace(from, to), "s.toml")
                .unwrap_err()
                .to_string();
            assert!(e.contains(word), "{from} -> {to}: {e}");
        }
    }

    #[test]
    fn a_jump_wait_that_is_not_a_time_is_an_error() {
        // TOML has `nan` and `inf` literals; the session's stop must not wait
        // forever, nor for a wait that `Duration` cannot hold.
        for v in ["nan", "inf", "-1.0", "1e300"] {
            let text = format!("{MINIMAL}\n[operator]\njump_wait_s = {v}\n");
            let e = SessionConfig::parse(&text, "s.toml")
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("s.toml") && e.contains("operator.jump_wait_s"),
                "{v}: {e}"
            );
        }
        let text = format!("{MINIMAL}\n[operator]\njump_wait_s = 2.5\n");
        let cfg = SessionConfig::parse(&text, "s.toml").unwrap();
        assert_eq!(cfg.operator.jump_wait_s, 2.5);
    }

    #[test]
    fn a_full_subject_gives_the_subjects_csv_row() {
        let text = MINIMAL.replace(
            "insole_size = 7",
            "insole_size = 7\nsex = \"F\"\nage_years = 31\narm_span_cm = 176.0",
        );
        let s = SessionConfig::parse(&text, "s.toml")
            .unwrap()
            .subject()
            .unwrap();
        assert_eq!(s.sex, Some(Sex::Female));
        assert_eq!(s.height_cm, 178.0);
        assert_eq!(s.age_years, Some(31));
        assert_eq!(s.arm_span_cm, Some(176.0));
        assert!(s.missing_fields().is_empty());
    }
}
