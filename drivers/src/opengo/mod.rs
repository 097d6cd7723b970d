//! Moticon OpenGo text exports: the current format (`# Start time` / `# Size`
//! header block) and the older `# Measurement` format of the UnderPressure dataset.
//!
//! Columns are matched by name, never by position. An empty field is a missing
//! value: the reader keeps it missing, with an explicit mask; [`gaps`] fills gaps
//! as a separate, explicit step.

mod error;
pub mod gaps;
mod model;
mod reader;
mod writer;

pub use error::{OpenGoError, OpenGoErrorKind};
pub use gaps::GapFill;
pub use model::{Channel, ExtraColumn, OpenGoExport, OpenGoFormat, OpenGoHeader, Quantity};
pub use reader::{ExtraColumns, ReadOptions, read_opengo, read_opengo_from};
pub use writer::{Decimals, write_opengo, write_opengo_to};
