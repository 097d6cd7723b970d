//! Training on a dataset's training split: 240-frame windows regenerated with
//! fresh augmentation every epoch on a separate thread (so the network never
//! waits for data), MSLE (Ψ) or BCE (contact models) with Adam, validation F1
//! every N steps with the best checkpoint kept, a resumable last checkpoint, a
//! JSONL metrics log, and determinism from one seed.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, sync_channel};
use std::time::Instant;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use underfoot_dataset::ContactParams;
use underfoot_drivers::body::SEGMENT_COUNT;
use underfoot_drivers::skeleton::Skeleton;

use crate::augment::{Augment, Placement, SkeletonBasis, Window};
use crate::backend::Backend;
use crate::data::{Data, ORIENTATION_CHANNELS, POSITION_CHANNELS, TakeData, VGRF_CHANNELS};
use crate::error::{ModelError, io_error};
use crate::metrics::{Confusion, confusion};
use crate::model::{CheckpointMeta, ModelKind, Network, Trained, network_input, save_checkpoint};
use crate::network::{CONTACT_OUTPUTS, Init, VGRF_OUTPUTS};
use crate::thresholds::Thresholds;
use crate::whiten::Whitening;
use underfoot_drivers::CELL_COUNT;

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
    /// unless told (in the demo's 7-minute run they reached test F1 0.962 and
    /// vGRF RMSE 7.8 % BW, the published Xavier normal 0.954 and 13.0 %; see
    /// README).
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

/// A training window: take index and start frame.
type Slot = (usize, usize);

struct Batch {
    input: Vec<f32>,
    target: Vec<f32>,
    /// 1 where the target was measured, 0 where the insole's values were
    /// invented (same shape as `target`).
    mask: Vec<f32>,
    rows: usize,
    epoch: usize,
}

/// The frames of take `t` held out for validation, as (start, end) ranges:
/// what validation scores, `cfg.window` frames from each start (and at least
/// the split's window), clipped to the take.
fn held_out(data: &Data, t: &TakeData, cfg: &TrainConfig) -> Vec<(usize, usize)> {
    data.validation
        .iter()
        .filter(|w| w.subject == t.subject && w.take == t.take)
        .map(|w| {
            let end = w.start_frame + w.frames.max(cfg.window);
            (w.start_frame.min(t.frames), end.min(t.frames))
        })
        .collect()
}

/// Whether a training window at `start` overlaps a held-out range.
fn overlaps(held: &[(usize, usize)], start: usize, window: usize) -> bool {
    held.iter().any(|&(a, b)| start < b && a < start + window)
}

/// Validation windows and the training windows' grid, none overlapping a
/// validation window.
fn windows(data: &Data, cfg: &TrainConfig) -> (Vec<Slot>, Vec<Slot>) {
    let mut val = Vec::new();
    for w in &data.validation {
        if let Some(i) = data
            .takes
            .iter()
            .position(|t| t.subject == w.subject && t.take == w.take && t.split == "train")
            && w.start_frame + cfg.window <= data.takes[i].frames
        {
            val.push((i, w.start_frame));
        }
    }
    let mut train = Vec::new();
    for (i, t) in data.takes.iter().enumerate() {
        if t.split != "train" {
            continue;
        }
        let held = held_out(data, t, cfg);
        let mut s = 0;
        while s + cfg.window <= t.frames {
            if !overlaps(&held, s, cfg.window) {
                train.push((i, s));
            }
            s += cfg.stride.max(1);
        }
    }
    (train, val)
}

/// The skeleton of a take, from its first frame (rest offsets do not depend on
/// the pose), for new-skeleton augmentation.
fn take_skeleton(t: &TakeData) -> Option<Skeleton> {
    if t.orientations.len() < ORIENTATION_CHANNELS || t.positions.len() < POSITION_CHANNELS {
        return None;
    }
    let q: Vec<glam::Quat> = (0..SEGMENT_COUNT)
        .map(|s| {
            let o = &t.orientations[4 * s..4 * s + 4];
            glam::Quat::from_xyzw(o[1], o[2], o[3], o[0])
        })
        .collect();
    let p: Vec<glam::Vec3> = (0..SEGMENT_COUNT)
        .map(|s| glam::Vec3::from_slice(&t.positions[3 * s..3 * s + 3]))
        .collect();
    Skeleton::from_pose(&q, &p).ok()
}

/// Cuts, augments and featurises one window (also used for validation,
/// without augmentation).
#[allow(clippy::too_many_arguments)]
fn prepare(
    kind: ModelKind,
    t: &TakeData,
    skeleton: Option<&Skeleton>,
    basis: Option<&SkeletonBasis>,
    start: usize,
    cfg: &TrainConfig,
    augment: &Augment,
    rng: &mut ChaCha8Rng,
) -> Prepared {
    let n = cfg.window;
    let mut w = Window {
        positions: t.positions[start * POSITION_CHANNELS..(start + n) * POSITION_CHANNELS].to_vec(),
        orientations: &t.orientations
            [start * ORIENTATION_CHANNELS..(start + n) * ORIENTATION_CHANNELS],
        skeleton,
        basis,
        vgrf: t.vgrf[start * VGRF_CHANNELS..(start + n) * VGRF_CHANNELS].to_vec(),
        contact: t.contact[start..start + n].to_vec(),
        measured: t.measured[start..start + n].to_vec(),
    };
    augment.apply(&mut w, rng);
    let (mut input, _) = network_input(kind, &w.positions, n, augment.placement.input());
    if kind.joints().is_none() {
        augment.translate(&mut input, rng);
    }
    let one = |b: bool| if b { 1.0 } else { 0.0 };
    let (target, mask) = if kind == ModelKind::Vgrf {
        let mask = w
            .measured
            .iter()
            .flat_map(|m| m.iter().flat_map(|&s| [one(s); CELL_COUNT]))
            .collect();
        (w.vgrf, mask)
    } else {
        (
            w.contact
                .iter()
                .flat_map(|c| c.iter().map(|&b| one(b)))
                .collect(),
            // A label rests on both feet within Γ's reach (see
            // `TakeData::label_mask`): the same for all four, so mirroring
            // leaves the mask as it is.
            t.label_mask(start..start + n)
                .iter()
                .flat_map(|m| m.map(one))
                .collect(),
        )
    };
    Prepared {
        input,
        target,
        mask,
    }
}

/// One window ready for the network: its input, target and target mask.
struct Prepared {
    input: Vec<f32>,
    target: Vec<f32>,
    mask: Vec<f32>,
}

/// The training takes' frames outside the validation windows, as (take,
/// frames) spans: what the thresholds baseline is fitted on.
fn training_spans<'a>(
    data: &'a Data,
    cfg: &TrainConfig,
) -> Vec<(&'a TakeData, std::ops::Range<usize>)> {
    let mut spans = Vec::new();
    for t in data.split("train") {
        let mut held = held_out(data, t, cfg);
        held.sort_unstable();
        let mut at = 0;
        for (a, b) in held {
            if a > at {
                spans.push((t, at..a));
            }
            at = at.max(b);
        }
        if at < t.frames {
            spans.push((t, at..t.frames));
        }
    }
    spans
}

/// Every take's skeleton and the basis of new skeletons.
type SkeletonSources = (Vec<Option<Skeleton>>, Option<SkeletonBasis>);

/// Every take's skeleton and the basis of new skeletons (from one skeleton
/// per training subject), for the augmentation.
fn skeleton_sources(data: &Data) -> SkeletonSources {
    let skeletons: Vec<Option<Skeleton>> = data.takes.iter().map(take_skeleton).collect();
    let mut seen = std::collections::BTreeSet::new();
    let captured: Vec<Skeleton> = data
        .takes
        .iter()
        .zip(&skeletons)
        .filter(|(t, s)| t.split == "train" && s.is_some() && seen.insert(t.subject.clone()))
        .filter_map(|(_, s)| s.clone())
        .collect();
    let basis = SkeletonBasis::new(&captured);
    (skeletons, basis)
}

/// `count` augmented training windows drawn with their own seed (so that a
/// resumed run finds the same ones), for the statistics that set up a fresh
/// network: the whitening and the outputs' starting point.
fn sample_windows(
    kind: ModelKind,
    data: &Data,
    train: &[Slot],
    cfg: &TrainConfig,
    (skeletons, basis): &SkeletonSources,
    count: usize,
) -> Vec<Vec<f32>> {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x5748_4954_454e);
    let mut slots = train.to_vec();
    slots.shuffle(&mut rng);
    slots
        .iter()
        .take(count.max(1))
        .map(|&(i, s)| {
            let t = &data.takes[i];
            prepare(
                kind,
                t,
                skeletons[i].as_ref(),
                basis.as_ref(),
                s,
                cfg,
                &cfg.augment_for(kind),
                &mut rng,
            )
            .input
        })
        .collect()
}

/// The loss-optimal constant output of each channel over the training takes,
/// as a pre-activation: softplus⁻¹ of the MSLE-optimal load
/// (e^mean(ln(1 + f)) - 1) for Ψ, the logit of the contact rate for Ours-C.
fn output_start(kind: ModelKind, data: &Data) -> Vec<f32> {
    let (outputs, floor) = match kind {
        ModelKind::Vgrf => (VGRF_OUTPUTS, 1e-4),
        _ => (CONTACT_OUTPUTS, 1e-3),
    };
    let mut sum = vec![0.0f64; outputs];
    let mut frames = 0usize;
    for t in data.split("train") {
        frames += t.frames;
        if kind == ModelKind::Vgrf {
            for row in t.vgrf.chunks_exact(VGRF_CHANNELS) {
                for (s, &f) in sum.iter_mut().zip(row) {
                    *s += f64::from(f.max(0.0)).ln_1p();
                }
            }
        } else {
            for c in &t.contact {
                for (s, &b) in sum.iter_mut().zip(c) {
                    *s += f64::from(u8::from(b));
                }
            }
        }
    }
    sum.iter()
        .map(|&s| {
            let mean = s / frames.max(1) as f64;
            let pre = if kind == ModelKind::Vgrf {
                // softplus⁻¹(f) = ln(e^f - 1).
                mean.exp_m1().max(floor).exp_m1().ln()
            } else {
                let p = mean.clamp(floor, 1.0 - floor);
                (p / (1.0 - p)).ln()
            };
            pre as f32
        })
        .collect()
}

/// The seed of one random stream of a run: the epoch's order (`batch` 0) or
/// one batch's augmentation (`batch` = index + 1), or the dropout of a step.
fn stream_seed(seed: u64, epoch: usize, batch: usize) -> u64 {
    // SplitMix64's finaliser over the three numbers: nearby epochs and
    // batches get unrelated streams.
    let mut z = seed
        ^ (epoch as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ (batch as u64).wrapping_mul(0xd1b5_4a32_d192_ed03);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Runs the data thread: every epoch shuffles the windows (seeded by the epoch)
/// and sends augmented batches; starts at (`epoch`, `batch`) when resuming.
fn spawn_batches(
    kind: ModelKind,
    data: std::sync::Arc<Data>,
    train: Vec<Slot>,
    cfg: TrainConfig,
    (skeletons, basis): SkeletonSources,
    start: (usize, usize),
) -> Receiver<Batch> {
    let (tx, rx) = sync_channel(cfg.prefetch.max(1));
    std::thread::spawn(move || {
        let augment = cfg.augment_for(kind);
        let held: Vec<Vec<(usize, usize)>> = data
            .takes
            .iter()
            .map(|t| held_out(&data, t, &cfg))
            .collect();
        for epoch in start.0..cfg.max_epochs {
            let mut rng = ChaCha8Rng::seed_from_u64(stream_seed(cfg.seed, epoch, 0));
            let mut order = train.clone();
            // A random phase of the window grid, then a random order.
            let phase = if cfg.stride > 1 {
                rand::Rng::random_range(&mut rng, 0..cfg.stride)
            } else {
                0
            };
            for slot in &mut order {
                let t = &data.takes[slot.0];
                let shifted = slot.1 + phase;
                // The phase must not move a window into a held-out one.
                if shifted + cfg.window <= t.frames && !overlaps(&held[slot.0], shifted, cfg.window)
                {
                    slot.1 = shifted;
                }
            }
            order.shuffle(&mut rng);
            for (index, chunk) in order.chunks(cfg.batch_size.max(1)).enumerate() {
                if epoch == start.0 && index < start.1 {
                    continue;
                }
                // Each batch has its own stream, so that a resumed run that
                // skips to batch `index` draws what the uninterrupted one drew.
                let mut rng = ChaCha8Rng::seed_from_u64(stream_seed(cfg.seed, epoch, index + 1));
                let mut batch = Batch {
                    input: Vec::new(),
                    target: Vec::new(),
                    mask: Vec::new(),
                    rows: chunk.len(),
                    epoch,
                };
                for &(i, s) in chunk {
                    let p = prepare(
                        kind,
                        &data.takes[i],
                        skeletons[i].as_ref(),
                        basis.as_ref(),
                        s,
                        &cfg,
                        &augment,
                        &mut rng,
                    );
                    batch.input.extend(p.input);
                    batch.target.extend(p.target);
                    batch.mask.extend(p.mask);
                }
                if tx.send(batch).is_err() {
                    return;
                }
            }
        }
    });
    rx
}

/// Validation F1 of a model on the validation windows (contacts from Ψ by Γ).
pub fn validation_f1(
    trained: &Trained,
    data: &Data,
    val: &[Slot],
    cfg: &TrainConfig,
    params: &ContactParams,
    device: &Device,
) -> f64 {
    let mut c = Confusion::default();
    for &(i, s) in val {
        let t = &data.takes[i];
        let positions = &t.positions[s * POSITION_CHANNELS..(s + cfg.window) * POSITION_CHANNELS];
        let est = trained.estimate(positions, cfg.window, params, device);
        let mask = t.label_mask(s..s + cfg.window);
        c.add(confusion(
            &est.contact,
            &t.contact[s..s + cfg.window],
            0,
            Some(&mask),
        ));
    }
    c.f1()
}

/// The loss over the measured targets only (`mask` 1), averaged over them.
fn loss_of(kind: ModelKind, raw: Tensor<3>, target: Tensor<3>, mask: Tensor<3>) -> Tensor<1> {
    let per_output = if kind == ModelKind::Vgrf {
        // MSLE: (ln(1 + f) - ln(1 + f̂))².
        let f = crate::network::softplus(raw);
        (f.log1p() - target.log1p()).powi_scalar(2)
    } else {
        // Binary cross-entropy on logits, in its overflow-free form.
        let x = raw;
        x.clone().clamp_min(0.0) - x.clone() * target + x.abs().neg().exp().log1p()
    };
    let counted = mask.clone().sum().clamp_min(1.0);
    (per_output * mask).sum() / counted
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

fn log_line(path: &Path, value: &serde_json::Value) -> Result<(), ModelError> {
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(io_error(path))?;
    writeln!(f, "{value}").map_err(io_error(path))
}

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
    std::fs::create_dir_all(run_dir).map_err(io_error(run_dir))?;
    let paths = RunPaths {
        dir: run_dir.to_path_buf(),
    };
    if !resume && paths.metrics().exists() {
        // A fresh run in an old folder: its log starts over with it.
        std::fs::remove_file(paths.metrics()).map_err(io_error(&paths.metrics()))?;
    }
    let started = Instant::now();
    let params = ContactParams::default();
    let (train_slots, val_slots) = windows(&data, cfg);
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
    let config_json = serde_json::to_value(cfg).ok();
    let meta = |step: usize, epoch: usize, f1: Option<f64>, thresholds: Option<Thresholds>| {
        CheckpointMeta {
            kind,
            underfoot_version: env!("CARGO_PKG_VERSION").to_string(),
            step,
            epoch,
            validation_f1: f1,
            config: config_json.clone(),
            thresholds,
            source: source.to_string(),
            input: cfg.placement(kind).input(),
        }
    };
    let device = cfg.backend.device();
    if kind == ModelKind::Thresholds {
        let spans = training_spans(&data, cfg);
        let (th, train_f1) = Thresholds::fit(&spans, cfg.threshold_grid, cfg.threshold_levels);
        let trained = Trained::Thresholds(th);
        let f1 = validation_f1(&trained, &data, &val_slots, cfg, &params, &device);
        save_checkpoint(&paths.best(), &meta(0, 0, Some(f1), Some(th)), None)?;
        log_line(
            &paths.metrics(),
            &serde_json::json!({"step": 0, "train_f1": train_f1, "validation_f1": f1,
                "height_m": th.height_m, "displacement_m": th.displacement_m}),
        )?;
        return Ok(TrainSummary {
            kind,
            steps: 0,
            epochs: 0,
            best_f1: f1,
            best_step: 0,
            final_loss: 1.0 - train_f1,
            seconds: started.elapsed().as_secs_f64(),
            training_windows: train_slots.len(),
            validation_windows: val_slots.len(),
            best: paths.best(),
        });
    }
    let train_device = device.clone().autodiff();
    train_device.seed(cfg.seed);
    let mut net = Network::with_init(kind, cfg.init, &train_device).expect("a network kind");
    let conv = kind.joints().is_none();
    let sources = skeleton_sources(&data);
    let sample = if conv && (cfg.whiten || cfg.start_outputs) {
        sample_windows(kind, &data, &train_slots, cfg, &sources, cfg.whiten_windows)
    } else {
        Vec::new()
    };
    let whitening = if conv && cfg.whiten {
        Whitening::estimate(&sample, 2)
    } else {
        None
    };
    let first = whitening.as_ref().map(|w| w.tensors(&train_device));
    if conv && cfg.start_outputs {
        let rows = sample.len().min(cfg.batch_size.max(1));
        let input: Vec<f32> = sample[..rows].concat();
        let x = Tensor::<3>::from_data(
            TensorData::new(input, [rows, cfg.window, crate::network::INPUT_CHANNELS]),
            &train_device,
        );
        net = net.start_outputs_at(x, first.as_ref(), &output_start(kind, &data));
    }
    let mut optim = AdamConfig::new()
        .with_beta_1(cfg.beta_1)
        .with_beta_2(cfg.beta_2)
        .with_epsilon(cfg.epsilon)
        .init();
    let (mut step, mut start) = (0usize, (0usize, 0usize));
    let (mut best_f1, mut best_step) = (f64::NEG_INFINITY, 0usize);
    if resume && paths.last().exists() {
        let (m, t) = crate::model::load_checkpoint(&paths.last(), &train_device)?;
        if m.kind != kind {
            return Err(ModelError::Checkpoint {
                path: paths.last().display().to_string(),
                what: format!("is a {} run, not {}", m.kind.name(), kind.name()),
            });
        }
        let input = cfg.placement(kind).input();
        if conv && m.input != input {
            return Err(ModelError::Checkpoint {
                path: paths.last().display().to_string(),
                what: format!(
                    "was trained on {} positions and this configuration's placement gives {}: resume with the run's own augment.placement",
                    m.input.name(),
                    input.name()
                ),
            });
        }
        let Trained::Network(_, n, _) = t else {
            unreachable!("network kinds load as networks")
        };
        net = if paths.training_state().exists() {
            crate::model::load_weights(&paths.training_state(), kind, &train_device)?
        } else {
            n.unfold(whitening.as_ref())
        };
        if paths.optimiser().exists() {
            let record = burn::optim::OptimizerRecord::load(paths.optimiser()).map_err(|e| {
                ModelError::Checkpoint {
                    path: paths.optimiser().display().to_string(),
                    what: e.to_string(),
                }
            })?;
            optim = optim.load_record(record);
        }
        step = m.step;
        let per_epoch = train_slots.len().div_ceil(cfg.batch_size.max(1));
        start = (step / per_epoch, step % per_epoch);
        if let Ok((b, _)) = crate::model::load_checkpoint(&paths.best(), &device) {
            best_f1 = b.validation_f1.unwrap_or(f64::NEG_INFINITY);
            best_step = b.step;
        }
    }
    let per_epoch = train_slots.len().div_ceil(cfg.batch_size.max(1));
    let total_steps = cfg
        .max_steps
        .unwrap_or(usize::MAX)
        .min(per_epoch.saturating_mul(cfg.max_epochs));
    let data = std::sync::Arc::new(data);
    let batches = spawn_batches(
        kind,
        data.clone(),
        train_slots.clone(),
        cfg.clone(),
        sources,
        start,
    );
    let mut loss_avg = f64::NAN;
    let mut epoch = start.0;
    let (outputs, channels) = match kind {
        ModelKind::Vgrf => (VGRF_OUTPUTS, crate::network::INPUT_CHANNELS),
        _ => (
            CONTACT_OUTPUTS,
            kind.joints().map_or(POSITION_CHANNELS, |j| j.channels()),
        ),
    };
    let run_start = Instant::now();
    let steps_before = step;
    let mut last_validated = step;
    loop {
        let out_of_time = cfg
            .max_seconds
            .is_some_and(|s| run_start.elapsed().as_secs_f64() >= s);
        let batch = if step >= total_steps || out_of_time {
            None
        } else {
            batches.recv().ok()
        };
        let done = batch.is_none();
        if let Some(b) = batch {
            epoch = b.epoch;
            let x = Tensor::<3>::from_data(
                TensorData::new(b.input, [b.rows, cfg.window, channels]),
                &train_device,
            );
            let y = Tensor::<3>::from_data(
                TensorData::new(b.target, [b.rows, cfg.window, outputs]),
                &train_device,
            );
            let mask = Tensor::<3>::from_data(
                TensorData::new(b.mask, [b.rows, cfg.window, outputs]),
                &train_device,
            );
            // Dropout's masks come from the device's generator: seeded per
            // step, a resumed run draws the uninterrupted run's masks.
            train_device.seed(stream_seed(cfg.seed, usize::MAX, step));
            let loss = loss_of(kind, net.forward_raw_whitened(x, first.as_ref()), y, mask);
            let value = f64::from(loss.clone().into_scalar::<f32>());
            let grads = GradientsParams::from_grads(loss.backward(), &net);
            let ramp = if cfg.warmup_steps == 0 {
                1.0
            } else {
                ((step + 1) as f64 / cfg.warmup_steps as f64).min(1.0)
            };
            net = optim.step(cfg.learning_rate * ramp, net, grads);
            step += 1;
            loss_avg = if loss_avg.is_nan() {
                value
            } else {
                0.95 * loss_avg + 0.05 * value
            };
        }
        let validate = done || step.is_multiple_of(cfg.validate_every.max(1));
        let mut f1 = None;
        if validate && step > steps_before && step != last_validated {
            last_validated = step;
            let trained = Trained::Network(
                kind,
                net.valid().fold(whitening.as_ref()),
                cfg.placement(kind).input(),
            );
            let v = validation_f1(&trained, &data, &val_slots, cfg, &params, &device);
            f1 = Some(v);
            let Trained::Network(_, valid_net, _) = trained else {
                unreachable!()
            };
            if v > best_f1 {
                best_f1 = v;
                best_step = step;
                save_checkpoint(
                    &paths.best(),
                    &meta(step, epoch, Some(v), None),
                    Some(&valid_net),
                )?;
            }
            crate::model::save_weights(&paths.training_state(), kind, &net.valid())?;
            save_checkpoint(
                &paths.last(),
                &meta(step, epoch, Some(v), None),
                Some(&valid_net),
            )?;
            optim
                .to_record()
                .save(paths.optimiser())
                .map_err(|e| ModelError::Checkpoint {
                    path: paths.optimiser().display().to_string(),
                    what: e.to_string(),
                })?;
            log_line(
                &paths.metrics(),
                &serde_json::json!({"step": step, "epoch": epoch, "loss": loss_avg,
                    "validation_f1": v, "best_f1": best_f1,
                    "elapsed_s": started.elapsed().as_secs_f64()}),
            )?;
        }
        let elapsed = run_start.elapsed().as_secs_f64();
        let estimate = match cfg.max_seconds {
            Some(s) if step > steps_before && elapsed > 0.0 => {
                let rate = (step - steps_before) as f64 / elapsed;
                total_steps.min(steps_before + (rate * s) as usize)
            }
            _ => total_steps,
        };
        progress(&Progress {
            step,
            epoch,
            loss: loss_avg,
            validation_f1: f1,
            best_f1: best_f1.is_finite().then_some(best_f1),
            elapsed_s: started.elapsed().as_secs_f64(),
            total_steps: estimate.max(step),
        });
        if done {
            break;
        }
    }
    Ok(TrainSummary {
        kind,
        steps: step,
        epochs: epoch + 1,
        best_f1,
        best_step,
        final_loss: loss_avg,
        seconds: started.elapsed().as_secs_f64(),
        training_windows: train_slots.len(),
        validation_windows: val_slots.len(),
        best: paths.best(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn take(split: &str, frames: usize, load: impl Fn(usize) -> f32) -> TakeData {
        TakeData {
            subject: "S1".into(),
            take: "walk".into(),
            activity: "walk".into(),
            split: split.into(),
            insole_size: 5,
            weight_kg: 70.0,
            frames,
            positions: vec![0.0; frames * POSITION_CHANNELS],
            orientations: vec![0.0; frames * ORIENTATION_CHANNELS],
            vgrf: (0..frames * VGRF_CHANNELS).map(&load).collect(),
            contact: (0..frames)
                .map(|k| [k % 2 == 0, k % 4 == 0, true, false])
                .collect(),
            cop_mm: vec![[[f32::NAN; 2]; 2]; frames],
            measured: vec![[true; 2]; frames],
        }
    }

    #[test]
    fn outputs_start_at_the_training_takes_optimal_constants() {
        // Cell 0 of every frame carries 0 or e - 1 BW in turn: the MSLE-optimal
        // constant is e^(1/2) - 1; every other cell a constant 0.05 BW. The test
        // take's loads must not count.
        let load = |i: usize| match (i % VGRF_CHANNELS, (i / VGRF_CHANNELS) % 2) {
            (0, 0) => 0.0,
            (0, _) => std::f32::consts::E - 1.0,
            _ => 0.05,
        };
        let data = Data {
            takes: vec![take("train", 10, load), take("test", 10, |_| 3.0)],
            validation: Vec::new(),
        };
        let pre = output_start(ModelKind::Vgrf, &data);
        let softplus = |x: f32| x.exp().ln_1p();
        assert_eq!(pre.len(), VGRF_OUTPUTS);
        assert!(
            (softplus(pre[0]) - (0.5f32.exp() - 1.0)).abs() < 1e-5,
            "{}",
            pre[0]
        );
        for &p in &pre[1..] {
            assert!((softplus(p) - 0.05).abs() < 1e-6, "{p}");
        }
        // Contacts: logits of the rates 5/10, 3/10, 1 and 0 over the 10
        // training frames, the certain ones held at 0.999 and 0.001.
        let logit = |p: f64| (p / (1.0 - p)).ln() as f32;
        let pre = output_start(ModelKind::Contacts, &data);
        let want = [logit(0.5), logit(0.3), logit(0.999), logit(0.001)];
        for (p, w) in pre.iter().zip(want) {
            assert!((p - w).abs() < 1e-5, "{pre:?}");
        }
    }

    #[test]
    fn per_frame_baselines_keep_the_local_placement() {
        let cfg = TrainConfig::default();
        assert_eq!(cfg.placement(ModelKind::Vgrf), Placement::Published);
        assert_eq!(cfg.placement(ModelKind::Contacts), Placement::Published);
        for kind in [ModelKind::LinearFeet, ModelKind::Linear, ModelKind::Mlp] {
            assert_eq!(cfg.augment_for(kind).placement, Placement::Local);
        }
    }

    #[test]
    fn the_loss_leaves_invented_targets_out() {
        let device = crate::backend::Backend::Flex.device();
        let t = |v: Vec<f32>| Tensor::<3>::from_data(TensorData::new(v, [1, 2, 2]), &device);
        // Pre-activations 0 (softplus: ln 2 BW); the second target of frame 0
        // was invented (mask 0) and would dominate the loss if it counted.
        let loss = loss_of(
            ModelKind::Vgrf,
            t(vec![0.0; 4]),
            t(vec![0.5, 100.0, 0.5, 0.5]),
            t(vec![1.0, 0.0, 1.0, 1.0]),
        );
        let value = f64::from(loss.into_scalar::<f32>());
        let want = ((1.0 + 2f64.ln()).ln() - 1.5f64.ln()).powi(2);
        assert!((value - want).abs() < 1e-6, "{value} vs {want}");
        // BCE on logits 0 is ln 2 per counted label, whatever the others say.
        let bce = loss_of(
            ModelKind::Contacts,
            t(vec![0.0; 4]),
            t(vec![1.0, 0.0, 1.0, 0.0]),
            t(vec![1.0, 1.0, 0.0, 0.0]),
        );
        let value = f64::from(bce.into_scalar::<f32>());
        assert!((value - 2f64.ln()).abs() < 1e-6, "{value}");
    }
}
