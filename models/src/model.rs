//! The models one can train, a trained model of any kind behind one type, and
//! its checkpoint: burnpack weights (`NAME.bpk`) beside a JSON description
//! (`NAME.json`: kind, training configuration, step, validation F1, sources).
//! The thresholds baseline has no weights: its JSON holds the thresholds.

use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::store::{BurnpackStore, ModuleSnapshot};
use burn::tensor::{Device, Tensor, TensorData};
use serde::{Deserialize, Serialize};
use underfoot_dataset::{ContactParams, contacts};
use underfoot_drivers::CELL_COUNT;

use crate::data::{POSITION_CHANNELS, VGRF_CHANNELS};
use crate::error::{ModelError, io_error};
use crate::frame_net::{FrameNet, Joints, frame_features};
use crate::network::{
    CONTACT_OUTPUTS, ConvNet, Init, InputConvention, RECEPTIVE_HALF, VGRF_OUTPUTS,
    centre_horizontally, values,
};
use crate::provenance::Provenance;
use crate::thresholds::Thresholds;
use crate::whiten::{FirstLayer, Whitening};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    /// Ψ: vGRFs, contacts by Γ.
    Vgrf,
    /// Ours-C: contacts directly.
    Contacts,
    LinearFeet,
    Linear,
    Mlp,
    Thresholds,
}

impl ModelKind {
    pub const ALL: [ModelKind; 6] = [
        ModelKind::Vgrf,
        ModelKind::Contacts,
        ModelKind::LinearFeet,
        ModelKind::Linear,
        ModelKind::Mlp,
        ModelKind::Thresholds,
    ];

    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Vgrf => "vgrf",
            ModelKind::Contacts => "contacts",
            ModelKind::LinearFeet => "linear-feet",
            ModelKind::Linear => "linear",
            ModelKind::Mlp => "mlp",
            ModelKind::Thresholds => "thresholds",
        }
    }

    /// The paper's name of the model.
    pub fn paper_name(self) -> &'static str {
        match self {
            ModelKind::Vgrf => "Ours (Ψ)",
            ModelKind::Contacts => "Ours-C",
            ModelKind::LinearFeet => "Linear-Feet",
            ModelKind::Linear => "Linear",
            ModelKind::Mlp => "MLP",
            ModelKind::Thresholds => "OT (thresholds)",
        }
    }

    pub fn joints(self) -> Option<Joints> {
        match self {
            ModelKind::LinearFeet => Some(Joints::Feet),
            ModelKind::Linear | ModelKind::Mlp => Some(Joints::All),
            _ => None,
        }
    }
}

impl std::str::FromStr for ModelKind {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Self, ModelError> {
        ModelKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                ModelError::Config(format!(
                    "unknown model {s:?} (vgrf, contacts, linear-feet, linear, mlp, thresholds)"
                ))
            })
    }
}

/// A network of any trainable kind. One value per model, moved rarely: its
/// size difference between variants does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Module, Debug)]
pub enum Network {
    Conv(ConvNet),
    Frame(FrameNet),
}

impl Network {
    pub fn new(kind: ModelKind, device: &Device) -> Option<Network> {
        Network::with_init(kind, Init::Burn, device)
    }

    /// A fresh network whose convolutional body is drawn as `init` says (the
    /// per-frame baselines always take burn's defaults).
    pub fn with_init(kind: ModelKind, init: Init, device: &Device) -> Option<Network> {
        Some(match kind {
            ModelKind::Vgrf => Network::Conv(ConvNet::with_init(VGRF_OUTPUTS, init, device)),
            ModelKind::Contacts => Network::Conv(ConvNet::with_init(CONTACT_OUTPUTS, init, device)),
            ModelKind::LinearFeet => {
                Network::Frame(FrameNet::linear(Joints::Feet.channels(), device))
            }
            ModelKind::Linear => Network::Frame(FrameNet::linear(Joints::All.channels(), device)),
            ModelKind::Mlp => Network::Frame(FrameNet::mlp(Joints::All.channels(), device)),
            ModelKind::Thresholds => return None,
        })
    }

    /// Pre-activation outputs of inputs `[batch, frames, channels]`.
    pub fn forward_raw(&self, input: Tensor<3>) -> Tensor<3> {
        self.forward_raw_whitened(input, None)
    }

    /// `forward_raw` with a convolutional network's conv 1 read in the
    /// whitened basis of `first` (training only; see `whiten`).
    pub fn forward_raw_whitened(&self, input: Tensor<3>, first: Option<&FirstLayer>) -> Tensor<3> {
        match self {
            Network::Conv(n) => n.forward_raw_whitened(input, first),
            Network::Frame(n) => n.forward_raw(input),
        }
    }

    /// The plain network of one trained in `whitening`'s basis (frame
    /// networks have no conv 1 and are returned as they are).
    pub fn fold(self, whitening: Option<&Whitening>) -> Result<Network, ModelError> {
        Ok(match (self, whitening) {
            (Network::Conv(n), Some(w)) => Network::Conv(w.fold(n)?),
            (n, _) => n,
        })
    }

    /// A fresh convolutional network started with the mean pre-activation
    /// `target` (see `ConvNet::start_outputs_at`); frame networks as they are.
    pub fn start_outputs_at(
        self,
        input: Tensor<3>,
        first: Option<&FirstLayer>,
        target: &[f32],
    ) -> Result<Network, ModelError> {
        Ok(match self {
            Network::Conv(n) => Network::Conv(n.start_outputs_at(input, first, target)?),
            n => n,
        })
    }

    /// The inverse of `fold`, for resuming.
    pub fn unfold(self, whitening: Option<&Whitening>) -> Result<Network, ModelError> {
        Ok(match (self, whitening) {
            (Network::Conv(n), Some(w)) => Network::Conv(w.unfold(n)?),
            (n, _) => n,
        })
    }
}

/// The network input of one sequence of positions (frames x 69): the positions
/// themselves for the convolutional models, raw or centred horizontally on the
/// first frame's pelvis as `input` says, features for the per-frame ones.
pub fn network_input(
    kind: ModelKind,
    positions: &[f32],
    frames: usize,
    input: InputConvention,
) -> (Vec<f32>, usize) {
    match kind.joints() {
        Some(j) => (frame_features(positions, frames, j), j.channels()),
        None => {
            let mut p = positions[..frames * POSITION_CHANNELS].to_vec();
            if input == InputConvention::Centred {
                centre_horizontally(&mut p);
            }
            (p, POSITION_CHANNELS)
        }
    }
}

/// Frames per inference chunk of a long sequence: bounded memory, and (for
/// centred inputs) local coordinates that stay local however far the take
/// wanders.
pub const CHUNK_FRAMES: usize = 240;

/// What a model says about a sequence.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    /// frames x 32 vGRFs (body weights), for Ψ only.
    pub vgrf: Option<Vec<f32>>,
    /// frames x (left heel, left toe, right heel, right toe).
    pub contact: Vec<[bool; 4]>,
}

/// A trained model, ready to estimate.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub enum Trained {
    Network(ModelKind, Network, InputConvention),
    Thresholds(Thresholds),
}

impl Trained {
    pub fn kind(&self) -> ModelKind {
        match self {
            Trained::Network(k, _, _) => *k,
            Trained::Thresholds(_) => ModelKind::Thresholds,
        }
    }

    /// Estimates vGRFs and contacts of one whole sequence (frames x 69 positions).
    pub fn estimate(
        &self,
        positions: &[f32],
        frames: usize,
        params: &ContactParams,
        device: &Device,
    ) -> Result<Estimate, ModelError> {
        let (kind, net, input) = match self {
            Trained::Thresholds(t) => {
                return Ok(Estimate {
                    vgrf: None,
                    contact: t.contacts(positions, frames),
                });
            }
            Trained::Network(k, n, c) => (*k, n, *c),
        };
        let raw = chunked_raw(kind, net, input, positions, frames, device)?;
        Ok(finish(kind, raw, frames, params))
    }

    /// `estimate` of many sequences of the same length (`frames` frames each,
    /// frames x 69 positions per sequence), the networks' inputs stacked into
    /// `[batch, frames, channels]` tensors of up to `ESTIMATE_BATCH` sequences
    /// and run once per batch: one forward pass per batch instead of one per
    /// sequence, which is what makes evaluating thousands of short chunks fast.
    /// Sequences longer than `CHUNK_FRAMES` go through `estimate` one by one
    /// (they would be chunked anyway).
    pub fn estimate_batch(
        &self,
        sequences: &[&[f32]],
        frames: usize,
        params: &ContactParams,
        device: &Device,
    ) -> Result<Vec<Estimate>, ModelError> {
        let (kind, net, input) = match self {
            Trained::Network(k, n, c) if frames <= CHUNK_FRAMES && frames > 0 => (*k, n, *c),
            _ => {
                return sequences
                    .iter()
                    .map(|p| self.estimate(p, frames, params, device))
                    .collect();
            }
        };
        let mut out = Vec::with_capacity(sequences.len());
        for batch in sequences.chunks(ESTIMATE_BATCH) {
            let mut x = Vec::new();
            let mut channels = 0;
            for p in batch {
                let (v, c) = network_input(kind, p, frames, input);
                x.extend_from_slice(&v);
                channels = c;
            }
            let x =
                Tensor::<3>::from_data(TensorData::new(x, [batch.len(), frames, channels]), device);
            let raw = values(&net.forward_raw(x))?;
            let per_sequence = raw.len() / batch.len();
            out.extend(
                raw.chunks_exact(per_sequence)
                    .map(|r| finish(kind, r.to_vec(), frames, params)),
            );
        }
        Ok(out)
    }
}

/// Sequences per forward pass of `Trained::estimate_batch`: 256 x 80 frames
/// of Ψ is about 20,000 frames, some 60 MB of activations.
pub const ESTIMATE_BATCH: usize = 256;

/// A network's estimate from its pre-activation outputs (frames x outputs):
/// softplus and Γ for Ψ, the logits' sign for the contact networks.
fn finish(kind: ModelKind, raw: Vec<f32>, frames: usize, params: &ContactParams) -> Estimate {
    if kind == ModelKind::Vgrf {
        // softplus, as the network's last layer, with PyTorch's threshold.
        let v: Vec<f32> = raw
            .iter()
            .map(|&x| if x > 20.0 { x } else { x.exp().ln_1p() })
            .collect();
        let contact = vgrf_contacts(&v, frames, params);
        Estimate {
            vgrf: Some(v),
            contact,
        }
    } else {
        Estimate {
            vgrf: None,
            contact: raw
                .chunks_exact(CONTACT_OUTPUTS)
                .map(|c| std::array::from_fn(|l| c[l] > 0.0))
                .collect(),
        }
    }
}

/// Pre-activation outputs (frames x outputs) of a whole sequence, in chunks
/// with enough context either side (the receptive field, ±12 frames) that the
/// convolutions see what they would see on the whole sequence: for raw inputs
/// the result is one pass's, to float rounding. Centred inputs are centred per
/// chunk, which is what that convention means.
fn chunked_raw(
    kind: ModelKind,
    net: &Network,
    input: InputConvention,
    positions: &[f32],
    frames: usize,
    device: &Device,
) -> Result<Vec<f32>, ModelError> {
    let mut out = Vec::new();
    let mut start = 0;
    while start < frames {
        let end = (start + CHUNK_FRAMES).min(frames);
        let (a, b) = (
            start.saturating_sub(RECEPTIVE_HALF),
            (end + RECEPTIVE_HALF).min(frames),
        );
        let (x, channels) = network_input(
            kind,
            &positions[a * POSITION_CHANNELS..b * POSITION_CHANNELS],
            b - a,
            input,
        );
        let x = Tensor::<3>::from_data(TensorData::new(x, [1, b - a, channels]), device);
        let raw = values(&net.forward_raw(x))?;
        let width = raw.len() / (b - a);
        out.extend_from_slice(&raw[(start - a) * width..(end - a) * width]);
        start = end;
    }
    Ok(out)
}

/// Contacts of frames x 32 vGRFs by the dataset's contact function Γ.
pub fn vgrf_contacts(vgrf: &[f32], frames: usize, params: &ContactParams) -> Vec<[bool; 4]> {
    let feet: [Vec<[f32; CELL_COUNT]>; 2] = [0, 1].map(|s| {
        (0..frames)
            .map(|k| {
                let o = k * VGRF_CHANNELS + s * CELL_COUNT;
                std::array::from_fn(|c| vgrf[o + c])
            })
            .collect()
    });
    let [l, r] = contacts([&feet[0], &feet[1]], params);
    (0..frames)
        .map(|k| [l.heel[k], l.toe[k], r.heel[k], r.toe[k]])
        .collect()
}

/// The JSON beside a checkpoint's weights.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CheckpointMeta {
    pub kind: ModelKind,
    pub underfoot_version: String,
    /// Optimisation steps taken, epochs started.
    pub step: usize,
    pub epoch: usize,
    /// Validation F1 at this checkpoint, when measured.
    pub validation_f1: Option<f64>,
    /// The training configuration (TOML-equivalent JSON), if trained here.
    pub config: Option<serde_json::Value>,
    /// The thresholds of the OT baseline.
    pub thresholds: Option<Thresholds>,
    /// Where the weights came from (a dataset, an imported PyTorch file).
    pub source: String,
    /// What the network's input positions are (absent in older checkpoints,
    /// which were all centred).
    #[serde(default = "InputConvention::legacy")]
    pub input: InputConvention,
    /// What it was trained on: the dataset, the split, the subjects, the
    /// run (absent in checkpoints imported with `import-torch` and in those
    /// written before it existed).
    #[serde(default)]
    pub provenance: Option<Provenance>,
}

impl CheckpointMeta {
    /// The metadata of weights not trained here (imported, or freshly
    /// initialised): no step taken, nothing measured, no training
    /// configuration, thresholds or provenance; `source` says where the
    /// weights came from and `input` what positions they read.
    pub fn untrained(kind: ModelKind, source: String, input: InputConvention) -> CheckpointMeta {
        CheckpointMeta {
            kind,
            underfoot_version: env!("CARGO_PKG_VERSION").to_string(),
            step: 0,
            epoch: 0,
            validation_f1: None,
            config: None,
            thresholds: None,
            source,
            input,
            provenance: None,
        }
    }
}

/// `NAME.json` for a checkpoint path given as `NAME.bpk`, `NAME.json` or `NAME`;
/// a run folder means its best checkpoint.
pub fn checkpoint_paths(path: &Path) -> (PathBuf, PathBuf) {
    let base = if path.is_dir() {
        path.join("best")
    } else {
        path.with_extension("")
    };
    (base.with_extension("json"), base.with_extension("bpk"))
}

pub fn save_checkpoint(
    path: &Path,
    meta: &CheckpointMeta,
    net: Option<&Network>,
) -> Result<(), ModelError> {
    let (json, weights) = checkpoint_paths(path);
    if let Some(net) = net {
        save_weights(&weights, meta.kind, net)?;
    }
    let text = serde_json::to_string_pretty(meta).map_err(|e| ModelError::Checkpoint {
        path: json.display().to_string(),
        what: e.to_string(),
    })?;
    let part = json.with_extension("json.part");
    std::fs::write(&part, text + "\n").map_err(io_error(&part))?;
    std::fs::rename(&part, &json).map_err(io_error(&json))
}

/// Writes a network's weights as burnpack (under a temporary name, then renamed).
pub fn save_weights(weights: &Path, kind: ModelKind, net: &Network) -> Result<(), ModelError> {
    let part = weights.with_extension("bpk.part");
    let mut store = BurnpackStore::from_file(&part)
        .auto_extension(false)
        .overwrite(true)
        .metadata("underfoot_kind", kind.name());
    net.save_into(&mut store)
        .map_err(|e| ModelError::Checkpoint {
            path: part.display().to_string(),
            what: e.to_string(),
        })?;
    std::fs::rename(&part, weights).map_err(io_error(weights))
}

/// Reads burnpack weights into a fresh network of `kind`, every tensor checked.
pub fn load_weights(
    weights: &Path,
    kind: ModelKind,
    device: &Device,
) -> Result<Network, ModelError> {
    let mut net = Network::new(kind, device).ok_or_else(|| ModelError::Checkpoint {
        path: weights.display().to_string(),
        what: format!("a {} model has no weights", kind.name()),
    })?;
    let mut store = BurnpackStore::from_file(weights).auto_extension(false);
    let result = net
        .load_from(&mut store)
        .map_err(|e| ModelError::Checkpoint {
            path: weights.display().to_string(),
            what: e.to_string(),
        })?;
    if !result.errors.is_empty() || !result.missing.is_empty() {
        return Err(ModelError::Checkpoint {
            path: weights.display().to_string(),
            what: format!(
                "does not fit a {} network: missing {:?}, errors {:?}",
                kind.name(),
                result.missing.iter().map(|m| &m.0).collect::<Vec<_>>(),
                result.errors
            ),
        });
    }
    Ok(net)
}

pub fn load_checkpoint(
    path: &Path,
    device: &Device,
) -> Result<(CheckpointMeta, Trained), ModelError> {
    let (json, weights) = checkpoint_paths(path);
    let bad = |what: String| ModelError::Checkpoint {
        path: json.display().to_string(),
        what,
    };
    let text = std::fs::read_to_string(&json).map_err(io_error(&json))?;
    let meta: CheckpointMeta = serde_json::from_str(&text)
        .map_err(|e| bad(format!("not a checkpoint description: {e}")))?;
    if meta.kind == ModelKind::Thresholds {
        let t = meta
            .thresholds
            .ok_or_else(|| bad("a thresholds checkpoint without thresholds".into()))?;
        return Ok((meta, Trained::Thresholds(t)));
    }
    let net = load_weights(&weights, meta.kind, device)?;
    Ok((meta.clone(), Trained::Network(meta.kind, net, meta.input)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn untrained_weights_say_where_they_came_from_and_nothing_else() {
        let m = CheckpointMeta::untrained(ModelKind::Vgrf, "imported".into(), InputConvention::Raw);
        assert_eq!(m.kind, ModelKind::Vgrf);
        assert_eq!(m.underfoot_version, env!("CARGO_PKG_VERSION"));
        assert_eq!((m.step, m.epoch), (0, 0));
        assert_eq!(m.validation_f1, None);
        assert!(m.config.is_none() && m.thresholds.is_none() && m.provenance.is_none());
        assert_eq!(m.source, "imported");
        assert_eq!(m.input, InputConvention::Raw);
    }

    /// A smooth walk-like sequence of positions (frames x 69), different per `seed`.
    fn sequence(frames: usize, seed: usize) -> Vec<f32> {
        (0..frames * POSITION_CHANNELS)
            .map(|i| {
                let (k, c) = (i / POSITION_CHANNELS, i % POSITION_CHANNELS);
                let phase = 0.07 * k as f32 + 0.3 * c as f32 + seed as f32;
                0.2 * phase.sin() + if c % 3 == 2 { 0.5 } else { 0.01 * k as f32 }
            })
            .collect()
    }

    #[test]
    fn estimate_batch_equals_estimate_per_sequence() {
        let device = crate::backend::Backend::Flex.device();
        // Ψ (with Γ at a low threshold so that some contacts come out of an
        // untrained network), Ours-C and the MLP, raw and centred inputs.
        let params = ContactParams::default();
        let frames = 80;
        let seqs: Vec<Vec<f32>> = (0..5).map(|s| sequence(frames, s)).collect();
        let refs: Vec<&[f32]> = seqs.iter().map(Vec::as_slice).collect();
        for (kind, input) in [
            (ModelKind::Vgrf, InputConvention::Raw),
            (ModelKind::Contacts, InputConvention::Centred),
            (ModelKind::Mlp, InputConvention::Raw),
        ] {
            let trained = Trained::Network(kind, Network::new(kind, &device).unwrap(), input);
            let batch = trained
                .estimate_batch(&refs, frames, &params, &device)
                .unwrap();
            assert_eq!(batch.len(), seqs.len());
            for (s, b) in seqs.iter().zip(&batch) {
                let one = trained.estimate(s, frames, &params, &device).unwrap();
                assert_eq!(b.contact, one.contact, "{kind:?}");
                match (&b.vgrf, &one.vgrf) {
                    (Some(a), Some(e)) => {
                        let worst = a
                            .iter()
                            .zip(e)
                            .map(|(x, y)| (x - y).abs())
                            .fold(0.0f32, f32::max);
                        // Float rounding of a batched matmul: well under 1e-5 BW.
                        assert!(worst < 1e-5, "{kind:?}: {worst}");
                    }
                    (None, None) => {}
                    _ => panic!("{kind:?}: vGRFs in one and not the other"),
                }
            }
        }
    }
}
