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
}
