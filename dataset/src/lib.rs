//! underfoot-dataset: per-cell vertical ground reaction forces (body-weight
//! fractions), heel/toe contact labels and centres of pressure from aligned takes,
//! written as Parquet with full metadata; subject-wise splits and exports.
//!
//! Built so far: vGRF from pressures ([`vgrf`]) and the contact function Γ
//! ([`contact`]). Parquet takes, the dataset layout and the commands are not
//! built yet.

pub mod contact;
pub mod vgrf;

pub use contact::{ContactParams, FootContacts, contacts};
