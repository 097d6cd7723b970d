//! One module a subcommand: its arguments, the library call, what it prints.

pub mod bench;
pub mod build;
pub mod cleanup;
pub mod demo;
pub mod eval;
pub mod export;
pub mod export_take;
pub mod footskate;
pub mod import_torch;
pub mod infer;
pub mod inspect;
pub mod listen;
pub mod record;
pub mod recover;
pub mod session;
pub mod sim;
pub mod split;
pub mod stats;
pub mod stream;
pub mod sync;
pub mod train;
pub mod validate;
