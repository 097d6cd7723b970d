//! The recorder's errors: each names the file, device or key at fault.

use std::io;
use std::path::{Path, PathBuf};

use thiserror::Error;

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
    #[error("{}: {what}", path.display())]
    Manifest { path: PathBuf, what: String },
    /// Exporting a take: the file at fault (the raw log, the manifest, an
    /// output) and what was expected of it.
    #[error("{}: {what}", path.display())]
    Export { path: PathBuf, what: String },
    #[error("{0}")]
    Other(String),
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
