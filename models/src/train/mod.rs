//! Training on a dataset's training split: 240-frame windows regenerated with
//! fresh augmentation every epoch on a separate thread (so the network never
//! waits for data), MSLE (Ψ) or BCE (contact models) with Adam, validation F1
//! every N steps with the best checkpoint kept, a resumable last checkpoint, a
//! JSONL metrics log, and determinism from one seed.
//!
//! [`config`] holds what a run reads, [`windows`] the window source,
//! [`batches`] the data thread, [`init`] a run's starting point, [`trainer`]
//! the loop and [`run`] a run's files, checkpoints and reports.

mod batches;
mod config;
mod init;
mod run;
#[cfg(test)]
mod tests;
mod text;
mod trainer;
mod windows;

use std::path::Path;

pub use config::TrainConfig;
pub use run::{Progress, RunPaths, TrainSummary, validation_f1};
pub use text::TrainedLine;

use crate::data::Data;
use crate::error::ModelError;
use crate::model::ModelKind;

/// Trains `kind` on `data` (training takes and validation windows) into
/// `run_dir`; `resume` continues from its last checkpoint. `progress` hears of
/// every step.
pub fn train(
    kind: ModelKind,
    data: Data,
    cfg: &TrainConfig,
    run_dir: &Path,
    resume: bool,
    source: &str,
    progress: &mut dyn FnMut(&Progress),
) -> Result<TrainSummary, ModelError> {
    let run = run::Run::new(kind, &data, cfg, run_dir, resume, source)?;
    if kind == ModelKind::Thresholds {
        return run.fit_thresholds(&data);
    }
    let train_device = run.device.clone().autodiff();
    let sources = windows::skeleton_sources(&data);
    let start = init::start(&run, &data, &sources, resume, &train_device)?;
    trainer::Trainer::new(run, data, sources, start, train_device).run(progress)
}
