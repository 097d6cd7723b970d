//! underfoot-bench: measures the pipeline's stages (file formats, the
//! simulator, the dataset build, the sync, the live receivers, the recorder,
//! recovery, the footskate cleanup and the models) against anchors measured
//! in the same run, never against figures quoted from elsewhere.
//!
//! Each bench writes its report as text to the writer it is given (the
//! program passes its standard output); a bench that checks what it measured
//! (no datagram lost on loopback, every frame read back) fails with
//! [`BenchError::Check`] rather than print a wrong figure. The benches that
//! need a process of their own (`all`, `recover`'s steps) run the program
//! whose path they are given.

#![forbid(unsafe_code)]

pub mod all;
pub mod build;
pub mod cleanup;
pub mod error;
pub mod formats;
pub mod live;
pub mod models;
pub mod record;
pub mod recover;
pub mod seconds;
pub mod simulation;
pub mod sync;
pub mod usage;

pub use error::BenchError;

/// The runtime the loopback benches receive on: two workers, as the
/// program's `listen` and `record` use.
fn runtime() -> Result<tokio::runtime::Runtime, BenchError> {
    Ok(tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?)
}
