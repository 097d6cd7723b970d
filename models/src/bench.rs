//! Timing of Ψ: inference and one training step (forward, MSLE, backward, Adam)
//! on a batch of random positions, on a backend.

use std::time::Instant;

use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Distribution, Tensor};

use crate::backend::Backend;
use crate::network::{ConvNet, INPUT_CHANNELS, VGRF_OUTPUTS};

#[derive(Clone, Debug, serde::Serialize)]
pub struct Timing {
    pub backend: Backend,
    pub batch: usize,
    pub frames: usize,
    /// Best of the runs, seconds per batch.
    pub inference_s: f64,
    pub train_step_s: f64,
    /// Inference time of the four convolutions (with padding and ELU) alone,
    /// seconds per batch: the rest is the per-frame layers.
    pub convolutions_s: f64,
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
    let device = backend.device();
    let model = ConvNet::new(VGRF_OUTPUTS, &device);
    let x = Tensor::<3>::random(
        [batch, frames, INPUT_CHANNELS],
        Distribution::Default,
        &device,
    );
    let inference_s = best(runs, || {
        let y: Vec<f32> = model
            .vgrf(x.clone())
            .into_data()
            .try_to_vec::<f32>()
            .unwrap_or_default();
        std::hint::black_box(y);
    });
    let convolutions_s = best(runs, || {
        let half = crate::network::KERNEL / 2;
        let mut h = x.clone().swap_dims(1, 2);
        for conv in [&model.conv1, &model.conv2, &model.conv3, &model.conv4] {
            h = crate::network::elu(
                conv.forward(h.pad([(half, half)], burn::tensor::ops::PadMode::Edge)),
            );
        }
        let y: Vec<f32> = h.into_data().try_to_vec::<f32>().unwrap_or_default();
        std::hint::black_box(y);
    });
    let ad = device.autodiff();
    let mut net = ConvNet::new(VGRF_OUTPUTS, &ad);
    let mut optim = AdamConfig::new().init();
    let x = Tensor::<3>::random([batch, frames, INPUT_CHANNELS], Distribution::Default, &ad);
    let y = Tensor::<3>::random([batch, frames, VGRF_OUTPUTS], Distribution::Default, &ad);
    let train_step_s = best(runs, || {
        let f = crate::network::softplus(net.forward_raw(x.clone()));
        let loss = (f.log1p() - y.clone().log1p()).powi_scalar(2).mean();
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        net = optim.step(3e-5, net.clone(), grads);
        let _ = net.conv1.weight.val().into_data();
    });
    Timing {
        backend,
        batch,
        frames,
        inference_s,
        train_step_s,
        convolutions_s,
    }
}
