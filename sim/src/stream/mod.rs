//! The simulator's device emitters: a simulated take played as live traffic
//! (MVN datagrams, OpenGo datagrams, an MTi on a pseudo-terminal, BLE
//! notifications), at real-time pace or faster, with injected faults.

pub mod impair;

pub use impair::{Impairer, Impairments, Injected};
