//! The fused layers held to the generic ones on ndarray, the portable
//! reference: Ψ's outputs and every gradient of the training loss, as the
//! largest difference relative to the reference tensor's largest magnitude.
//! The unit tests and `underfoot bench models --check` both use it; each
//! layer on its own, on emulated AVX2-only and SSE2-only CPUs too, is held to
//! burn's generic layers by underfoot-fused's tests.

use burn::module::Module;
use burn::nn::DropoutConfig;
use burn::tensor::{Device, Distribution, Tensor};

/// The MSLE of training (the fused layers' tests take it from here).
pub use crate::metrics::msle;
use crate::network::{ConvNet, INPUT_CHANNELS, VGRF_OUTPUTS, softplus};

/// The bound, the measure and the reference of the fused layers' agreement,
/// and which kernels gemm runs here.
pub use underfoot_fused::agreement::{TOLERANCE, reference_device, relative_difference};
pub use underfoot_fused::gemm_kernels;

fn on<const D: usize>(t: &Tensor<D>, device: &Device) -> Tensor<D> {
    Tensor::from_data(t.clone().into_data(), device)
}

/// A fresh Ψ without dropout (so that both paths see the same network) and
/// positions in [-1, 1] m, on `device`.
pub fn network_and_input(batch: usize, frames: usize, device: &Device) -> (ConvNet, Tensor<3>) {
    let mut net = ConvNet::new(VGRF_OUTPUTS, device);
    net.dropout = DropoutConfig::new(0.0).init();
    let x = Tensor::<3>::random(
        [batch, frames, INPUT_CHANNELS],
        Distribution::Uniform(-1.0, 1.0),
        device,
    );
    (net, x)
}

/// Each compared tensor's name and relative difference, fused on flex
/// against generic on ndarray: the raw outputs, Ψ's softplus outputs, and
/// the MSLE's gradients of the positions and of every parameter.
pub fn compare(batch: usize, frames: usize) -> Vec<(String, f64)> {
    let mut out = compare_outputs(batch, frames);
    out.extend(compare_gradients(batch, frames));
    out
}

pub fn compare_outputs(batch: usize, frames: usize) -> Vec<(String, f64)> {
    let (device, reference) = (Device::flex(), reference_device());
    let (net, x) = network_and_input(batch, frames, &device);
    let generic = net
        .clone()
        .to_device(&reference)
        .forward_raw(on(&x, &reference));
    vec![
        (
            "raw outputs".into(),
            relative_difference(&net.forward_raw(x.clone()), &generic),
        ),
        (
            "vGRFs (softplus head)".into(),
            relative_difference(&net.vgrf(x), &softplus(generic)),
        ),
    ]
}

/// Random vGRF targets in [0, 0.5] body weights, for the loss below.
pub fn vgrf_target(batch: usize, frames: usize, device: &Device) -> Tensor<3> {
    Tensor::<3>::random(
        [batch, frames, VGRF_OUTPUTS],
        Distribution::Uniform(0.0, 0.5),
        device,
    )
}

pub fn compare_gradients(batch: usize, frames: usize) -> Vec<(String, f64)> {
    let (device, reference) = (Device::flex().autodiff(), reference_device().autodiff());
    let (net, x) = network_and_input(batch, frames, &device);
    let target = vgrf_target(batch, frames, &device);
    let x = x.require_grad();
    let fused = msle(net.vgrf(x.clone()), target.clone()).backward();
    let ref_net = net.clone().fork(&reference);
    let ref_x = on(&x, &reference).require_grad();
    let generic = msle(
        softplus(ref_net.forward_raw(ref_x.clone())),
        on(&target, &reference),
    )
    .backward();
    let mut out = Vec::new();
    let mut push = |name: String, d: Option<f64>| out.push((name, d.unwrap_or(f64::INFINITY)));
    let diff = |a: Option<Tensor<3>>, b: Option<Tensor<3>>| Some(relative_difference(&a?, &b?));
    let flat1 = |t: Option<Tensor<1>>| t.map(|t| t.reshape([1, 1, -1]));
    let flat2 = |t: Option<Tensor<2>>| t.map(|t| t.unsqueeze::<3>());
    push(
        "positions' gradient".into(),
        diff(x.grad(&fused), ref_x.grad(&generic)),
    );
    let convs = |n: &ConvNet| {
        [
            n.conv1.clone(),
            n.conv2.clone(),
            n.conv3.clone(),
            n.conv4.clone(),
        ]
    };
    for (i, (ours, theirs)) in convs(&net).iter().zip(convs(&ref_net).iter()).enumerate() {
        push(
            format!("conv {} weight's gradient", i + 1),
            diff(
                ours.weight.val().grad(&fused),
                theirs.weight.val().grad(&generic),
            ),
        );
        push(
            format!("conv {} bias's gradient", i + 1),
            diff(
                flat1(ours.bias.as_ref().and_then(|b| b.val().grad(&fused))),
                flat1(theirs.bias.as_ref().and_then(|b| b.val().grad(&generic))),
            ),
        );
    }
    let fcs = |n: &ConvNet| [n.fc1.clone(), n.fc2.clone(), n.head.clone()];
    for (name, (ours, theirs)) in ["fc 1", "fc 2", "head"]
        .into_iter()
        .zip(fcs(&net).iter().zip(fcs(&ref_net).iter()))
    {
        push(
            format!("{name} weight's gradient"),
            diff(
                flat2(ours.weight.val().grad(&fused)),
                flat2(theirs.weight.val().grad(&generic)),
            ),
        );
        if let (Some(a), Some(b)) = (ours.bias.as_ref(), theirs.bias.as_ref()) {
            push(
                format!("{name} bias's gradient"),
                diff(flat1(a.val().grad(&fused)), flat1(b.val().grad(&generic))),
            );
        }
    }
    out
}
