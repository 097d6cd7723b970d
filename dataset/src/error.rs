//! What can go wrong building a dataset, with the file or subject it concerns.

use thiserror::Error;

#[derive(Debug, Error)]
pub enum DatasetError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {what}")]
    Parquet { path: String, what: String },
    #[error("split: {what}")]
    Split { what: String },
    #[error("subject {id}: {what}")]
    Subject { id: String, what: String },
    /// A take's inputs could not be read or aligned.
    #[error("{path}: {source}")]
    Sync {
        path: String,
        // Boxed: a sync error carries what was seen, and a large error
        // variant would make every `Result` of the crate large.
        #[source]
        source: Box<underfoot_sync::SyncError>,
    },
    /// `subjects.csv` or a `sync.csv` of the raw layout.
    #[error("{path}: {source}")]
    Layout {
        path: String,
        #[source]
        source: Box<underfoot_drivers::underpressure::LayoutError>,
    },
    /// A library's error reading or writing a file (Parquet, Arrow, JSON, zip).
    #[error("{path}: {source}")]
    Table {
        path: String,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// An insole with no sample in the whole aligned take: its values would
    /// all be invented.
    #[error(
        "{path}: the {side} insole has no sample in the aligned take; a take needs both insoles (check the export's {side} columns or the sync)"
    )]
    InsoleAbsent { path: String, side: String },
}
