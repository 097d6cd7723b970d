//! Building, reading and rebuilding datasets from simulated sessions.
//!
//! One test binary for the crate's tests: as binaries of their own, each
//! linked the crate and all its dependencies again.

mod build;
mod labels;
mod reader;
mod rebuild;
