//! The simulator's device emitters: a simulated take played as live traffic
//! (MVN datagrams, OpenGo datagrams, an MTi on a pseudo-terminal, BLE
//! notifications), at real-time pace or faster, with injected faults.

pub mod ble;
pub mod ble_pair;
pub mod impair;
pub mod mvn;
pub mod opengo;
pub mod pace;

pub use impair::{Faults, Impairer, Impairments, Injected, NotAProbability};
pub use mvn::{EmitterReport, MvnEmitterConfig, MvnExtras, UnknownExtra, emit_mvn};
pub use opengo::{OpenGoEmitterConfig, emit_opengo};
pub use pace::{Pacer, SendLog, Sent};
pub mod xbus;
