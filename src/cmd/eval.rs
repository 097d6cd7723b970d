//! `underfoot eval`: evaluate trained models on a split and write
//! `report.json`, `report.md` and PNG plots (`underfoot_models::report`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use underfoot_dataset::Split;
use underfoot_models::report::{EvalNote, EvalRequest, Evaluation, check};
use underfoot_models::robustness::FootskateConfig;
use underfoot_models::{Backend, ModelError};

#[derive(Args)]
pub struct EvalArgs {
    /// Run folders or checkpoints (`NAME.json`/`NAME.bpk`); a run folder means its best checkpoint.
    #[arg(required = true, num_args = 1..)]
    pub models: Vec<PathBuf>,
    /// The dataset folder; the last positional argument.
    #[arg(long)]
    pub dataset: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = Split::Test)]
    pub split: Split,
    #[arg(long, value_enum, default_value_t = Backend::Flex)]
    pub backend: Backend,
    #[arg(long)]
    pub out: PathBuf,
    /// Also measure F1 against footskate (the thesis's Figure 5.10): pairs of
    /// 80-frame chunks of the split with one foot's labels identical, blended
    /// with a random weight ramp; `f1_footskate.png` and a report section.
    #[arg(long)]
    pub footskate: bool,
    /// Blended chunks of `--footskate`.
    #[arg(long, default_value_t = 10_000)]
    pub footskate_chunks: usize,
    /// Seed of `--footskate`'s pairs and weights.
    #[arg(long, default_value_t = 0)]
    pub footskate_seed: u64,
    /// Evaluate a checkpoint even on subjects it trained or validated on
    /// (to measure how it fits its own training data, say); the report
    /// marks the row. Without it such a checkpoint is refused.
    #[arg(long)]
    pub allow_leak: bool,
}

/// Evaluates each checkpoint on `split` of `dataset` (and, with `footskate`,
/// against footskate on blended chunks of it) and writes the report,
/// telling the checks' notes before the evaluation's minutes. A checkpoint
/// trained or validated on subjects of the split is refused unless
/// `allow_leak`.
fn evaluate_all(
    models: &[PathBuf],
    dataset: &Path,
    split: Split,
    backend: Backend,
    out: &Path,
    footskate: Option<FootskateConfig>,
    allow_leak: bool,
) -> Result<Evaluation> {
    let request = EvalRequest {
        checkpoints: models.to_vec(),
        dataset: dataset.to_path_buf(),
        split,
        backend,
        footskate,
        allow_leak,
    };
    let checked = check(request).map_err(|e| match e {
        e @ ModelError::Leak { .. } => anyhow::anyhow!(
            "{e}; evaluate it on a split of other subjects, or pass --allow-leak to evaluate it anyway (the report marks the row)"
        ),
        e => anyhow::Error::new(e).context(format!("evaluating split {split} of {}", dataset.display())),
    })?;
    for note in &checked.notes {
        match note {
            EvalNote::LeakAllowed(e) => {
                eprintln!("warning: {e}; evaluated anyway (--allow-leak), the report marks the row")
            }
            n => eprintln!("note: {n}"),
        }
    }
    Ok(checked.write_into(out)?)
}

pub fn run(args: EvalArgs) -> Result<()> {
    let mut models = args.models.clone();
    // `eval RUN DATASET` (the form): the last path is the dataset.
    let dataset = match args.dataset {
        Some(d) => d,
        None => {
            anyhow::ensure!(
                models.len() >= 2,
                "expected RUN_DIR_OR_CHECKPOINT... DATASET"
            );
            models
                .pop()
                .context("expected RUN_DIR_OR_CHECKPOINT... DATASET")?
        }
    };
    let footskate = args.footskate.then_some(FootskateConfig {
        chunks: args.footskate_chunks,
        seed: args.footskate_seed,
    });
    let evaluation = evaluate_all(
        &models,
        &dataset,
        args.split,
        args.backend,
        &args.out,
        footskate,
        args.allow_leak,
    )?;
    print!("{evaluation}");
    println!("wrote {}", args.out.join("report.md").display());
    Ok(())
}
