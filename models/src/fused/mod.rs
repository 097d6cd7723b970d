//! Ψ on the fused layers of `underfoot_fused` (flex's one-GEMM convolutions,
//! Winograd and the AVX-512 micro-kernel, the workspace's only unsafe code):
//! the layers the network calls, the dropout that goes with them, and the
//! check (`check`) that holds the whole of Ψ on them to the generic layers.

pub mod check;

use burn::backend::DispatchDevice;
use burn::tensor::{Distribution, Tensor, TensorData};

pub use underfoot_fused::{Activation, conv7, dense, supported};

use crate::ModelError;

/// Dropout as burn's `Dropout` does it (only on an autodiff device, kept
/// values scaled by 1 / (1 - prob)), with the mask drawn in bulk: burn draws
/// one f32 per element from its device RNG (70 ms for a 64 x 240 x 256
/// batch here); this draws one seed from it, so that a seeded device still
/// gives the same masks, then fills the mask from ChaCha8 streams in
/// parallel chunks. Panics, saying what failed, where the seed cannot be
/// read from the device's draws.
pub fn dropout(x: Tensor<3>, prob: f64) -> Tensor<3> {
    let device = x.device();
    if prob <= 0.0 || !matches!(device.as_dispatch(), DispatchDevice::Autodiff(_)) {
        return x;
    }
    use rand::{Rng, SeedableRng};
    use rayon::prelude::*;
    const CHUNK: usize = 1 << 16;
    let draws = Tensor::<1>::random([2], Distribution::Uniform(0.0, 16_777_216.0), &device);
    let seed = dropout_seed(&draws.into_data()).unwrap_or_else(|e| panic!("dropout: {e}"));
    let keep = 1.0 - prob;
    let threshold = (keep * 4_294_967_296.0) as u64;
    let scale = (1.0 / keep) as f32;
    let shape = x.dims();
    let mut mask = vec![0.0f32; shape.iter().product()];
    mask.par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(i, chunk)| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(i as u64);
            for m in chunk {
                if u64::from(rng.random::<u32>()) < threshold {
                    *m = scale;
                }
            }
        });
    x * Tensor::from_data(TensorData::new(mask, shape), &device)
}

/// A dropout mask's seed from the device RNG's two draws of 24 bits, read
/// whatever the device's float type; an error names what could not be read
/// (it used to seed 0, which drops the same values at every step).
fn dropout_seed(draws: &TensorData) -> Result<u64, ModelError> {
    let values = draws
        .try_to_vec_as::<f64>()
        .map_err(|e| ModelError::Tensor {
            shape: draws.shape().to_vec(),
            what: format!("the seed drawn from the device RNG could not be read: {e}"),
        })?;
    if values.len() != 2 {
        return Err(ModelError::Tensor {
            shape: draws.shape().to_vec(),
            what: format!(
                "the seed takes 2 draws, the device RNG gave {}",
                values.len()
            ),
        });
    }
    Ok(values.iter().fold(0u64, |s, &v| (s << 24) | v as u64))
}

#[cfg(test)]
mod tests;
