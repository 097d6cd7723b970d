//! A run's starting point: a fresh network (whitened conv 1, outputs at their
//! loss-optimal constants) or the last checkpoint of a resumed run, with its
//! optimiser state and the batch to continue from.

use burn::optim::{AdamConfig, ModuleOptimizer};
use burn::tensor::{Device, Tensor, TensorData};
use underfoot_dataset::Split;

use super::run::Run;
use super::windows::{SkeletonSources, sample_windows};
use crate::data::{Data, VGRF_CHANNELS};
use crate::error::ModelError;
use crate::model::{ModelKind, Network, Trained};
use crate::network::{CONTACT_OUTPUTS, VGRF_OUTPUTS};
use crate::whiten::{FirstLayer, Whitening};

/// Where the loop starts.
pub(super) struct Start {
    pub(super) net: Network,
    pub(super) optim: ModuleOptimizer,
    pub(super) whitening: Option<Whitening>,
    pub(super) first: Option<FirstLayer>,
    pub(super) step: usize,
    /// (epoch, batch) the data thread starts at.
    pub(super) batch: (usize, usize),
    /// The best validation F1 so far and its step.
    pub(super) best: (f64, usize),
}

/// A fresh network on `train_device` (seeded by the configuration), set up
/// from `sources`' sample windows, then, with `resume` and a last
/// checkpoint, that checkpoint's weights, optimiser and step.
pub(super) fn start(
    run: &Run,
    data: &Data,
    sources: &SkeletonSources,
    resume: bool,
    train_device: &Device,
) -> Result<Start, ModelError> {
    let (kind, cfg) = (run.kind, &run.cfg);
    train_device.seed(cfg.seed);
    let mut net = Network::with_init(kind, cfg.init, train_device).expect("a network kind");
    let conv = kind.joints().is_none();
    let sample = if conv && (cfg.whiten || cfg.start_outputs) {
        sample_windows(
            kind,
            data,
            &run.train_slots,
            cfg,
            sources,
            cfg.whiten_windows,
        )
    } else {
        Vec::new()
    };
    let whitening = if conv && cfg.whiten {
        Whitening::estimate(&sample, 2)
    } else {
        None
    };
    let first = whitening.as_ref().map(|w| w.tensors(train_device));
    if conv && cfg.start_outputs {
        let rows = sample.len().min(cfg.batch_size.max(1));
        let input: Vec<f32> = sample[..rows].concat();
        let x = Tensor::<3>::from_data(
            TensorData::new(input, [rows, cfg.window, crate::network::INPUT_CHANNELS]),
            train_device,
        );
        net = net.start_outputs_at(x, first.as_ref(), &output_start(kind, data))?;
    }
    let optim = AdamConfig::new()
        .with_beta_1(cfg.beta_1)
        .with_beta_2(cfg.beta_2)
        .with_epsilon(cfg.epsilon)
        .init();
    let mut start = Start {
        net,
        optim,
        whitening,
        first,
        step: 0,
        batch: (0, 0),
        best: (f64::NEG_INFINITY, 0),
    };
    if resume && run.paths.last().exists() {
        start = resume_from_last(run, start, train_device)?;
    }
    Ok(start)
}

/// Replaces the fresh network and optimiser by the run's last ones.
fn resume_from_last(run: &Run, mut s: Start, train_device: &Device) -> Result<Start, ModelError> {
    let (kind, cfg, paths) = (run.kind, &run.cfg, &run.paths);
    let (m, t) = crate::model::load_checkpoint(&paths.last(), train_device)?;
    if m.kind != kind {
        return Err(ModelError::Checkpoint {
            path: paths.last().display().to_string(),
            what: format!("is a {} run, not {}", m.kind.name(), kind.name()),
        });
    }
    if let Some(was) = m
        .provenance
        .as_ref()
        .filter(|p| !p.same_data(&run.provenance))
    {
        return Err(ModelError::Checkpoint {
            path: paths.last().display().to_string(),
            what: format!(
                "started on {}; this run's data is {}: resume on the data it started on, or train a fresh run (without --resume)",
                was.describe(),
                run.provenance.describe()
            ),
        });
    }
    let input = cfg.placement(kind).input();
    if kind.joints().is_none() && m.input != input {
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
    s.net = if paths.training_state().exists() {
        crate::model::load_weights(&paths.training_state(), kind, train_device)?
    } else {
        n.unfold(s.whitening.as_ref())?
    };
    if paths.optimiser().exists() {
        let record = burn::optim::OptimizerRecord::load(paths.optimiser()).map_err(|e| {
            ModelError::Checkpoint {
                path: paths.optimiser().display().to_string(),
                what: e.to_string(),
            }
        })?;
        s.optim = s.optim.load_record(record);
    }
    s.step = m.step;
    let per_epoch = run.train_slots.len().div_ceil(cfg.batch_size.max(1));
    s.batch = (s.step / per_epoch, s.step % per_epoch);
    if let Ok((b, _)) = crate::model::load_checkpoint(&paths.best(), &run.device) {
        s.best = (b.validation_f1.unwrap_or(f64::NEG_INFINITY), b.step);
    }
    Ok(s)
}

/// The loss-optimal constant output of each channel over the training takes,
/// as a pre-activation: softplus⁻¹ of the MSLE-optimal load
/// (e^mean(ln(1 + f)) - 1) for Ψ, the logit of the contact rate for Ours-C.
pub(super) fn output_start(kind: ModelKind, data: &Data) -> Vec<f32> {
    let (outputs, floor) = match kind {
        ModelKind::Vgrf => (VGRF_OUTPUTS, 1e-4),
        _ => (CONTACT_OUTPUTS, 1e-3),
    };
    let mut sum = vec![0.0f64; outputs];
    let mut frames = 0usize;
    for t in data.split(Split::Train) {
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
