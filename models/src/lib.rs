//! underfoot-models: the UnderPressure vGRF network Ψ, its contact variant and
//! baselines (burn 0.22, backend chosen at run time), trained and evaluated on
//! an underfoot dataset with the paper's metrics. Contacts from estimated vGRFs
//! go through the dataset crate's one contact function Γ.

// The fused layers' kernels, the only unsafe code (raw-pointer GEMMs and
// AVX-512 intrinsics), are the underfoot-fused crate's, with its own lints.
#![forbid(unsafe_code)]

pub mod augment;
pub mod backend;
pub mod bench;
pub mod cleanup;
pub mod data;
pub mod error;
pub mod eval;
pub mod footskate;
pub mod frame_net;
pub mod fused;
pub mod infer;
pub mod metrics;
pub mod model;
pub mod network;
pub mod provenance;
pub mod report;
pub mod robustness;
pub mod thresholds;
pub mod torch;
pub mod train;
pub mod whiten;
pub mod written;

pub use backend::Backend;
pub use error::ModelError;
pub use network::{ConvNet, Init, InputConvention};
pub use underfoot_dataset::{ContactParams, FootContacts, LocationRescale, contacts};
