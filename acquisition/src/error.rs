//! The recorder's errors: each names the file, device or key at fault.

use std::io;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use thiserror::Error;
use underfoot_drivers::ble::BleError;
use underfoot_drivers::xbus::XbusError;

#[derive(Debug, Error)]
pub enum AcqError {
    #[error("{file}: {what}")]
    Config { file: String, what: String },
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: io::Error },
    /// Out of space (or over a file-size limit) while writing a take: what was
    /// flushed before stays readable.
    #[error(
        "{}: the disk is full or the file size limit was reached after {bytes} bytes ({source}); the take stopped and everything up to the last flush is kept",
        path.display()
    )]
    DiskFull {
        path: PathBuf,
        bytes: u64,
        source: io::Error,
    },
    #[error("{}: MCAP: {what}", path.display())]
    Mcap { path: PathBuf, what: String },
    #[error("device `{device}`: {what}")]
    Device { device: String, what: String },
    /// A device could not be bound or opened when its take started.
    #[error("device `{device}`: {source}")]
    DeviceOpen {
        device: String,
        #[source]
        source: OpenError,
    },
    /// The take's name is not usable as a file name.
    #[error("take name `{name}`: expected letters, digits, `-`, `_` or `.` (it names the file)")]
    TakeName { name: String },
    /// The take's name is already in the session.
    #[error("take `{name}` is already in {}: choose another name", manifest.display())]
    TakeExists { name: String, manifest: PathBuf },
    #[error("{}: {what}", path.display())]
    Manifest { path: PathBuf, what: String },
    /// Another process holds the take's lock: a recorder writing it, or a
    /// `recover` rewriting it. `holder` is what that process wrote in the
    /// lock file, where it could be read.
    #[error(
        "take `{take}` is locked by {} ({}): it is being recorded or recovered",
        holder.as_deref().unwrap_or("another process"),
        lock.display()
    )]
    TakeLocked {
        take: String,
        lock: PathBuf,
        holder: Option<String>,
    },
    /// Exporting a take: the file at fault (the raw log, the manifest, an
    /// output) and what was expected of it.
    #[error("{}: {what}", path.display())]
    Export { path: PathBuf, what: String },
    #[error("{0}")]
    Other(String),
}

/// Why a device could not be opened at the start of a take: kept typed so
/// that a caller can tell a port in use from a missing serial port or an
/// absent Bluetooth stack without reading the message.
#[derive(Debug, Error)]
pub enum OpenError {
    /// The config lacks what this kind of device needs (checked when the
    /// config is read, so only a config built in code gets here).
    #[error("the config gives no {0}")]
    Missing(&'static str),
    #[error("{0}")]
    Config(String),
    #[error("cannot listen on {addr}: {}", bind_cause(source))]
    Bind {
        addr: SocketAddr,
        #[source]
        source: io::Error,
    },
    #[error("{0}")]
    Serial(#[source] XbusError),
    #[error("cannot configure the tracker on {path}: {source}")]
    Configure {
        path: String,
        #[source]
        source: XbusError,
    },
    #[error("{0}")]
    Bluetooth(#[source] BleError),
    #[error("opening the device: {0}")]
    Task(String),
}

fn bind_cause(e: &io::Error) -> String {
    match e.kind() {
        io::ErrorKind::AddrInUse => format!("the port is in use by another program ({e})"),
        io::ErrorKind::AddrNotAvailable => {
            format!("the address is not one of this machine's ({e})")
        }
        io::ErrorKind::PermissionDenied => format!("not allowed ({e})"),
        _ => e.to_string(),
    }
}

impl OpenError {
    /// The operating system's error kind, where the cause was one.
    pub fn io_kind(&self) -> Option<io::ErrorKind> {
        match self {
            OpenError::Bind { source, .. } => Some(source.kind()),
            OpenError::Serial(XbusError::Serial { source, .. }) => match source.kind() {
                serialport::ErrorKind::Io(kind) => Some(kind),
                serialport::ErrorKind::NoDevice => Some(io::ErrorKind::NotFound),
                _ => None,
            },
            OpenError::Serial(XbusError::Io(e)) => Some(e.kind()),
            _ => None,
        }
    }

    /// True when the port was bound by another program.
    pub fn is_port_in_use(&self) -> bool {
        self.io_kind() == Some(io::ErrorKind::AddrInUse)
    }

    /// True when there is no Bluetooth stack (no D-Bus system bus, or BlueZ
    /// lists no adapter).
    pub fn is_bluetooth_absent(&self) -> bool {
        matches!(
            self,
            OpenError::Bluetooth(BleError::NoSystemBus(_) | BleError::NoAdapter(_))
        )
    }
}

impl AcqError {
    pub fn io(path: &Path, source: io::Error) -> AcqError {
        AcqError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    pub fn device(device: &str, what: impl std::fmt::Display) -> AcqError {
        AcqError::Device {
            device: device.to_string(),
            what: what.to_string(),
        }
    }
}

/// True for the errors a full disk or a file-size limit gives.
pub fn is_disk_full(e: &io::Error) -> bool {
    // ENOSPC 28, EFBIG 27, EDQUOT 122 on Linux.
    matches!(e.raw_os_error(), Some(27 | 28 | 122)) || e.kind() == io::ErrorKind::StorageFull
}
