//! The per-frame baselines: Linear-Feet and Linear (one linear layer on the
//! positions and velocities of the foot joints / of all joints) and a 3-layer
//! MLP on all joints, each giving 2 x 2 contact logits (sigmoid, BCE).
//!
//! Features: positions relative to the pelvis horizontally (x, y minus the
//! pelvis's; z kept, so heights above the floor stay), metres, and
//! frame-to-frame velocities in metres per second (100 Hz differences), so that
//! every feature is of order one and a linear layer trains quickly.

use burn::module::Module;
use burn::nn::{Dropout, DropoutConfig, Linear, LinearConfig};
use burn::tensor::{Device, Tensor};
use underfoot_drivers::body::Segment;

use crate::data::POSITION_CHANNELS;
use crate::network::{CONTACT_OUTPUTS, DROPOUT, elu};
use crate::thresholds::label_segments;

/// Which joints a per-frame baseline sees.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Joints {
    /// The two feet and two toes.
    Feet,
    /// All 23 segments.
    All,
}

impl Joints {
    pub fn segments(self) -> Vec<Segment> {
        match self {
            Joints::Feet => label_segments().to_vec(),
            Joints::All => Segment::ALL.to_vec(),
        }
    }

    /// Features per frame: 3 position + 3 velocity channels per joint.
    pub fn channels(self) -> usize {
        6 * self.segments().len()
    }
}

/// Frame-major features of `frames` frames of positions (frames x 69).
pub fn frame_features(positions: &[f32], frames: usize, joints: Joints) -> Vec<f32> {
    let segs = joints.segments();
    let mut out = Vec::with_capacity(frames * joints.channels());
    let p = |k: usize, s: Segment, a: usize| positions[k * POSITION_CHANNELS + 3 * s.index() + a];
    for k in 0..frames {
        let (a, b) = if k == 0 {
            (0, 1.min(frames.saturating_sub(1)))
        } else {
            (k - 1, k)
        };
        for &s in &segs {
            out.push(p(k, s, 0) - p(k, Segment::Pelvis, 0));
            out.push(p(k, s, 1) - p(k, Segment::Pelvis, 1));
            out.push(p(k, s, 2));
            for axis in 0..3 {
                out.push(100.0 * (p(b, s, axis) - p(a, s, axis)));
            }
        }
    }
    out
}

#[derive(Module, Debug)]
pub struct FrameNet {
    pub layers: Vec<Linear>,
    pub dropout: Dropout,
}

/// Hidden width of the MLP baseline.
pub const MLP_HIDDEN: usize = 256;

impl FrameNet {
    /// One linear layer from `inputs` features to the 4 contact logits.
    pub fn linear(inputs: usize, device: &Device) -> FrameNet {
        FrameNet {
            layers: vec![LinearConfig::new(inputs, CONTACT_OUTPUTS).init(device)],
            dropout: DropoutConfig::new(0.0).init(),
        }
    }

    /// Three fully connected layers (ELU between, dropout before each).
    pub fn mlp(inputs: usize, device: &Device) -> FrameNet {
        FrameNet {
            layers: vec![
                LinearConfig::new(inputs, MLP_HIDDEN).init(device),
                LinearConfig::new(MLP_HIDDEN, MLP_HIDDEN).init(device),
                LinearConfig::new(MLP_HIDDEN, CONTACT_OUTPUTS).init(device),
            ],
            dropout: DropoutConfig::new(DROPOUT).init(),
        }
    }

    /// Contact logits `[batch, frames, 4]` of features `[batch, frames, inputs]`.
    pub fn forward_raw(&self, features: Tensor<3>) -> Tensor<3> {
        let last = self.layers.len() - 1;
        let mut x = features;
        for (i, layer) in self.layers.iter().enumerate() {
            x = layer.forward(self.dropout.forward(x));
            if i < last {
                x = elu(x);
            }
        }
        x
    }
}
