//! The UnderPressure network Ψ and its contact variant (Ours-C): four temporal
//! convolutions (kernel 7, edge-replicated padding, ELU), two per-frame fully
//! connected layers of 256 with ELU, and a bias-free output layer; dropout 0.2
//! before each fully connected layer. Ψ ends in softplus (2 x 16 vGRFs, body
//! weights); Ours-C in 2 x 2 contact logits (sigmoid, BCE). Any sequence length.

use burn::module::{Module, Param};
use burn::nn::conv::{Conv1d, Conv1dConfig};
use burn::nn::{Dropout, DropoutConfig, Initializer, Linear, LinearConfig};
use burn::tensor::activation::sigmoid;
use burn::tensor::ops::PadMode;
use burn::tensor::{Device, Tensor, TensorData};

use crate::error::ModelError;
use crate::fused::{self, Activation};
use crate::whiten::FirstLayer;

/// Input channels per frame: 23 segment origins x (x, y, z), metres, Z up.
pub const INPUT_CHANNELS: usize = 69;
/// Ψ's outputs per frame: left cells 1..16 then right, body-weight fractions.
pub const VGRF_OUTPUTS: usize = 32;
/// Ours-C's outputs per frame: left heel, left toe, right heel, right toe.
pub const CONTACT_OUTPUTS: usize = 4;
pub const KERNEL: usize = 7;
const CONV_CHANNELS: [usize; 5] = [INPUT_CHANNELS, 128, 128, 256, 256];
const HIDDEN: usize = 256;
pub const DROPOUT: f64 = 0.2;

/// The most negative argument given to exp. Subnormal floats are many times
/// slower on CPUs: e^-30 (9e-14) keeps values and the products of the backward
/// pass normal (at -80 the backward products went subnormal and training steps
/// took 2-3x longer), and below it ELU is -1 and softplus 0 to f32 precision.
const EXP_FLOOR: f64 = -30.0;

/// ELU (alpha 1) as max(x, 0) + exp(clamp(x, -30, 0)) - 1: burn's `elu` in f32,
/// without its exp(x) of large positive x (an overflow that becomes a NaN
/// gradient) or subnormal exps of very negative x.
pub fn elu(x: Tensor<3>) -> Tensor<3> {
    x.clone().clamp_min(0.0) + x.clamp(EXP_FLOOR, 0.0).exp().sub_scalar(1.0)
}

/// Softplus, ln(1 + e^x), as max(x, 0) + ln(1 + e^-min(|x|, 30)): exact to f32
/// (beyond 30, 1 + e^-|x| rounds to 1) without overflow or subnormals.
pub fn softplus(x: Tensor<3>) -> Tensor<3> {
    x.clone().clamp_min(0.0) + x.abs().clamp_max(-EXP_FLOOR).neg().exp().log1p()
}

/// Frames each side that the four kernel-7 convolutions see: 4 x 3.
pub const RECEPTIVE_HALF: usize = 4 * (KERNEL / 2);

/// What a network's input positions are, recorded in its checkpoint and
/// applied wherever it runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InputConvention {
    /// Global positions as captured (metres, Z up), the whole sequence at once:
    /// the published Ψ, and networks trained with the published augmentation
    /// (random 3-D translations of 10 m make them indifferent to where the
    /// capture took place).
    Raw,
    /// Each 240-frame chunk (with its context) centred horizontally on its
    /// first frame's pelvis: networks trained with the local augmentation.
    Centred,
}

impl InputConvention {
    /// Checkpoints written before the field existed were all trained here,
    /// with centred inputs.
    pub fn legacy() -> InputConvention {
        InputConvention::Centred
    }

    pub fn name(self) -> &'static str {
        match self {
            InputConvention::Raw => "raw",
            InputConvention::Centred => "centred",
        }
    }
}

/// How a fresh network's weights are drawn.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Init {
    /// burn's defaults (Kaiming uniform, PyTorch's default for these layers).
    #[default]
    Burn,
    /// `DeepNetwork.initialize` of the published code: Xavier normal with gain
    /// √2 (ReLU's, also for ELU) and zero biases on every layer followed by an
    /// activation; the head (followed by a reshape, not an activation) keeps
    /// PyTorch's default.
    Published,
}

/// Subtracts the first frame's pelvis position horizontally (x, y) from a
/// sequence of positions (frames x 69), so that the network sees the body in
/// local coordinates wherever the capture took place; heights are kept.
pub fn centre_horizontally(positions: &mut [f32]) {
    if positions.len() < 2 {
        return;
    }
    let (x0, y0) = (positions[0], positions[1]);
    for p in positions.chunks_exact_mut(3) {
        p[0] -= x0;
        p[1] -= y0;
    }
}

/// Which implementation of the layers a forward pass takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Layers {
    /// burn's generic layers, on any backend.
    Generic,
    /// `fused`'s, on flex.
    Fused,
}

impl Layers {
    fn for_device(device: &Device) -> Layers {
        if fused::supported(device) {
            Layers::Fused
        } else {
            Layers::Generic
        }
    }
}

#[derive(Module, Debug)]
pub struct ConvNet {
    pub conv1: Conv1d,
    pub conv2: Conv1d,
    pub conv3: Conv1d,
    pub conv4: Conv1d,
    pub fc1: Linear,
    pub fc2: Linear,
    pub head: Linear,
    pub dropout: Dropout,
}

impl ConvNet {
    /// A freshly initialised network with `outputs` values per frame.
    pub fn new(outputs: usize, device: &Device) -> ConvNet {
        let conv = |i: usize| {
            Conv1dConfig::new(CONV_CHANNELS[i], CONV_CHANNELS[i + 1], KERNEL).init(device)
        };
        ConvNet {
            conv1: conv(0),
            conv2: conv(1),
            conv3: conv(2),
            conv4: conv(3),
            fc1: LinearConfig::new(HIDDEN, HIDDEN).init(device),
            fc2: LinearConfig::new(HIDDEN, HIDDEN).init(device),
            head: LinearConfig::new(HIDDEN, outputs)
                .with_bias(false)
                .init(device),
            dropout: DropoutConfig::new(DROPOUT).init(),
        }
    }

    /// A fresh network with weights drawn as `init` says.
    pub fn with_init(outputs: usize, init: Init, device: &Device) -> ConvNet {
        let mut net = ConvNet::new(outputs, device);
        if init == Init::Published {
            let xavier = Initializer::XavierNormal {
                gain: std::f64::consts::SQRT_2,
            };
            for conv in [
                &mut net.conv1,
                &mut net.conv2,
                &mut net.conv3,
                &mut net.conv4,
            ] {
                let [out, inp, k] = conv.weight.dims();
                conv.weight = xavier.init_with([out, inp, k], Some(inp * k), Some(out * k), device);
                conv.bias = Some(Initializer::Zeros.init_with([out], None, None, device));
            }
            for fc in [&mut net.fc1, &mut net.fc2] {
                let [inp, out] = fc.weight.dims();
                fc.weight = xavier.init_with([inp, out], Some(inp), Some(out), device);
                fc.bias = Some(Initializer::Zeros.init_with([out], None, None, device));
            }
        }
        net
    }

    /// Pre-activation outputs `[batch, frames, outputs]` of positions
    /// `[batch, frames, 69]`.
    pub fn forward_raw(&self, positions: Tensor<3>) -> Tensor<3> {
        self.forward_raw_whitened(positions, None)
    }

    /// `forward_raw`, with conv 1's weights read in the whitened basis of
    /// `first` when given (training only; see `whiten`).
    pub fn forward_raw_whitened(
        &self,
        positions: Tensor<3>,
        first: Option<&FirstLayer>,
    ) -> Tensor<3> {
        let layers = Layers::for_device(&positions.device());
        self.forward(positions, first, Activation::Identity, layers)
    }

    /// `forward_raw_whitened` through the generic layers (burn's `Conv1d`,
    /// `pad`, `Linear` and element-wise ops) on any backend: the reference
    /// that the fused layers are held to.
    pub fn forward_raw_generic(
        &self,
        positions: Tensor<3>,
        first: Option<&FirstLayer>,
    ) -> Tensor<3> {
        self.forward(positions, first, Activation::Identity, Layers::Generic)
    }

    /// The outputs after the head and `head` (identity, or softplus for Ψ).
    fn forward(
        &self,
        positions: Tensor<3>,
        first: Option<&FirstLayer>,
        head: Activation,
        layers: Layers,
    ) -> Tensor<3> {
        let x = self.features(positions, first, layers);
        match layers {
            Layers::Fused => fused::dense(
                fused::dropout(x, self.dropout.prob),
                self.head.weight.val(),
                self.head.bias.as_ref().map(|b| b.val()),
                head,
            ),
            Layers::Generic => {
                let raw = self.head.forward(self.dropout.forward(x));
                match head {
                    Activation::Softplus => softplus(raw),
                    Activation::Elu => elu(raw),
                    Activation::Identity => raw,
                }
            }
        }
    }

    /// The head's inputs `[batch, frames, 256]`: fc 2's activations.
    fn features(
        &self,
        positions: Tensor<3>,
        first: Option<&FirstLayer>,
        layers: Layers,
    ) -> Tensor<3> {
        if layers == Layers::Fused {
            return self.features_fused(positions, first);
        }
        let half = KERNEL / 2;
        let pad = |x: Tensor<3>| x.pad([(half, half)], PadMode::Edge);
        let x = pad(positions.swap_dims(1, 2));
        let mut x = elu(match first {
            Some(f) => self.conv1_whitened(x, f),
            None => self.conv1.forward(x),
        });
        for conv in [&self.conv2, &self.conv3, &self.conv4] {
            x = elu(conv.forward(pad(x)));
        }
        let x = x.swap_dims(1, 2);
        let x = elu(self.fc1.forward(self.dropout.forward(x)));
        elu(self.fc2.forward(self.dropout.forward(x)))
    }

    /// `features` through the fused layers: channels last throughout.
    fn features_fused(&self, positions: Tensor<3>, first: Option<&FirstLayer>) -> Tensor<3> {
        // A layer without a bias (none of Ψ's, but an imported one could) adds zeros.
        let or_zeros = |b: Option<Tensor<1>>, outputs: usize, device: &Device| {
            b.unwrap_or_else(|| Tensor::zeros([outputs], device))
        };
        let conv = |x: Tensor<3>, weight: Tensor<3>, b: Option<Tensor<1>>| {
            let b = or_zeros(b, weight.dims()[0], &weight.device());
            fused::conv7(x, weight, b, Activation::Elu)
        };
        let mut x = match first {
            Some(f) => {
                let (w, b) = self.conv1_whitened_weights(f);
                conv(positions, w, b)
            }
            None => conv(
                positions,
                self.conv1.weight.val(),
                self.conv1.bias.as_ref().map(|b| b.val()),
            ),
        };
        for c in [&self.conv2, &self.conv3, &self.conv4] {
            x = conv(x, c.weight.val(), c.bias.as_ref().map(|b| b.val()));
        }
        for fc in [&self.fc1, &self.fc2] {
            let weight = fc.weight.val();
            let b = or_zeros(
                fc.bias.as_ref().map(|b| b.val()),
                weight.dims()[1],
                &weight.device(),
            );
            x = fused::dense(
                fused::dropout(x, self.dropout.prob),
                weight,
                Some(b),
                Activation::Elu,
            );
        }
        x
    }

    /// Moves a fresh network's outputs so that their mean pre-activation over
    /// `positions` is `target` (one value per output), e.g. softplus⁻¹ of
    /// each cell's mean load.
    ///
    /// Why: a default initialisation starts Ψ near softplus(0) = 0.69 body
    /// weights per cell, ten times a cell's mean load. Its first hundreds of
    /// steps then only pull every output down, and those large early gradients
    /// stay in Adam's second moment (β₂ = 0.999 remembers ~1000 steps), which
    /// shrinks the steps that follow. The head has no bias (the published
    /// layout), so the offset is carried by its weights along fc 2's mean
    /// activation, which fc 2's bias first lifts to about 1 so that the
    /// offset is spread over all 256 units (and dropout moves it little).
    pub fn start_outputs_at(
        mut self,
        positions: Tensor<3>,
        first: Option<&FirstLayer>,
        target: &[f32],
    ) -> Result<ConvNet, ModelError> {
        if self.head.weight.dims() != [HIDDEN, target.len()] {
            return Ok(self);
        }
        if let Some(bias) = self.fc2.bias.take() {
            let lifted: Vec<f32> = values(&bias.val())?.iter().map(|b| b + 1.0).collect();
            self.fc2.bias = Some(replace_values(bias, lifted));
        }
        let layers = Layers::for_device(&positions.device());
        let h = self.features(positions, first, layers).detach();
        let [b, n, d] = h.dims();
        let mean_h = values(&h.reshape([b * n, d]).mean_dim(0))?;
        let weight = self.head.weight.val();
        let [inputs, outputs] = weight.dims();
        let mut w = values(&weight)?;
        let norm2: f32 = mean_h.iter().map(|x| x * x).sum();
        if inputs != d || norm2 <= f32::EPSILON {
            // fc 2 silent on every frame: nothing to carry the offset.
            return Ok(self);
        }
        for (o, &t) in target.iter().enumerate() {
            let now: f32 = (0..inputs).map(|i| mean_h[i] * w[i * outputs + o]).sum();
            let step = (t - now) / norm2;
            for i in 0..inputs {
                w[i * outputs + o] += step * mean_h[i];
            }
        }
        self.head.weight = replace_values(self.head.weight, w);
        Ok(self)
    }

    /// Ψ: vGRFs `[batch, frames, 32]`, body-weight fractions, non-negative.
    pub fn vgrf(&self, positions: Tensor<3>) -> Tensor<3> {
        let layers = Layers::for_device(&positions.device());
        self.forward(positions, None, Activation::Softplus, layers)
    }

    /// Ours-C: contact probabilities `[batch, frames, 4]`.
    pub fn contact_probability(&self, positions: Tensor<3>) -> Tensor<3> {
        sigmoid(self.forward_raw(positions))
    }
}

/// A tensor's values, row-major.
pub(crate) fn values<const D: usize>(t: &Tensor<D>) -> Result<Vec<f32>, ModelError> {
    t.clone()
        .into_data()
        .try_to_vec::<f32>()
        .map_err(|e| ModelError::Tensor {
            shape: t.dims().to_vec(),
            what: format!("expected f32 values: {e:?}"),
        })
}

/// `param` with new values of the same shape, keeping its id (so that a
/// resumed optimiser state still matches) and whether it takes gradients.
pub(crate) fn replace_values<const D: usize>(
    param: Param<Tensor<D>>,
    values: Vec<f32>,
) -> Param<Tensor<D>> {
    param.map(|t| {
        let (device, shape, grad) = (t.device(), t.shape(), t.is_require_grad());
        Tensor::from_data(TensorData::new(values, shape), &device).set_require_grad(grad)
    })
}
