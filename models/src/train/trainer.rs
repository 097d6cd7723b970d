//! The training loop: batches from the data thread through the network and
//! Adam, the validation F1 every N steps with the best and last checkpoints
//! kept, the metrics log, and the progress reports.

use std::sync::Arc;
use std::sync::mpsc::Receiver;
use std::time::Instant;

use burn::module::Module;
use burn::optim::GradientsParams;
use burn::tensor::{Device, Tensor, TensorData};

use super::batches::{Batch, spawn_batches, stream_seed};
use super::init::Start;
use super::run::{Progress, Run, TrainSummary, log_line, validation_f1};
use crate::data::{Data, POSITION_CHANNELS};
use crate::error::ModelError;
use crate::metrics::{masked_mean, masked_msle};
use crate::model::{ModelKind, Trained, save_checkpoint};
use crate::network::{CONTACT_OUTPUTS, VGRF_OUTPUTS};

/// A run under way.
pub(super) struct Trainer {
    run: Run,
    data: Arc<Data>,
    s: Start,
    train_device: Device,
    batches: Receiver<Batch>,
    /// Steps in all, from the epochs and the step limit.
    total_steps: usize,
    epoch: usize,
    loss_avg: f64,
    /// (outputs, input channels) per frame.
    widths: (usize, usize),
    steps_before: usize,
    last_validated: usize,
    run_start: Instant,
}

/// The loss over the measured targets only (`mask` 1), averaged over them.
pub(super) fn loss_of(
    kind: ModelKind,
    raw: Tensor<3>,
    target: Tensor<3>,
    mask: Tensor<3>,
) -> Tensor<1> {
    if kind == ModelKind::Vgrf {
        masked_msle(crate::network::softplus(raw), target, mask)
    } else {
        // Binary cross-entropy on logits, in its overflow-free form.
        let x = raw;
        let bce = x.clone().clamp_min(0.0) - x.clone() * target + x.abs().neg().exp().log1p();
        masked_mean(bce, mask)
    }
}

impl Trainer {
    /// Starts the data thread at `s`'s batch.
    pub(super) fn new(
        run: Run,
        data: Data,
        sources: super::windows::SkeletonSources,
        s: Start,
        train_device: Device,
    ) -> Trainer {
        let cfg = &run.cfg;
        let kind = run.kind;
        let per_epoch = run.train_slots.len().div_ceil(cfg.batch_size.max(1));
        let total_steps = cfg
            .max_steps
            .unwrap_or(usize::MAX)
            .min(per_epoch.saturating_mul(cfg.max_epochs));
        let data = Arc::new(data);
        let batches = spawn_batches(
            kind,
            data.clone(),
            run.train_slots.clone(),
            cfg.clone(),
            sources,
            s.batch,
        );
        let widths = match kind {
            ModelKind::Vgrf => (VGRF_OUTPUTS, crate::network::INPUT_CHANNELS),
            _ => (
                CONTACT_OUTPUTS,
                kind.joints().map_or(POSITION_CHANNELS, |j| j.channels()),
            ),
        };
        Trainer {
            epoch: s.batch.0,
            steps_before: s.step,
            last_validated: s.step,
            run,
            data,
            s,
            train_device,
            batches,
            total_steps,
            loss_avg: f64::NAN,
            widths,
            run_start: Instant::now(),
        }
    }

    /// Trains until the epochs, the steps or the time run out, validating
    /// every `validate_every` steps and at the end.
    pub(super) fn run(
        mut self,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<TrainSummary, ModelError> {
        loop {
            let out_of_time = self
                .run
                .cfg
                .max_seconds
                .is_some_and(|s| self.run_start.elapsed().as_secs_f64() >= s);
            let batch = if self.s.step >= self.total_steps || out_of_time {
                None
            } else {
                self.batches.recv().ok()
            };
            let done = batch.is_none();
            if let Some(b) = batch {
                self = self.step(b);
            }
            let step = self.s.step;
            let validate = done || step.is_multiple_of(self.run.cfg.validate_every.max(1));
            let mut f1 = None;
            if validate && step > self.steps_before && step != self.last_validated {
                self.last_validated = step;
                f1 = Some(self.validate_and_save()?);
            }
            progress(&self.progress(f1));
            if done {
                break;
            }
        }
        let loss = self.loss_avg;
        Ok(self
            .run
            .summary(self.s.step, self.epoch + 1, self.s.best, loss))
    }

    /// One optimisation step on batch `b` (by value: Adam consumes the
    /// network and returns the stepped one).
    fn step(mut self, b: Batch) -> Trainer {
        let cfg = &self.run.cfg;
        let (outputs, channels) = self.widths;
        self.epoch = b.epoch;
        let x = Tensor::<3>::from_data(
            TensorData::new(b.input, [b.rows, cfg.window, channels]),
            &self.train_device,
        );
        let y = Tensor::<3>::from_data(
            TensorData::new(b.target, [b.rows, cfg.window, outputs]),
            &self.train_device,
        );
        let mask = Tensor::<3>::from_data(
            TensorData::new(b.mask, [b.rows, cfg.window, outputs]),
            &self.train_device,
        );
        // Dropout's masks come from the device's generator: seeded per
        // step, a resumed run draws the uninterrupted run's masks.
        self.train_device
            .seed(stream_seed(cfg.seed, usize::MAX, self.s.step));
        let raw = self.s.net.forward_raw_whitened(x, self.s.first.as_ref());
        let loss = loss_of(self.run.kind, raw, y, mask);
        let value = f64::from(loss.clone().into_scalar::<f32>());
        let grads = GradientsParams::from_grads(loss.backward(), &self.s.net);
        let ramp = if cfg.warmup_steps == 0 {
            1.0
        } else {
            ((self.s.step + 1) as f64 / cfg.warmup_steps as f64).min(1.0)
        };
        self.s.net = self
            .s
            .optim
            .step(cfg.learning_rate * ramp, self.s.net, grads);
        self.s.step += 1;
        self.loss_avg = if self.loss_avg.is_nan() {
            value
        } else {
            0.95 * self.loss_avg + 0.05 * value
        };
        self
    }

    /// The validation F1 now; the best checkpoint when it is the best so
    /// far, the last checkpoint, training state and optimiser always, and a
    /// line of the metrics log.
    fn validate_and_save(&mut self) -> Result<f64, ModelError> {
        let (run, s) = (&self.run, &mut self.s);
        let (kind, cfg, paths) = (run.kind, &run.cfg, &run.paths);
        let step = s.step;
        let trained = Trained::Network(
            kind,
            s.net.valid().fold(s.whitening.as_ref())?,
            cfg.placement(kind).input(),
        );
        let v = validation_f1(
            &trained,
            &self.data,
            &run.val_slots,
            cfg,
            &run.params,
            &run.device,
        )?;
        let Trained::Network(_, valid_net, _) = trained else {
            unreachable!()
        };
        if v > s.best.0 {
            s.best = (v, step);
            save_checkpoint(
                &paths.best(),
                &run.meta(step, self.epoch, Some(v), None),
                Some(&valid_net),
            )?;
        }
        crate::model::save_weights(&paths.training_state(), kind, &s.net.valid())?;
        save_checkpoint(
            &paths.last(),
            &run.meta(step, self.epoch, Some(v), None),
            Some(&valid_net),
        )?;
        s.optim
            .to_record()
            .save(paths.optimiser())
            .map_err(|e| ModelError::Checkpoint {
                path: paths.optimiser().display().to_string(),
                what: e.to_string(),
            })?;
        log_line(
            &paths.metrics(),
            &serde_json::json!({"step": step, "epoch": self.epoch, "loss": self.loss_avg,
                "validation_f1": v, "best_f1": s.best.0,
                "elapsed_s": run.started.elapsed().as_secs_f64()}),
        )?;
        Ok(v)
    }

    /// The report after a step: with a time limit, the steps in all are
    /// estimated from this run's rate.
    fn progress(&self, f1: Option<f64>) -> Progress {
        let step = self.s.step;
        let elapsed = self.run_start.elapsed().as_secs_f64();
        let estimate = match self.run.cfg.max_seconds {
            Some(s) if step > self.steps_before && elapsed > 0.0 => {
                let rate = (step - self.steps_before) as f64 / elapsed;
                self.total_steps
                    .min(self.steps_before + (rate * s) as usize)
            }
            _ => self.total_steps,
        };
        let best = self.s.best.0;
        Progress {
            step,
            epoch: self.epoch,
            loss: self.loss_avg,
            validation_f1: f1,
            best_f1: best.is_finite().then_some(best),
            elapsed_s: self.run.started.elapsed().as_secs_f64(),
            total_steps: estimate.max(step),
        }
    }
}
