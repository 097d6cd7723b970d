//! What can go wrong loading data, training, evaluating or importing a model.

use thiserror::Error;

#[derive(Debug, Error)]
pub enum ModelError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Dataset(#[from] underfoot_dataset::DatasetError),
    #[error(transparent)]
    Sync(#[from] underfoot_sync::SyncError),
    #[error("configuration: {0}")]
    Config(String),
    #[error("{path}: {what}")]
    File { path: String, what: String },
    #[error("checkpoint {path}: {what}")]
    Checkpoint { path: String, what: String },
    /// A checkpoint about to be evaluated on subjects it trained or
    /// validated on: its scores there would say what it memorised, not how
    /// it does on people it has not seen.
    #[error(
        "checkpoint {checkpoint} (run {run}) trained or validated on subject(s) {} of split {split} of {dataset}: its scores there would not be a test",
        .subjects.join(", ")
    )]
    Leak {
        checkpoint: String,
        run: String,
        split: String,
        dataset: String,
        subjects: Vec<String>,
    },
    /// A tensor's values could not be read as f32 (another element type).
    #[error("tensor of shape {shape:?}: {what}")]
    Tensor { shape: Vec<usize>, what: String },
}

pub fn io_error(path: &std::path::Path) -> impl Fn(std::io::Error) -> ModelError + '_ {
    move |e| ModelError::Io {
        path: path.display().to_string(),
        source: e,
    }
}
