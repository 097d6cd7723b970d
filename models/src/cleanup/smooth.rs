//! The published final smoothing: the cleaned positions are smoothed in time
//! by a Gaussian moving average, and orientations and pelvis are fitted to
//! them by a short Adam run, so that the corrections' edges do not jerk.

use burn::tensor::{Device, Tensor, TensorData};
use underfoot_drivers::body::SEGMENT_COUNT;

use super::adam::Adam;
use super::rig::Rig;
use crate::error::ModelError;
use crate::network::values;

/// The smoothing pass's settings (the published `smooth(size=15, std=3)` with
/// its 50 iterations and weights).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Smoothing {
    pub iterations: usize,
    /// Taps of the Gaussian moving average (the published `size`).
    pub taps: usize,
    pub sigma_frames: f64,
    pub quaternion_weight: f64,
    pub position_weight: f64,
    pub learning_rate: f64,
}

impl Default for Smoothing {
    fn default() -> Smoothing {
        Smoothing {
            iterations: 50,
            taps: 15,
            sigma_frames: 3.0,
            quaternion_weight: 1e-3,
            position_weight: 1e-1,
            learning_rate: 1e-2,
        }
    }
}

/// The published Gaussian moving average's kernel: `taps` values at
/// offsets (k - (taps - 1) / 2) for k in 0..taps (the published
/// `0.5 * (1 + arange(-size, size, 2))`), normalised to sum 1.
pub fn gaussian_kernel(taps: usize, sigma: f64) -> Vec<f64> {
    let w: Vec<f64> = (0..taps)
        .map(|k| {
            let x = 0.5 * (1.0 + (2 * k) as f64 - taps as f64);
            (-0.5 * (x / sigma).powi(2)).exp()
        })
        .collect();
    let sum: f64 = w.iter().sum();
    w.into_iter().map(|v| v / sum).collect()
}

/// Gaussian moving average in time of `rows` (frames x width) with the edge
/// frames replicated: the published `moving_windows` pads (taps - taps % 2) / 2
/// frames before and the rest after.
pub fn moving_average(rows: &[f32], width: usize, kernel: &[f64]) -> Vec<f32> {
    let frames = rows.len() / width;
    let left = (kernel.len() - kernel.len() % 2) / 2;
    let mut out = vec![0.0f32; rows.len()];
    for t in 0..frames {
        for c in 0..width {
            let mut acc = 0.0f64;
            for (k, w) in kernel.iter().enumerate() {
                let f = (t + k).saturating_sub(left).min(frames - 1);
                acc += w * f64::from(rows[f * width + c]);
            }
            out[t * width + c] = acc as f32;
        }
    }
    out
}

/// The smoothing pass on orientations (frames x 92) and pelvis (frames x 3),
/// in place, on an autodiff device; the orientations come back normalised.
pub fn smooth(
    rig: &Rig,
    orientations: &mut [f32],
    pelvis: &mut [f32],
    cfg: &Smoothing,
    device: &Device,
) -> Result<(), ModelError> {
    let frames = pelvis.len() / 3;
    let q0 = Tensor::<3>::from_data(
        TensorData::new(orientations.to_vec(), [frames, SEGMENT_COUNT, 4]),
        device,
    );
    let p0 = Tensor::<2>::from_data(TensorData::new(pelvis.to_vec(), [frames, 3]), device);
    let body = |q: Tensor<3>, p: Tensor<2>| rig.forward(q, p).narrow(1, 0, SEGMENT_COUNT);
    let positions = values(&body(q0, p0))?;
    let kernel = gaussian_kernel(cfg.taps, cfg.sigma_frames);
    let targets = moving_average(&positions, SEGMENT_COUNT * 3, &kernel);
    let targets =
        Tensor::<3>::from_data(TensorData::new(targets, [frames, SEGMENT_COUNT, 3]), device);
    let ad = device.clone();
    let (mut aq, mut ap) = (
        Adam::new(orientations.len(), cfg.learning_rate),
        Adam::new(pelvis.len(), cfg.learning_rate),
    );
    let count = (frames * SEGMENT_COUNT) as f64;
    for _ in 0..cfg.iterations {
        let q = Tensor::<3>::from_data(
            TensorData::new(orientations.to_vec(), [frames, SEGMENT_COUNT, 4]),
            &ad,
        )
        .require_grad();
        let p = Tensor::<2>::from_data(TensorData::new(pelvis.to_vec(), [frames, 3]), &ad)
            .require_grad();
        let norm = q.clone().square().sum_dim(2).sqrt().sub_scalar(1.0);
        let lq = norm.square().sum() / count;
        let lp = (body(q.clone(), p.clone()) - targets.clone())
            .square()
            .sum()
            / count;
        let loss = lq * cfg.quaternion_weight + lp * cfg.position_weight;
        let grads = loss.backward();
        let (gq, gp) = (
            values(&q.grad(&grads).expect("orientations take gradients"))?,
            values(&p.grad(&grads).expect("the pelvis takes gradients"))?,
        );
        aq.step(orientations, &gq);
        ap.step(pelvis, &gp);
    }
    normalise(orientations);
    Ok(())
}

/// Every quaternion (w, x, y, z) of `orientations` scaled to unit norm.
pub fn normalise(orientations: &mut [f32]) {
    for q in orientations.chunks_exact_mut(4) {
        let n = q.iter().map(|v| v * v).sum::<f32>().sqrt();
        if n > 0.0 {
            q.iter_mut().for_each(|v| *v /= n);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_kernel_is_the_published_gma_kernel() {
        // size 15, std 3: offsets -7..=7, exp(-x² / 18) normalised. By hand:
        // the sum of exp(-x²/18) over -7..=7 is 7.42951, so the centre
        // weighs 1 / 7.42951 = 0.134598 and the ends exp(-49/18) / 7.42951 = 0.008847.
        let k = gaussian_kernel(15, 3.0);
        assert_eq!(k.len(), 15);
        let sum: f64 = (-7..=7).map(|x: i32| (-(x * x) as f64 / 18.0).exp()).sum();
        assert!((k[7] - 1.0 / sum).abs() < 1e-12);
        assert!((k[0] - (-49.0f64 / 18.0).exp() / sum).abs() < 1e-12);
        assert!((k[0] - 0.008_847).abs() < 1e-6, "{}", k[0]);
        assert!((k[7] - 0.134_598).abs() < 1e-6, "{}", k[7]);
        assert!((k.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_average_replicates_the_edges() {
        // A step 0 -> 1 at frame 2 of 5 frames with a 3-tap box: the first
        // frame sees (0, 0, 0), the third (0, 1, 1) / 3, the last (1, 1, 1).
        let rows = [0.0, 0.0, 1.0, 1.0, 1.0];
        let out = moving_average(&rows, 1, &[1.0 / 3.0; 3]);
        let want = [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0, 1.0];
        for (a, b) in out.iter().zip(want) {
            assert!((a - b).abs() < 1e-6, "{out:?}");
        }
    }
}
