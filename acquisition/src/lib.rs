//! underfoot-acquisition: the recorder a lab runs on a capture day. It runs a
//! take from a session config, appends every device's bytes as received to a
//! crash-safe MCAP raw log (with decoded samples beside them), keeps the
//! session manifest, watches each device for stalls and the sync jumps, and
//! exports a take to the UnderPressure layout.

#![forbid(unsafe_code)]

pub mod config;
pub mod error;
pub mod export;
pub mod health;
pub mod jumps;
pub mod lock;
pub mod loopback;
pub mod manifest;
pub mod operator;
pub mod rawlog;
pub mod recorder;
pub mod recover;
pub mod samples;
pub mod status;
pub mod take_summary;
pub mod view;

pub use config::SessionConfig;
pub use error::AcqError;
