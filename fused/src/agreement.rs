//! How the fused layers' agreement with burn's generic layers is measured:
//! the generic layers run on ndarray (the portable reference), and a tensor
//! agrees when its largest difference from the reference, relative to the
//! reference's largest magnitude, is below [`TOLERANCE`]. This crate's tests
//! measure each layer so, underfoot-models the whole network.

use burn::tensor::{Device, Tensor};

/// The bound the fused layers are held to, relative.
pub const TOLERANCE: f64 = 1e-5;

/// The largest difference between two tensors' values, relative to the
/// largest magnitude of the reference: infinite where the two differ in
/// size, are empty or cannot be read as f32.
pub fn relative_difference<const D: usize>(ours: &Tensor<D>, reference: &Tensor<D>) -> f64 {
    let read = |t: &Tensor<D>| t.clone().into_data().try_to_vec::<f32>().ok();
    let (Some(a), Some(b)) = (read(ours), read(reference)) else {
        return f64::INFINITY;
    };
    if a.len() != b.len() || a.is_empty() {
        return f64::INFINITY;
    }
    let scale = b.iter().fold(0.0f64, |m, v| m.max(f64::from(v.abs())));
    let worst = a
        .iter()
        .zip(&b)
        .fold(0.0f64, |m, (x, y)| m.max(f64::from((x - y).abs())));
    if scale == 0.0 { worst } else { worst / scale }
}

/// The device the generic layers run on as the reference.
#[allow(deprecated)] // burn marks NdArray deprecated; it is our portable reference
pub fn reference_device() -> Device {
    Device::ndarray()
}
