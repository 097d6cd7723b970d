//! What can stop the demo: each variant names its stage and the file or
//! folder it was working on. The libraries' errors are boxed: they are
//! large, and a failed demo is rare.

use std::path::PathBuf;

use underfoot_acquisition::AcqError;
use underfoot_dataset::DatasetError;
use underfoot_models::ModelError;
use underfoot_sim::session::SimError;
use underfoot_sim::sync_check::TruthError;

#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// The configuration is not TOML of the demo's shape (the TOML error
    /// names the key and line).
    #[error("{name}: not a demo configuration: {source}")]
    Config {
        name: String,
        #[source]
        source: toml::de::Error,
    },
    /// A key parsed but its value is not one the demo can use.
    #[error("{name}: [{key}]: {message}")]
    ConfigValue {
        name: String,
        key: &'static str,
        message: String,
    },
    #[error("reading the configuration {path}: {source}")]
    ReadConfig {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("simulating into {raw}: {source}")]
    Simulate {
        raw: PathBuf,
        #[source]
        source: Box<SimError>,
    },
    #[error("recording the live take into {session}: {source}")]
    Live {
        session: PathBuf,
        #[source]
        source: Box<AcqError>,
    },
    /// The live take lost datagrams on loopback (nothing should be lost there).
    #[error("the live take {take} logged {logged} of {sent} {device} datagrams")]
    LiveLoss {
        take: String,
        device: String,
        logged: u64,
        sent: u64,
    },
    #[error("starting the live take's async runtime: {source}")]
    Runtime {
        #[source]
        source: std::io::Error,
    },
    #[error("writing the live take's truth {path}: {source}")]
    LiveTruth {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("building the dataset {dataset}: {source}")]
    Build {
        dataset: PathBuf,
        #[source]
        source: Box<DatasetError>,
    },
    #[error("building the dataset: take {subject}/{take} failed: {message}")]
    BuildTake {
        subject: String,
        take: String,
        message: String,
    },
    #[error("the dataset's stats of {dataset}: {source}")]
    Stats {
        dataset: PathBuf,
        #[source]
        source: Box<DatasetError>,
    },
    #[error("splitting {dataset}: {source}")]
    Split {
        dataset: PathBuf,
        #[source]
        source: Box<DatasetError>,
    },
    #[error("training {model} into {out}: {source}")]
    Train {
        model: String,
        out: PathBuf,
        #[source]
        source: Box<ModelError>,
    },
    #[error("evaluating the test split of {dataset} into {out}: {source}")]
    Eval {
        dataset: PathBuf,
        out: PathBuf,
        #[source]
        source: Box<ModelError>,
    },
    #[error("cleaning up {path}: {source}")]
    Cleanup {
        path: PathBuf,
        #[source]
        source: Box<ModelError>,
    },
    #[error("cleaning up: no take {subject}/{take} in the dataset {dataset}")]
    CleanupTake {
        dataset: PathBuf,
        subject: String,
        take: String,
    },
    #[error("cleaning up: the split has no test subject")]
    CleanupNoSubject,
    /// The sync table reads each built take's metadata and its truth.
    #[error("the report's sync table, {path}: {source}")]
    SyncMetadata {
        path: PathBuf,
        #[source]
        source: Box<DatasetError>,
    },
    #[error("the report's sync table, {path}: {source}")]
    SyncTruth {
        path: PathBuf,
        #[source]
        source: Box<TruthError>,
    },
    #[error("writing {path}: {source}")]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    #[error("writing the report {path}: {source}")]
    Report {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}
