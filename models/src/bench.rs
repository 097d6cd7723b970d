//! Timing of Ψ: inference and one training step (forward, MSLE, backward, Adam)
//! on a batch of random positions, on a backend; on flex both through the
//! fused layers (what every command runs) and through the generic ones.

use std::time::Instant;

use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Distribution, Tensor};

use crate::backend::Backend;
use crate::metrics::msle;
use crate::network::{ConvNet, INPUT_CHANNELS, VGRF_OUTPUTS, softplus};

#[derive(Clone, Debug, serde::Serialize)]
pub struct Timing {
    pub backend: Backend,
    pub batch: usize,
    pub frames: usize,
    /// Best of the runs, seconds per batch.
    pub inference_s: f64,
    pub train_step_s: f64,
    /// The same through burn's generic layers, where the backend has fused
    /// ones (flex).
    pub generic: Option<(f64, f64)>,
}

impl Timing {
    pub fn inference_frames_per_s(&self) -> f64 {
        (self.batch * self.frames) as f64 / self.inference_s
    }
    pub fn train_frames_per_s(&self) -> f64 {
        (self.batch * self.frames) as f64 / self.train_step_s
    }
}

fn best(runs: usize, mut f: impl FnMut()) -> f64 {
    f(); // warm-up: allocation pools, thread start
    (0..runs.max(1))
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

pub fn time_psi(backend: Backend, batch: usize, frames: usize, runs: usize) -> Timing {
    let (inference_s, train_step_s) = time_layers(backend, batch, frames, runs, false);
    let generic =
        (backend == Backend::Flex).then(|| time_layers(backend, batch, frames, runs, true));
    Timing {
        backend,
        batch,
        frames,
        inference_s,
        train_step_s,
        generic,
    }
}

/// Inference and training-step seconds, best of `runs`, through the generic
/// layers when `generic`.
fn time_layers(
    backend: Backend,
    batch: usize,
    frames: usize,
    runs: usize,
    generic: bool,
) -> (f64, f64) {
    let device = backend.device();
    let model = ConvNet::new(VGRF_OUTPUTS, &device);
    let x = Tensor::<3>::random(
        [batch, frames, INPUT_CHANNELS],
        Distribution::Default,
        &device,
    );
    let inference_s = best(runs, || {
        let f = if generic {
            softplus(model.forward_raw_generic(x.clone(), None))
        } else {
            model.vgrf(x.clone())
        };
        let y: Vec<f32> = f.into_data().try_to_vec::<f32>().unwrap_or_default();
        std::hint::black_box(y);
    });
    let ad = device.autodiff();
    let mut net = ConvNet::new(VGRF_OUTPUTS, &ad);
    let mut optim = AdamConfig::new().init();
    let x = Tensor::<3>::random([batch, frames, INPUT_CHANNELS], Distribution::Default, &ad);
    let y = Tensor::<3>::random([batch, frames, VGRF_OUTPUTS], Distribution::Default, &ad);
    let train_step_s = best(runs, || {
        let f = if generic {
            softplus(net.forward_raw_generic(x.clone(), None))
        } else {
            net.vgrf(x.clone())
        };
        let loss = msle(f, y.clone());
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        net = optim.step(3e-5, net.clone(), grads);
        let _ = net.conv1.weight.val().into_data();
    });
    (inference_s, train_step_s)
}
