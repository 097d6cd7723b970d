//! What a training run reads: UnderPressure's values by default, any of them
//! overridden from a TOML file.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::augment::{Augment, Placement};
use crate::backend::Backend;
use crate::error::ModelError;
use crate::model::ModelKind;
use crate::network::Init;

/// Everything training reads, with UnderPressure's values by default; a TOML
/// file (`--config`) overrides any of them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    pub backend: Backend,
    pub seed: u64,
    /// Training window, frames at 100 Hz.
    pub window: usize,
    /// Spacing of the training windows, frames; each epoch starts the grid at a
    /// random phase.
    pub stride: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    /// Steps over which the learning rate ramps linearly up from 0 (0: none).
    pub warmup_steps: usize,
    pub beta_1: f32,
    pub beta_2: f32,
    /// Adam's epsilon: PyTorch's 1e-8 by default, as the paper trained with,
    /// not burn's 1e-5, which damps the steps of any weight whose gradients
    /// are not much larger than it.
    pub epsilon: f32,
    pub max_epochs: usize,
    /// Stop after this many optimisation steps (none: epochs decide).
    pub max_steps: Option<usize>,
    /// Stop after this much wall time, seconds (none: epochs or steps decide).
    pub max_seconds: Option<f64>,
    /// Validation F1 every this many steps (and at the end).
    pub validate_every: usize,
    /// Batches prepared ahead of the training thread.
    pub prefetch: usize,
    pub augment: Augment,
    /// Train conv 1 of the convolutional models in the whitened basis of its
    /// input patches (see `whiten`): the same network and checkpoints, reached
    /// in far fewer steps.
    pub whiten: bool,
    /// Augmented training windows whose patches give the whitening statistics.
    pub whiten_windows: usize,
    /// Start a fresh convolutional network with every output at its
    /// loss-optimal constant (see `ConvNet::start_outputs_at`).
    pub start_outputs: bool,
    /// How a fresh convolutional network's weights are drawn: burn's defaults
    /// (Kaiming uniform) unless the published Xavier normal is asked for
    /// (docs/models.md).
    pub init: Init,
    /// Thresholds baseline: grid points per axis and refinement levels.
    pub threshold_grid: usize,
    pub threshold_levels: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            backend: Backend::default(),
            seed: 0,
            window: 240,
            stride: 120,
            batch_size: 64,
            learning_rate: 3e-5,
            warmup_steps: 0,
            beta_1: 0.9,
            beta_2: 0.999,
            epsilon: 1e-8,
            max_epochs: 2500,
            max_steps: None,
            max_seconds: None,
            validate_every: 200,
            prefetch: 4,
            augment: Augment::default(),
            whiten: true,
            whiten_windows: 64,
            start_outputs: true,
            init: Init::Burn,
            threshold_grid: 11,
            threshold_levels: 6,
        }
    }
}

impl TrainConfig {
    /// The placement `kind` trains with: the configured one for the
    /// convolutional models; always the local one for the per-frame
    /// baselines, whose features are heights above the floor (the published
    /// placement moves the floor by metres).
    pub fn placement(&self, kind: ModelKind) -> Placement {
        if kind.joints().is_some() {
            Placement::Local
        } else {
            self.augment.placement
        }
    }

    /// The augmentation `kind` trains with (see `placement`).
    pub fn augment_for(&self, kind: ModelKind) -> Augment {
        Augment {
            placement: self.placement(kind),
            ..self.augment.clone()
        }
    }

    pub fn from_toml(text: &str, path: &Path) -> Result<TrainConfig, ModelError> {
        toml::from_str(text).map_err(|e| ModelError::File {
            path: path.display().to_string(),
            what: format!("not a training configuration: {e}"),
        })
    }
}
