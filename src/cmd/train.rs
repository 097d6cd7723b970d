//! `underfoot train`: train a model on a dataset's training split.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use underfoot_dataset::Split;
use underfoot_models::Backend;
use underfoot_models::model::ModelKind;
use underfoot_models::train::{Progress, TrainConfig, TrainSummary, TrainedLine, train};

#[derive(Args)]
pub struct TrainArgs {
    /// The dataset folder (from `underfoot build`).
    pub dataset: PathBuf,
    /// The model to train.
    #[arg(long, value_enum, default_value_t = ModelKind::Vgrf)]
    pub model: ModelKind,
    /// A TOML file overriding the training configuration's defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// flex (default, faster) or ndarray; overrides the configuration.
    #[arg(long, value_enum)]
    pub backend: Option<Backend>,
    /// Stop after this many seconds; overrides the configuration.
    #[arg(long)]
    pub max_seconds: Option<f64>,
    /// Continue from RUN_DIR's last checkpoint.
    #[arg(long)]
    pub resume: bool,
    #[arg(long)]
    pub out: PathBuf,
}

pub fn load_config(path: Option<&Path>) -> Result<TrainConfig> {
    match path {
        None => Ok(TrainConfig::default()),
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            Ok(TrainConfig::from_toml(&text, p)?)
        }
    }
}

/// Trains with a progress bar (loss, validation F1, ETA) and prints a summary.
pub fn train_with_bar(
    dataset: &Path,
    kind: ModelKind,
    cfg: &TrainConfig,
    out: &Path,
    resume: bool,
) -> Result<TrainSummary> {
    let data = underfoot_models::data::load(dataset, &[Split::Train])
        .with_context(|| format!("loading the training split of {}", dataset.display()))?;
    let bar = ProgressBar::new(0);
    bar.set_style(step_bar_style());
    bar.set_prefix(kind.name());
    let summary = train(
        kind,
        data,
        cfg,
        out,
        resume,
        &dataset.display().to_string(),
        &mut |p| show_step(&bar, p),
    )
    .with_context(|| format!("training {} into {}", kind.name(), out.display()))?;
    bar.finish_and_clear();
    let backend = cfg.backend;
    println!(
        "{}",
        TrainedLine {
            summary: &summary,
            backend
        }
    );
    Ok(summary)
}

/// The training bar: the model, its steps, loss and validation F1.
pub fn step_bar_style() -> ProgressStyle {
    ProgressStyle::with_template(
        "{prefix:12} {bar:30} {pos}/{len} steps  {msg}  [{elapsed_precise} < {eta}]",
    )
    .expect("valid template")
}

pub fn show_step(bar: &ProgressBar, p: &Progress) {
    bar.set_length(p.total_steps as u64);
    bar.set_position(p.step as u64);
    bar.set_message(p.to_string());
}

pub fn run(args: TrainArgs) -> Result<()> {
    let kind = args.model;
    let mut cfg = load_config(args.config.as_deref())?;
    if let Some(b) = args.backend {
        cfg.backend = b;
    }
    if let Some(s) = args.max_seconds {
        cfg.max_seconds = Some(s);
    }
    train_with_bar(&args.dataset, kind, &cfg, &args.out, args.resume)?;
    Ok(())
}
