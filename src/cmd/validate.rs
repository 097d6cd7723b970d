//! `underfoot validate`: check a built dataset; non-zero exit on any problem.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;

#[derive(Args)]
pub struct ValidateArgs {
    /// The dataset folder (from `underfoot build`).
    pub dataset: PathBuf,
}

pub fn run(args: ValidateArgs) -> Result<()> {
    let problems = underfoot_dataset::validate::validate(&args.dataset);
    if problems.is_empty() {
        println!(
            "{}: schema, metadata, units, ranges and splits are sound",
            args.dataset.display()
        );
        return Ok(());
    }
    for p in &problems {
        println!("problem: {p}");
    }
    bail!(
        "{} problem(s) in {}",
        problems.len(),
        args.dataset.display()
    )
}
