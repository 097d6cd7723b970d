//! The benches' errors: a stage that could not run, or a measurement that
//! failed its own check (a figure that would be wrong is not printed as one).

use std::io;
use std::path::{Path, PathBuf};

use thiserror::Error;

#[derive(Debug, Error)]
pub enum BenchError {
    /// A file or folder of the bench's own (the corpus it wrote, its report).
    #[error("{}: {source}", path.display())]
    File { path: PathBuf, source: io::Error },
    /// Writing the report, a temporary folder, a thread or the runtime.
    #[error("{0}")]
    Io(#[from] io::Error),
    /// A child process (this program, git, Python) that could not be run or
    /// that failed.
    #[error("{command}: {what}")]
    Child { command: String, what: String },
    /// The measurement is wrong: what it should have been and what it was.
    #[error("{0}")]
    Check(String),
    #[error(transparent)]
    Mvnx(Box<underfoot_drivers::mvnx::MvnxError>),
    #[error(transparent)]
    OpenGo(Box<underfoot_drivers::opengo::OpenGoError>),
    #[error(transparent)]
    MvnStream(Box<underfoot_drivers::mvn_stream::MvnStreamError>),
    #[error(transparent)]
    Sim(Box<underfoot_sim::session::SimError>),
    #[error(transparent)]
    Sync(Box<underfoot_sync::SyncError>),
    /// The sync of one simulated take (which one: its seed, activity and
    /// sensor model).
    #[error("{take}: {source}")]
    SyncOf {
        take: String,
        #[source]
        source: Box<underfoot_sync::SyncError>,
    },
    #[error(transparent)]
    Dataset(Box<underfoot_dataset::DatasetError>),
    #[error(transparent)]
    Models(Box<underfoot_models::ModelError>),
    #[error(transparent)]
    Acquisition(Box<underfoot_acquisition::AcqError>),
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

/// The libraries' errors are boxed: some are large, and a bench's result
/// is passed up through every stage.
macro_rules! boxed_from {
    ($($variant:ident: $error:ty),* $(,)?) => {
        $(impl From<$error> for BenchError {
            fn from(e: $error) -> BenchError {
                BenchError::$variant(Box::new(e))
            }
        })*
    };
}

boxed_from! {
    Mvnx: underfoot_drivers::mvnx::MvnxError,
    OpenGo: underfoot_drivers::opengo::OpenGoError,
    MvnStream: underfoot_drivers::mvn_stream::MvnStreamError,
    Sim: underfoot_sim::session::SimError,
    Sync: underfoot_sync::SyncError,
    Dataset: underfoot_dataset::DatasetError,
    Models: underfoot_models::ModelError,
    Acquisition: underfoot_acquisition::AcqError,
}

impl BenchError {
    /// An I/O error at `path`.
    pub fn file(path: &Path) -> impl FnOnce(io::Error) -> BenchError + '_ {
        move |source| BenchError::File {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Fails with [`BenchError::Check`] unless `ok`.
pub(crate) fn check(ok: bool, what: impl FnOnce() -> String) -> Result<(), BenchError> {
    if ok {
        Ok(())
    } else {
        Err(BenchError::Check(what()))
    }
}
