//! `underfoot split`: a subject-wise train/test split with validation windows.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use underfoot_dataset::split::{DEFAULT_VAL_FRACTION, DEFAULT_WINDOW, SplitPlan, split_dataset};

#[derive(Args)]
pub struct SplitArgs {
    /// The dataset folder (from `underfoot build`).
    pub dataset: PathBuf,
    /// Test subjects, comma-separated (e.g. S8,S9,S10): none of their frames trains.
    #[arg(long, value_delimiter = ',', required = true)]
    pub test: Vec<String>,
    /// Fraction of the training frames held out as validation windows.
    #[arg(long, default_value_t = DEFAULT_VAL_FRACTION)]
    pub val_fraction: f64,
    /// Validation window length, frames at 100 Hz.
    #[arg(long, default_value_t = DEFAULT_WINDOW)]
    pub window: usize,
    /// Seed of the validation draw.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

pub fn run(args: SplitArgs) -> Result<()> {
    let plan = SplitPlan {
        test_subjects: args.test,
        val_fraction: args.val_fraction,
        window: args.window,
        seed: args.seed,
    };
    let s = split_dataset(&args.dataset, &plan)
        .with_context(|| format!("splitting {}", args.dataset.display()))?;
    println!(
        "train: {} ({} frames, {} validation windows = {} frames, {:.1} %)",
        s.train_subjects.join(", "),
        s.train_frames,
        s.validation.len(),
        s.validation_frames,
        100.0 * s.validation_frames as f64 / s.train_frames.max(1) as f64
    );
    println!(
        "test:  {} ({} frames)",
        s.test_subjects.join(", "),
        s.test_frames
    );
    println!(
        "wrote {}",
        args.dataset
            .join(underfoot_dataset::layout::SPLITS)
            .display()
    );
    Ok(())
}
