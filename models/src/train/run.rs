//! A training run's fixed facts: where it keeps its files, its windows, the
//! metadata of its checkpoints, what it reports, and the thresholds baseline
//! (which is fitted, not trained).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::tensor::Device;
use serde::Serialize;
use underfoot_dataset::ContactParams;

use super::config::TrainConfig;
use super::windows::{Slot, training_spans, windows};
use crate::data::{Data, POSITION_CHANNELS};
use crate::error::{ModelError, io_error};
use crate::metrics::{Confusion, confusion};
use crate::model::{CheckpointMeta, ModelKind, Trained, save_checkpoint};
use crate::provenance::Provenance;
use crate::thresholds::Thresholds;

/// What the training loop reports as it goes.
#[derive(Clone, Debug, Serialize)]
pub struct Progress {
    pub step: usize,
    pub epoch: usize,
    pub loss: f64,
    pub validation_f1: Option<f64>,
    pub best_f1: Option<f64>,
    pub elapsed_s: f64,
    /// Estimated steps in all, from the epochs, steps or time limit.
    pub total_steps: usize,
}

/// The outcome of a training run.
#[derive(Clone, Debug, Serialize)]
pub struct TrainSummary {
    pub kind: ModelKind,
    pub steps: usize,
    pub epochs: usize,
    pub best_f1: f64,
    pub best_step: usize,
    pub final_loss: f64,
    pub seconds: f64,
    pub training_windows: usize,
    pub validation_windows: usize,
    pub best: PathBuf,
}

/// Where a run keeps its files.
pub struct RunPaths {
    pub dir: PathBuf,
}

impl RunPaths {
    pub fn best(&self) -> PathBuf {
        self.dir.join("best.json")
    }
    pub fn last(&self) -> PathBuf {
        self.dir.join("last.json")
    }
    pub fn optimiser(&self) -> PathBuf {
        self.dir.join("last-optimiser.bpk")
    }
    /// The last network in the basis it trains in (conv 1 whitened): a resume
    /// continues from these exact values, where unfolding `last.bpk` would
    /// only give them back to float rounding.
    pub fn training_state(&self) -> PathBuf {
        self.dir.join("last-training.bpk")
    }
    pub fn metrics(&self) -> PathBuf {
        self.dir.join("metrics.jsonl")
    }
}

pub(super) fn log_line(path: &Path, value: &serde_json::Value) -> Result<(), ModelError> {
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(io_error(path))?;
    writeln!(f, "{value}").map_err(io_error(path))
}

/// Validation F1 of a model on the validation windows (contacts from Ψ by Γ).
pub fn validation_f1(
    trained: &Trained,
    data: &Data,
    val: &[Slot],
    cfg: &TrainConfig,
    params: &ContactParams,
    device: &Device,
) -> Result<f64, ModelError> {
    let mut c = Confusion::default();
    for &(i, s) in val {
        let t = &data.takes[i];
        let positions = &t.positions[s * POSITION_CHANNELS..(s + cfg.window) * POSITION_CHANNELS];
        let est = trained.estimate(positions, cfg.window, params, device)?;
        let mask = t.label_mask(s..s + cfg.window);
        c.add(confusion(
            &est.contact,
            &t.contact[s..s + cfg.window],
            0,
            Some(&mask),
        ));
    }
    Ok(c.f1())
}

/// What stays fixed over a run: its model, configuration, files, windows and
/// the source its checkpoints name.
pub(super) struct Run {
    pub(super) kind: ModelKind,
    pub(super) cfg: TrainConfig,
    pub(super) paths: RunPaths,
    pub(super) source: String,
    pub(super) started: Instant,
    pub(super) params: ContactParams,
    pub(super) train_slots: Vec<Slot>,
    pub(super) val_slots: Vec<Slot>,
    config_json: Option<serde_json::Value>,
    /// What every checkpoint of the run records it was trained on.
    pub(super) provenance: Provenance,
    /// The inference device: validation runs on it.
    pub(super) device: Device,
}

impl Run {
    /// Creates the run folder (a fresh run's log starts over) and finds the
    /// training and validation windows; none of either is an error that says
    /// what to do.
    pub(super) fn new(
        kind: ModelKind,
        data: &Data,
        cfg: &TrainConfig,
        run_dir: &Path,
        resume: bool,
        source: &str,
    ) -> Result<Run, ModelError> {
        std::fs::create_dir_all(run_dir).map_err(io_error(run_dir))?;
        let paths = RunPaths {
            dir: run_dir.to_path_buf(),
        };
        if !resume && paths.metrics().exists() {
            // A fresh run in an old folder: its log starts over with it.
            std::fs::remove_file(paths.metrics()).map_err(io_error(&paths.metrics()))?;
        }
        let started = Instant::now();
        let (train_slots, val_slots) = windows(data, cfg);
        if train_slots.is_empty() {
            return Err(ModelError::Config(format!(
                "no training window of {} frames in the training takes",
                cfg.window
            )));
        }
        if val_slots.is_empty() && kind != ModelKind::Thresholds {
            return Err(ModelError::Config(format!(
                "no validation window of {} frames in the training takes: split the dataset with `underfoot split` (or lower `window`)",
                cfg.window
            )));
        }
        Ok(Run {
            kind,
            cfg: cfg.clone(),
            paths,
            source: source.to_string(),
            started,
            params: ContactParams::default(),
            train_slots,
            val_slots,
            // The f32 settings as written (`to_value` widens 0.9 to
            // 0.8999999761581421).
            config_json: crate::report::as_written(cfg).ok(),
            provenance: Provenance::of_run(run_dir, data),
            device: cfg.backend.device(),
        })
    }

    /// A checkpoint's metadata at `step`.
    pub(super) fn meta(
        &self,
        step: usize,
        epoch: usize,
        f1: Option<f64>,
        thresholds: Option<Thresholds>,
    ) -> CheckpointMeta {
        CheckpointMeta {
            kind: self.kind,
            underfoot_version: env!("CARGO_PKG_VERSION").to_string(),
            step,
            epoch,
            validation_f1: f1,
            config: self.config_json.clone(),
            thresholds,
            source: self.source.clone(),
            input: self.cfg.placement(self.kind).input(),
            provenance: Some(self.provenance.clone()),
        }
    }

    /// The summary of a run that stopped at `steps`.
    pub(super) fn summary(
        &self,
        steps: usize,
        epochs: usize,
        (best_f1, best_step): (f64, usize),
        final_loss: f64,
    ) -> TrainSummary {
        TrainSummary {
            kind: self.kind,
            steps,
            epochs,
            best_f1,
            best_step,
            final_loss,
            seconds: self.started.elapsed().as_secs_f64(),
            training_windows: self.train_slots.len(),
            validation_windows: self.val_slots.len(),
            best: self.paths.best(),
        }
    }

    /// The thresholds baseline: a grid search on the training frames outside
    /// the validation windows, scored on those windows, saved as the best.
    pub(super) fn fit_thresholds(&self, data: &Data) -> Result<TrainSummary, ModelError> {
        let cfg = &self.cfg;
        let spans = training_spans(data, cfg);
        let (th, train_f1) = Thresholds::fit(&spans, cfg.threshold_grid, cfg.threshold_levels);
        let trained = Trained::Thresholds(th);
        let f1 = validation_f1(
            &trained,
            data,
            &self.val_slots,
            cfg,
            &self.params,
            &self.device,
        )?;
        save_checkpoint(
            &self.paths.best(),
            &self.meta(0, 0, Some(f1), Some(th)),
            None,
        )?;
        log_line(
            &self.paths.metrics(),
            &serde_json::json!({"step": 0, "train_f1": train_f1, "validation_f1": f1,
                "height_m": th.height_m, "displacement_m": th.displacement_m}),
        )?;
        Ok(self.summary(0, 0, (f1, 0), 1.0 - train_f1))
    }
}
