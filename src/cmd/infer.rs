//! `underfoot infer` (alias `contacts`): vGRFs and contacts of a motion from a
//! trained model. The input is an MVNX file at any frame rate (resampled to
//! 100 Hz), a take Parquet file of a dataset, or a dataset folder (every take).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use underfoot_models::Backend;
use underfoot_models::infer::infer_files;
use underfoot_models::model::load_checkpoint;

#[derive(Args)]
pub struct InferArgs {
    /// A checkpoint (`NAME.json`/`NAME.bpk`) or a run folder (its best checkpoint).
    pub checkpoint: PathBuf,
    /// MVNX file, take Parquet file, or dataset folder.
    pub input: PathBuf,
    /// OUT.parquet (for a dataset folder: a folder of per-take files).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, value_enum, default_value_t = Backend::Flex)]
    pub backend: Backend,
}

pub fn run(args: InferArgs) -> Result<()> {
    let device = args.backend.device();
    let (meta, model) = load_checkpoint(&args.checkpoint, &device)
        .with_context(|| format!("loading {}", args.checkpoint.display()))?;
    infer_files(
        &args.checkpoint,
        &meta,
        &model,
        &args.input,
        &args.out,
        &device,
        &mut |done| println!("{done}"),
    )?;
    Ok(())
}
