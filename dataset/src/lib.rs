//! underfoot-dataset: per-cell vertical ground reaction forces (body-weight
//! fractions), heel/toe contact labels and centres of pressure from aligned takes,
//! written as Parquet with full metadata; subject-wise splits and exports.
//!
//! Built so far: vGRF from pressures ([`vgrf`]), the contact function Γ
//! ([`contact`]), and a take's derived quantities written as Parquet with its
//! metadata ([`take`], read back typed by [`take_metadata`]), and a dataset built from the raw layout ([`build`]).
//! Validation of a built dataset ([`validate`]), its statistics ([`stats`]) and
//! window exports as sharded Parquet ([`export`]). A built dataset is read
//! back through [`Dataset::open`] ([`reader`]); [`layout`] names its files.

#![forbid(unsafe_code)]

pub mod build;
pub mod columns;
pub mod contact;
pub mod error;
pub mod export;
#[cfg(test)]
mod fixtures;
pub mod layout;
pub mod reader;
pub mod split;
pub mod stats;
#[cfg(feature = "plots")]
pub mod stats_figure;
pub mod table;
pub mod take;
pub mod take_metadata;
pub mod validate;
pub mod vgrf;

pub use error::DatasetError;
pub use reader::{Dataset, SubjectRow, TakeRow};
pub use split::Split;

pub use contact::{ContactParams, FootContacts, LocationRescale, contacts};
