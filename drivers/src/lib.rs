//! underfoot's shared vocabulary, vendor formats and device drivers.
//!
//! The lowest crate of the workspace: the 23-segment Xsens body model, the skeleton,
//! motion and insole samples, subject metadata, readers and writers for the files
//! the devices' software exports (MVNX, OpenGo text) and for the UnderPressure
//! dataset layout (`subjects.csv`, `sync.csv`), which of those a file is
//! ([`format`]) and what it holds ([`summary`]), and the devices' wire
//! protocols (MVN network stream, OpenGo UDP, Xbus, our BLE insole profile).
//! The live receivers sit
//! behind cargo features (`live`: tokio and serialport; `ble`: btleplug) so that
//! crates needing only the vocabulary do not compile serial or Bluetooth stacks;
//! with `serde` the live samples and counters serialise as `underfoot listen`
//! prints them (f32 values as their shortest decimal). The workspace's one
//! quantile definition is [`quantile`].
//!
//! Conventions: metres, seconds, Z up, quaternions w, x, y, z (glam stores x, y, z, w);
//! pressures in N/cm², accelerations in g, angular rates in dps.

#![forbid(unsafe_code)]

pub mod ble;
pub mod body;
pub mod counters;
pub mod csv_row;
pub mod format;
pub mod insole;
pub mod motion;
pub mod mvn_stream;
pub mod mvnx;
pub mod opengo;
pub mod quantile;
pub mod skeleton;
#[cfg(feature = "live")]
pub mod socket;
pub mod stamp;
pub mod subject;
pub mod summary;
pub mod underpressure;
pub mod xbus;

pub use body::{SEGMENT_COUNT, Segment, Side};
pub use counters::{Arrival, Counters, SequenceTracker};
pub use insole::{CELL_COUNT, InsoleSample};
pub use motion::MotionSample;
pub use skeleton::Skeleton;
pub use stamp::{HostClock, Stamp, Stamped};
pub use subject::{Sex, Subject};
