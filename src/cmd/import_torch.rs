//! `underfoot import-torch`: the published PyTorch checkpoint as a Ψ checkpoint.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use underfoot_models::Backend;
use underfoot_models::model::{CheckpointMeta, ModelKind, Network, save_checkpoint};
use underfoot_models::network::InputConvention;
use underfoot_models::torch::import_torch;

#[derive(Args)]
pub struct ImportTorchArgs {
    /// The `.pt`/`.pth` file (`torch.save` of a dict with the state dict under `model`).
    pub file: PathBuf,
    /// Where the checkpoint goes (`NAME.bpk` and `NAME.json`).
    #[arg(long)]
    pub out: PathBuf,
    /// The dict entry holding the state dict; empty for a bare state dict.
    #[arg(long, default_value = "model")]
    pub key: String,
}

pub fn run(args: ImportTorchArgs) -> Result<()> {
    let device = Backend::Flex.device();
    let key = (!args.key.is_empty()).then_some(args.key.as_str());
    let net = import_torch(&args.file, key, &device)?;
    if let Some(d) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    // Not trained here: the published Ψ trained on the public dataset's own
    // subjects, which `eval` says it cannot check (no provenance).
    let meta = CheckpointMeta::untrained(
        ModelKind::Vgrf,
        format!("imported from PyTorch checkpoint {}", args.file.display()),
        // The published Ψ reads global positions as captured.
        InputConvention::Raw,
    );
    save_checkpoint(&args.out, &meta, Some(&Network::Conv(net)))?;
    println!(
        "{}: 7 layers, 1,005,184 parameters imported -> {}",
        args.file.display(),
        args.out.with_extension("bpk").display()
    );
    Ok(())
}
