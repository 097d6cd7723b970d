//! Sync accuracy and alignment on randomised simulated takes.
//!
//! One test binary for the crate's tests: as binaries of their own, each
//! linked the crate and all its dependencies again.

mod accuracy;
mod alignment;
mod common;
mod robust_pairing;
mod sensor_models;
