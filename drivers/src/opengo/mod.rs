//! Moticon OpenGo text exports and live UDP stream: the current format (`# Start time` / `# Size`
//! header block) and the older `# Measurement` format of the UnderPressure dataset.
//!
//! Columns are matched by name, never by position. An empty field is a missing
//! value: the reader keeps it missing, with an explicit mask; [`gaps`] fills gaps
//! as a separate, explicit step.

mod error;
pub mod gaps;
mod model;
mod reader;
#[cfg(feature = "live")]
mod receiver;
pub mod udp;
mod writer;

pub use error::{OpenGoError, OpenGoErrorKind};
pub use gaps::GapFill;
pub use model::{Channel, ExtraColumn, OpenGoExport, OpenGoFormat, OpenGoHeader, Quantity};
pub use reader::{ExtraColumns, ReadOptions, read_opengo, read_opengo_from};
#[cfg(feature = "live")]
pub use receiver::OpenGoReceiver;
pub use udp::{SideChannel, SideValues, UdpChannel, UdpError, UdpLayout, UdpSample};
pub use writer::{Decimals, write_opengo, write_opengo_to};
