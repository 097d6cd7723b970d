//! The recorder's files and commands: raw logs, takes, recovery, exports.
//!
//! One test binary for the crate's tests: as binaries of their own, each
//! linked the crate and all its dependencies again.

mod export;
mod rawlog;
mod record;
mod recover;
mod subject_per_take;
