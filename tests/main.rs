//! The program end to end: each module runs `underfoot` (or its pieces) as a user would.
//!
//! One test binary for the crate's tests: as binaries of their own, each
//! linked the crate and all its dependencies again.

mod bench_all;
mod bench_figures;
mod build_out;
mod cleanup;
mod cli;
mod common;
mod demo;
mod eval;
mod fused_cpus;
mod infer;
mod live;
mod published_checkpoint;
mod published_preprocess;
mod python_dataset;
mod python_mvnx;
mod python_units;
mod record;
