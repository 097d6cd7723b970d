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
    /// `subjects.csv` or a `sync.csv` of the raw layout. The layout error
    /// names its file and line already: said once.
    #[error("{source}")]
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
    /// A build's input folder has no `subjects.csv`.
    #[error(
        "no subjects.csv in {path}: not an UnderPressure raw folder (nor a recorded session with session.json)"
    )]
    NotRaw { path: String },
    /// A build refused its out folder (another build's dataset, a folder that
    /// is not a dataset): `what` says why and what to pass.
    #[error("{path}: {what}")]
    OutFolder { path: String, what: String },
    /// A build in which no take was built (every one failed, or the raw
    /// folder has none): there is no dataset to write.
    #[error("no take was built from {raw}: {what}")]
    NoTakeBuilt { raw: String, what: String },
    /// A take file whose metadata is absent or malformed.
    #[error("{path}: {problem}")]
    Metadata {
        path: String,
        #[source]
        problem: crate::take_metadata::MetadataProblem,
    },
    /// A dataset whose `takes.parquet` lists no take.
    #[error(
        "{path}: no take in takes.parquet: nothing to count (a build in which every take failed is not a dataset)"
    )]
    NoTake { path: String },
}
