//! The fused layers against the generic ones: outputs and gradients.
//!
//! The reference runs on ndarray. On flex, the generic backward pass itself
//! is off now and then: in 4 of 12 random batches of 64 x 240 frames its
//! position gradients differed from ndarray's by up to 1.5e-2 of their
//! largest value, around a dozen frames of one sequence, while the fused
//! layers and ndarray agreed within 1.2e-6 every time.

use burn::module::Module;
use burn::tensor::{Device, Tensor};

use super::check::{
    TOLERANCE, compare_gradients, compare_outputs, msle, network_and_input, reference_device,
    relative_difference, vgrf_target,
};
use crate::network::ConvNet;

const SHAPES: [(usize, usize); 6] = [(1, 1), (1, 5), (1, 240), (64, 1), (64, 5), (64, 240)];

fn assert_within(compared: Vec<(String, f64)>, batch: usize, frames: usize) {
    for (name, d) in compared {
        assert!(
            d < TOLERANCE,
            "{name}, batch {batch}, {frames} frames: {d:e}"
        );
    }
}

#[test]
fn fused_inference_equals_the_generic_layers() {
    for (batch, frames) in SHAPES {
        let compared = compare_outputs(batch, frames);
        assert_eq!(compared.len(), 2, "raw outputs and vGRFs");
        assert_within(compared, batch, frames);
    }
}

#[test]
fn flex_generic_inference_is_the_reference_too() {
    let (net, x) = network_and_input(64, 240, &Device::flex());
    let reference = reference_device();
    let generic = net
        .clone()
        .to_device(&reference)
        .forward_raw(Tensor::from_data(x.clone().into_data(), &reference));
    let d = relative_difference(&net.forward_raw_generic(x, None), &generic);
    assert!(d < TOLERANCE, "{d:e}");
}

/// Every shape but 64 x 240, whose backward pass takes ndarray over three
/// minutes here: that one is held to the sum of its sequences' (below).
#[test]
fn fused_gradients_equal_the_generic_layers() {
    for (batch, frames) in SHAPES.into_iter().filter(|&s| s != (64, 240)) {
        let compared = compare_gradients(batch, frames);
        assert_eq!(
            compared.len(),
            1 + 8 + 5,
            "positions, 4 convs x 2, fc 1, fc 2, head"
        );
        assert_within(compared, batch, frames);
    }
}

/// The batch's gradients are the sums of its sequences' (the loss is a mean of
/// equal-length sequences' means, so each sequence counts 1/64), which holds
/// the batched layout (sequences end to end in one GEMM) at 64 x 240 to the
/// single-sequence pass checked against ndarray above.
#[test]
fn fused_batch_gradients_are_the_sums_of_its_sequences() {
    let device = Device::flex().autodiff();
    let (batch, frames) = (64, 240);
    let (net, x) = network_and_input(batch, frames, &device);
    let target = vgrf_target(batch, frames, &device);
    let params = |n: &ConvNet| {
        vec![
            n.conv1.weight.val(),
            n.conv2.weight.val(),
            n.conv3.weight.val(),
            n.conv4.weight.val(),
        ]
    };
    let x = x.require_grad();
    let grads = msle(net.vgrf(x.clone()), target.clone()).backward();
    let whole: Vec<Tensor<3>> = params(&net)
        .iter()
        .map(|w| w.grad(&grads).expect("weight gradient"))
        .collect();
    let whole_x = x.grad(&grads).expect("position gradient");
    let mut summed: Vec<Option<Tensor<3>>> = vec![None; 4];
    let mut per_sequence_x = Vec::new();
    for b in 0..batch {
        let xb =
            Tensor::<3>::from_data(x.clone().narrow(0, b, 1).into_data(), &device).require_grad();
        let tb = target.clone().narrow(0, b, 1);
        let grads = msle(net.vgrf(xb.clone()), tb).backward();
        for (sum, w) in summed.iter_mut().zip(params(&net)) {
            let g = w
                .grad(&grads)
                .expect("weight gradient")
                .div_scalar(batch as f32);
            *sum = Some(match sum.take() {
                Some(s) => s + g,
                None => g,
            });
        }
        per_sequence_x.push(
            xb.grad(&grads)
                .expect("position gradient")
                .div_scalar(batch as f32),
        );
    }
    for (i, (a, b)) in whole.iter().zip(summed).enumerate() {
        let d = relative_difference(a, &b.expect("summed"));
        assert!(d < TOLERANCE, "conv {} weight: {d:e}", i + 1);
    }
    let d = relative_difference(&whole_x, &Tensor::cat(per_sequence_x, 0));
    assert!(d < TOLERANCE, "positions: {d:e}");
}

/// The dropout seed is read whatever the float type of the device's draws
/// (an f64 draw used to be read as no values, and every mask seeded 0).
#[test]
fn the_dropout_seed_is_read_from_any_float_type() {
    use burn::tensor::TensorData;
    let want = (1u64 << 24) | 2;
    let f32s = TensorData::new(vec![1.0f32, 2.0], [2]);
    let f64s = TensorData::new(vec![1.0f64, 2.0], [2]);
    assert_eq!(super::dropout_seed(&f32s).expect("f32 draws"), want);
    assert_eq!(super::dropout_seed(&f64s).expect("f64 draws"), want);
}

/// Draws that are not the seed's two are an error that says so.
#[test]
fn a_dropout_seed_of_the_wrong_draws_is_an_error() {
    use burn::tensor::TensorData;
    let err = super::dropout_seed(&TensorData::new(vec![1.0f32], [1]))
        .expect_err("one draw is not a seed");
    assert!(
        err.to_string()
            .contains("the seed takes 2 draws, the device RNG gave 1"),
        "{err}"
    );
}
