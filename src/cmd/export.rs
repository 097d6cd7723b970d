//! `underfoot export`: a split as fixed-length windows in sharded Parquet.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use underfoot_dataset::export::{ExportFormat, ExportOptions, ExportSplit, export};

#[derive(Args)]
pub struct ExportArgs {
    /// The dataset folder (from `underfoot build`).
    pub dataset: PathBuf,
    /// Which split to export: `validation` is the windows held out of `train`.
    #[arg(long, value_enum)]
    pub split: ExportSplit,
    /// Frames per window.
    #[arg(long, default_value_t = 240)]
    pub window: usize,
    /// Frames between window starts.
    #[arg(long, default_value_t = 120)]
    pub stride: usize,
    /// Windows per shard.
    #[arg(long, default_value_t = 2000)]
    pub shard_windows: usize,
    /// `parquet` (sharded, with a dataset card) or `npz` (one NumPy archive).
    #[arg(long, value_enum, default_value_t = ExportFormat::Parquet)]
    pub format: ExportFormat,
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: ExportArgs) -> Result<()> {
    let options = ExportOptions {
        split: args.split,
        format: args.format,
        window: args.window,
        stride: args.stride,
        shard_windows: args.shard_windows,
    };
    let paths = export(&args.dataset, &args.out, &options)?;
    println!(
        "exported split {} to {} in {} shard(s)",
        args.split,
        args.out.display(),
        paths.len()
    );
    Ok(())
}
