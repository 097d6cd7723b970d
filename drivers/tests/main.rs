//! The drivers against real vendor files, exact bytes and property tests.
//!
//! One test binary for the crate's tests: as binaries of their own, each
//! linked the crate and all its dependencies again.

mod ble;
mod fixtures;
mod mvn_stream;
mod mvnx;
mod opengo;
mod opengo_udp;
mod summary;
mod xbus;
