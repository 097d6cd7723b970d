//! Conv 1 trained in a whitened basis of its input patches. In metres, the
//! directions of a patch (69 channels x 7 frames) that tell contact from swing,
//! such as a foot's velocity of a few millimetres a frame, are thousands of
//! times smaller than those that do not matter, such as where the body stands,
//! and Adam's equal steps per weight take a very long time to grow filters for
//! them. During training conv 1 is written W = V P, b = c - W μ, where μ is the
//! mean patch and P the inverse square root of the patch covariance (ZCA), and
//! Adam updates V and c: the same functions, reached in far fewer steps.
//! Checkpoints hold the folded W and b, so a trained network is plain Ψ in the
//! paper's layout, and `unfold` turns it back for resuming.

use burn::tensor::module::conv1d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Device, Tensor, TensorData};
use nalgebra::{DMatrix, DMatrixView};

use crate::error::ModelError;
use crate::network::{ConvNet, INPUT_CHANNELS, KERNEL, replace_values, values};

/// Values in one patch of conv 1: channel-major, as conv 1's weights
/// (`c * KERNEL + k`).
pub const PATCH: usize = INPUT_CHANNELS * KERNEL;

/// Eigenvalues below this fraction of the largest are raised to it, so that
/// directions holding only rounding and capture noise are not blown up to unit
/// variance.
pub const EIGEN_FLOOR: f64 = 1e-7;

/// The patch statistics of a training set and the matrices they give.
#[derive(Clone, Debug)]
pub struct Whitening {
    /// Mean patch (metres).
    pub mean: Vec<f64>,
    /// P = U diag(1/sqrt(λ)) Uᵀ, row-major PATCH x PATCH (symmetric).
    pub forward: Vec<f64>,
    /// P⁻¹ = U diag(sqrt(λ)) Uᵀ.
    pub inverse: Vec<f64>,
    /// Eigenvalues of the patch covariance (m²), largest first, before the floor.
    pub eigenvalues: Vec<f64>,
}

/// P and μ on a training device, for `ConvNet::forward_raw_whitened`.
#[derive(Clone, Debug)]
pub struct FirstLayer {
    forward: Tensor<2>,
    mean: Tensor<2>,
}

/// The patch around frame `t` of a sequence (frames x 69), edges replicated as
/// conv 1's padding does.
fn patch(positions: &[f32], frames: usize, t: usize, out: &mut [f64]) {
    let half = KERNEL / 2;
    for k in 0..KERNEL {
        let f = (t + k).saturating_sub(half).min(frames - 1);
        let row = &positions[f * INPUT_CHANNELS..(f + 1) * INPUT_CHANNELS];
        for (c, &v) in row.iter().enumerate() {
            out[c * KERNEL + k] = f64::from(v);
        }
    }
}

/// Patches gathered before each rank-`PATCH_BLOCK` update of the sums of
/// products: large enough for gemm's kernels, small enough to stay in cache
/// (483 x 256 f64 is about 1 MB).
const PATCH_BLOCK: usize = 256;

/// Sweeps of the eigensolver's implicit QR before it gives up (it takes two
/// or three per eigenvalue; NaN input would otherwise never converge).
const EIGEN_ITERATIONS: usize = 100 * PATCH;

/// The mean patch and the covariance of the patches of `windows`, every
/// `frame_step`-th frame, as E[p pᵀ] - μ μᵀ. None without any frame.
fn patch_statistics(windows: &[Vec<f32>], frame_step: usize) -> Option<(Vec<f64>, DMatrix<f64>)> {
    let mut sum = vec![0.0f64; PATCH];
    let mut outer = DMatrix::<f64>::zeros(PATCH, PATCH);
    // Column-major PATCH x PATCH_BLOCK: one patch a column.
    let mut block = vec![0.0f64; PATCH * PATCH_BLOCK];
    let (mut filled, mut n) = (0usize, 0usize);
    let flush = |block: &[f64], filled: usize, outer: &mut DMatrix<f64>| {
        let b = DMatrixView::from_slice(&block[..filled * PATCH], PATCH, filled);
        outer.gemm(1.0, &b, &b.transpose(), 1.0);
    };
    for w in windows {
        let frames = w.len() / INPUT_CHANNELS;
        for t in (0..frames).step_by(frame_step.max(1)) {
            let p = &mut block[filled * PATCH..(filled + 1) * PATCH];
            patch(w, frames, t, p);
            for (s, &pi) in sum.iter_mut().zip(p.iter()) {
                *s += pi;
            }
            filled += 1;
            n += 1;
            if filled == PATCH_BLOCK {
                flush(&block, filled, &mut outer);
                filled = 0;
            }
        }
    }
    if n == 0 {
        return None;
    }
    flush(&block, filled, &mut outer);
    let mean: Vec<f64> = sum.iter().map(|s| s / n as f64).collect();
    // From one triangle, so that the covariance is exactly symmetric whatever
    // order gemm summed the two in.
    let cov = DMatrix::from_fn(PATCH, PATCH, |i, j| {
        let (r, c) = (i.max(j), i.min(j));
        outer[(r, c)] / n as f64 - mean[r] * mean[c]
    });
    Some((mean, cov))
}

/// U diag(scale) Uᵀ, row-major.
fn reassemble(u: &DMatrix<f64>, scale: &[f64]) -> Vec<f64> {
    let mut scaled = u.clone();
    for (mut column, &s) in scaled.column_iter_mut().zip(scale) {
        column *= s;
    }
    // The transpose's column-major storage is the row-major order.
    (scaled * u.transpose()).transpose().as_slice().to_vec()
}

impl Whitening {
    /// Statistics of the patches of `windows` (each frames x 69, network
    /// input), every `frame_step`-th frame. None without any frame.
    pub fn estimate(windows: &[Vec<f32>], frame_step: usize) -> Option<Whitening> {
        let (mean, cov) = patch_statistics(windows, frame_step)?;
        let eigen = cov.try_symmetric_eigen(f64::EPSILON, EIGEN_ITERATIONS)?;
        let values: Vec<f64> = eigen.eigenvalues.iter().copied().collect();
        let largest = values.iter().cloned().fold(0.0f64, f64::max);
        if largest <= 0.0 {
            return None;
        }
        let floor = largest * EIGEN_FLOOR;
        let root: Vec<f64> = values.iter().map(|l| l.max(floor).sqrt()).collect();
        let inverse_root: Vec<f64> = root.iter().map(|s| 1.0 / s).collect();
        let forward = reassemble(&eigen.eigenvectors, &inverse_root);
        let inverse = reassemble(&eigen.eigenvectors, &root);
        let mut eigenvalues = values;
        eigenvalues.sort_by(|a, b| b.total_cmp(a));
        Some(Whitening {
            mean,
            forward,
            inverse,
            eigenvalues,
        })
    }

    pub fn tensors(&self, device: &Device) -> FirstLayer {
        let f32s = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
        FirstLayer {
            forward: Tensor::from_data(
                TensorData::new(f32s(&self.forward), [PATCH, PATCH]),
                device,
            ),
            mean: Tensor::from_data(TensorData::new(f32s(&self.mean), [PATCH, 1]), device),
        }
    }

    /// The plain network (W = V P, b = c - W μ) of one trained in the
    /// whitened basis.
    pub fn fold(&self, net: ConvNet) -> Result<ConvNet, ModelError> {
        self.convert(net, &self.forward, -1.0)
    }

    /// The whitened-basis network (V = W P⁻¹, c = b + W μ) of a plain one.
    pub fn unfold(&self, net: ConvNet) -> Result<ConvNet, ModelError> {
        self.convert(net, &self.inverse, 1.0)
    }

    /// Maps conv 1's weights through `matrix` and moves its bias by `sign` x
    /// (the plain weights) μ, keeping the parameters' identities (the
    /// optimiser's state is keyed by them).
    fn convert(&self, mut net: ConvNet, matrix: &[f64], sign: f64) -> Result<ConvNet, ModelError> {
        let weight = net.conv1.weight.val();
        let [outputs, channels, kernel] = weight.dims();
        debug_assert_eq!(channels * kernel, PATCH);
        let v = values(&weight)?;
        let plain_in = DMatrix::from_fn(outputs, PATCH, |o, i| f64::from(v[o * PATCH + i]));
        let product = plain_in * DMatrix::from_row_slice(PATCH, PATCH, matrix);
        // Row-major, as conv 1's weights.
        let mapped: Vec<f32> = product.transpose().iter().map(|&x| x as f32).collect();
        // W μ with W the plain weights: the result when folding, the input
        // when unfolding.
        let plain = if sign < 0.0 { &mapped } else { &v };
        let shift: Vec<f64> = plain
            .chunks_exact(PATCH)
            .map(|w| {
                sign * w
                    .iter()
                    .zip(&self.mean)
                    .map(|(&w, m)| f64::from(w) * m)
                    .sum::<f64>()
            })
            .collect();
        net.conv1.weight = replace_values(net.conv1.weight, mapped);
        if let Some(bias) = net.conv1.bias.take() {
            let moved: Vec<f32> = values(&bias.val())?
                .iter()
                .zip(&shift)
                .map(|(&x, s)| (f64::from(x) + s) as f32)
                .collect();
            net.conv1.bias = Some(replace_values(bias, moved));
        }
        Ok(net)
    }
}

impl ConvNet {
    /// Conv 1 of positions `[batch, 69, frames + 6]` (padded), its weights
    /// read as whitened-basis V and c (see the module's doc).
    pub(crate) fn conv1_whitened(&self, padded: Tensor<3>, first: &FirstLayer) -> Tensor<3> {
        let (w, bias) = self.conv1_whitened_weights(first);
        conv1d(padded, w, bias, ConvOptions::new([1], [0], [1], 1))
    }

    /// Conv 1's weights `[128, 69, 7]` and bias in the positions' basis, as
    /// differentiable functions of the whitened-basis V and c.
    pub(crate) fn conv1_whitened_weights(
        &self,
        first: &FirstLayer,
    ) -> (Tensor<3>, Option<Tensor<1>>) {
        let v = self.conv1.weight.val();
        let [outputs, channels, kernel] = v.dims();
        let w = v
            .reshape([outputs, channels * kernel])
            .matmul(first.forward.clone());
        let bias = self
            .conv1
            .bias
            .as_ref()
            .map(|c| c.val() - w.clone().matmul(first.mean.clone()).reshape([outputs]));
        (w.reshape([outputs, channels, kernel]), bias)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tensor's values; in tests a failed read is a failure.
    fn values<const D: usize>(t: &Tensor<D>) -> Vec<f32> {
        crate::network::values(t).unwrap()
    }
    use crate::backend::Backend;
    use crate::network::VGRF_OUTPUTS;
    use rand::{Rng, SeedableRng};

    fn windows(frames: usize, count: usize) -> Vec<Vec<f32>> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        (0..count)
            .map(|_| {
                let base: Vec<f32> = (0..INPUT_CHANNELS)
                    .map(|_| rng.random_range(-1.0..1.0))
                    .collect();
                let speed: Vec<f32> = (0..INPUT_CHANNELS)
                    .map(|_| rng.random_range(-0.02..0.02))
                    .collect();
                (0..frames)
                    .flat_map(|t| {
                        let noise: Vec<f32> = (0..INPUT_CHANNELS)
                            .map(|_| rng.random_range(-0.003..0.003))
                            .collect();
                        (0..INPUT_CHANNELS)
                            .map(|c| base[c] + speed[c] * t as f32 + noise[c])
                            .collect::<Vec<f32>>()
                    })
                    .collect()
            })
            .collect()
    }

    /// Conv 1 in f64 from V, c, P and μ directly (W = V P, b = c - W μ), at
    /// every output channel and frame of `x` (frames x 69, edges replicated),
    /// with each value's magnitude m = Σⱼ (Σᵢ |Vᵢ||Pᵢⱼ|)(|xⱼ| + |μⱼ|) + |c|,
    /// which bounds the rounding of any f32 evaluation of it.
    fn conv1_reference(net: &ConvNet, wh: &Whitening, x: &[f32]) -> (Vec<f64>, Vec<f64>) {
        let v = values(&net.conv1.weight.val());
        let c = values(&net.conv1.bias.as_ref().expect("bias").val());
        let outputs = c.len();
        let frames = x.len() / INPUT_CHANNELS;
        let (mut y, mut m) = (vec![0.0; outputs * frames], vec![0.0; outputs * frames]);
        let mut p = vec![0.0f64; PATCH];
        for o in 0..outputs {
            let row = &v[o * PATCH..(o + 1) * PATCH];
            let (mut w, mut wabs) = (vec![0.0f64; PATCH], vec![0.0f64; PATCH]);
            for (i, &vi) in row.iter().enumerate() {
                for j in 0..PATCH {
                    let f = wh.forward[i * PATCH + j];
                    w[j] += f64::from(vi) * f;
                    wabs[j] += f64::from(vi).abs() * f.abs();
                }
            }
            let b = f64::from(c[o]) - w.iter().zip(&wh.mean).map(|(a, b)| a * b).sum::<f64>();
            for t in 0..frames {
                patch(x, frames, t, &mut p);
                y[o * frames + t] = b + w.iter().zip(&p).map(|(a, b)| a * b).sum::<f64>();
                m[o * frames + t] = f64::from(c[o]).abs()
                    + (0..PATCH)
                        .map(|j| wabs[j] * (p[j].abs() + wh.mean[j].abs()))
                        .sum::<f64>();
            }
        }
        (y, m)
    }

    #[test]
    fn the_whitened_network_is_the_folded_plain_one() {
        // Folding changes conv 1 only, so the two networks are the same
        // function when their conv 1 outputs are. Each f32 conv 1 (the
        // whitened one forms V P and c - V P μ in f32; the folded one rounds
        // the f64 W and b) is checked against the f64 reference within the
        // worst-case rounding of its three 483-term sums: 3 x 483 x ε(f32) x m.
        // A wrong basis or mean misses by the order of m itself.
        let device = Backend::Flex.device();
        let data = windows(40, 30);
        let wh = Whitening::estimate(&data, 1).expect("statistics");
        let net = ConvNet::new(VGRF_OUTPUTS, &device);
        let frames = 40;
        let x = Tensor::<3>::from_data(
            TensorData::new(data[0].clone(), [1, frames, INPUT_CHANNELS]),
            &device,
        );
        let half = KERNEL / 2;
        let padded = x
            .clone()
            .swap_dims(1, 2)
            .pad([(half, half)], burn::tensor::ops::PadMode::Edge);
        let (want, magnitude) = conv1_reference(&net, &wh, &data[0]);
        let folded = wh.fold(net.clone()).unwrap();
        let outputs = [
            (
                "whitened",
                values(&net.conv1_whitened(padded.clone(), &wh.tensors(&device))),
            ),
            ("folded", values(&folded.conv1.forward(padded))),
        ];
        let unit = 3.0 * PATCH as f64 * f64::from(f32::EPSILON);
        for (name, got) in &outputs {
            assert_eq!(got.len(), want.len());
            for (k, ((&g, &w), &m)) in got.iter().zip(&want).zip(&magnitude).enumerate() {
                let err = (f64::from(g) - w).abs();
                assert!(err <= unit * m, "{name} conv 1 [{k}]: {g} vs {w} (m {m})");
            }
        }
        // The layers after conv 1 are untouched, bit for bit.
        let after = |n: &ConvNet| {
            let mut all = Vec::new();
            for conv in [&n.conv2, &n.conv3, &n.conv4] {
                all.extend(values(&conv.weight.val()));
                all.extend(conv.bias.iter().flat_map(|b| values(&b.val())));
            }
            for lin in [&n.fc1, &n.fc2, &n.head] {
                all.extend(values(&lin.weight.val()));
                all.extend(lin.bias.iter().flat_map(|b| values(&b.val())));
            }
            all
        };
        assert_eq!(after(&net), after(&folded));
        // And the two networks' outputs agree through the layers, to the f32
        // noise that the conv 1 differences become (measured 0.6e-4 to 1.2e-4
        // of the output scale over six initialisations; a 0.1 % error in the
        // folded bias alone gives 1.1e-3).
        let whitened = values(&net.forward_raw_whitened(x.clone(), Some(&wh.tensors(&device))));
        let plain = values(&folded.forward_raw(x));
        let scale = plain.iter().fold(0f32, |m, v| m.max(v.abs()));
        for (a, b) in whitened.iter().zip(&plain) {
            assert!((a - b).abs() <= 5e-4 * scale, "{a} vs {b}");
        }
        // Unfolding the folded network gives back V and c.
        let back = wh.unfold(folded).unwrap();
        let (v0, v1) = (
            values(&net.conv1.weight.val()),
            values(&back.conv1.weight.val()),
        );
        let vmax = v0.iter().fold(0f32, |m, v| m.max(v.abs()));
        for (a, b) in v0.iter().zip(&v1) {
            assert!((a - b).abs() <= 1e-3 * vmax, "{a} vs {b}");
        }
        assert_eq!(back.conv1.weight.id, net.conv1.weight.id);
    }

    #[test]
    fn whitened_patches_have_unit_covariance() {
        let data = windows(60, 40);
        let wh = Whitening::estimate(&data, 1).expect("statistics");
        // P Σ P = I on the directions above the floor: check with the
        // trace of P Σ P over the patch dimension, through P⁻¹ P = I.
        for i in (0..PATCH).step_by(37) {
            for j in (0..PATCH).step_by(41) {
                let s: f64 = (0..PATCH)
                    .map(|k| wh.forward[i * PATCH + k] * wh.inverse[k * PATCH + j])
                    .sum();
                let want = f64::from(u8::from(i == j));
                assert!((s - want).abs() < 1e-6, "P P⁻¹[{i}][{j}] = {s}");
            }
        }
        assert!(wh.eigenvalues[0] >= wh.eigenvalues[PATCH - 1]);
    }
}
