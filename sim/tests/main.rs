//! The simulator's streams and files read back by the drivers, and its physics.
//!
//! One test binary for the crate's tests: as binaries of their own, each
//! linked the crate and all its dependencies again.

mod ble_stream;
mod files;
mod live_loopback;
mod physics;
mod xbus_serial;
