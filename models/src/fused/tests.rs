//! The fused layers against the generic ones: outputs and gradients.
//!
//! The reference runs on ndarray. On flex, the generic backward pass itself
//! is off now and then: in 4 of 12 random batches of 64 x 240 frames its
//! position gradients differed from ndarray's by up to 1.5e-2 of their
//! largest value, around a dozen frames of one sequence, while the fused
//! layers and ndarray agreed within 1.2e-6 every time.

use burn::module::Module;
use burn::nn::DropoutConfig;
use burn::tensor::{Device, Distribution, Tensor};

use crate::network::{ConvNet, INPUT_CHANNELS, VGRF_OUTPUTS};

/// The largest difference between two tensors' values, relative to the
/// largest magnitude of the reference.
fn relative_difference<const D: usize>(ours: &Tensor<D>, reference: &Tensor<D>) -> f64 {
    let a = ours.clone().into_data().to_vec::<f32>().expect("f32");
    let b = reference.clone().into_data().to_vec::<f32>().expect("f32");
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(0.0f64, |m, v| m.max(f64::from(v.abs())));
    let worst = a
        .iter()
        .zip(&b)
        .fold(0.0f64, |m, (x, y)| m.max(f64::from((x - y).abs())));
    if scale == 0.0 { worst } else { worst / scale }
}

/// A fresh Ψ without dropout (so that two passes see the same network), and
/// positions around a standing body's scale.
fn network_and_input(batch: usize, frames: usize, device: &Device) -> (ConvNet, Tensor<3>) {
    let mut net = ConvNet::new(VGRF_OUTPUTS, device);
    net.dropout = DropoutConfig::new(0.0).init();
    let x = Tensor::<3>::random(
        [batch, frames, INPUT_CHANNELS],
        Distribution::Uniform(-1.0, 1.0),
        device,
    );
    (net, x)
}

const TOLERANCE: f64 = 1e-5;
const SHAPES: [(usize, usize); 6] = [(1, 1), (1, 5), (1, 240), (64, 1), (64, 5), (64, 240)];

#[allow(deprecated)] // burn marks NdArray deprecated; it is our portable reference
fn reference_device() -> Device {
    Device::ndarray()
}

fn on(t: &Tensor<3>, device: &Device) -> Tensor<3> {
    Tensor::from_data(t.clone().into_data(), device)
}

#[test]
fn fused_inference_equals_the_generic_layers() {
    let (device, reference) = (Device::flex(), reference_device());
    for (batch, frames) in SHAPES {
        let (net, x) = network_and_input(batch, frames, &device);
        let fused = net.forward_raw(x.clone());
        assert_eq!(fused.dims(), [batch, frames, VGRF_OUTPUTS]);
        let generic = net
            .clone()
            .to_device(&reference)
            .forward_raw(on(&x, &reference));
        let d = relative_difference(&fused, &generic);
        assert!(d < TOLERANCE, "batch {batch}, {frames} frames: {d:e}");
        // On flex, the generic layers can be asked for too.
        let d = relative_difference(&net.forward_raw_generic(x.clone(), None), &generic);
        assert!(
            d < TOLERANCE,
            "flex's generic, batch {batch}, {frames} frames: {d:e}"
        );
        let vgrf = net.vgrf(x);
        let d = relative_difference(&vgrf, &crate::network::softplus(generic));
        assert!(
            d < TOLERANCE,
            "softplus head, batch {batch}, {frames} frames: {d:e}"
        );
    }
}

/// Every shape but 64 x 240, whose backward pass takes ndarray over three
/// minutes here: that one is held to the sum of its sequences' (below).
#[test]
fn fused_gradients_equal_the_generic_layers() {
    let (device, reference) = (Device::flex().autodiff(), reference_device().autodiff());
    for (batch, frames) in SHAPES.into_iter().filter(|&s| s != (64, 240)) {
        let (net, x) = network_and_input(batch, frames, &device);
        let target = Tensor::<3>::random(
            [batch, frames, VGRF_OUTPUTS],
            Distribution::Uniform(0.0, 0.5),
            &device,
        );
        // The MSLE of training.
        let msle = |f: Tensor<3>, t: Tensor<3>| (f.log1p() - t.log1p()).powi_scalar(2).mean();
        let x = x.require_grad();
        let fused = msle(net.vgrf(x.clone()), target.clone()).backward();
        let ref_net = net.clone().fork(&reference);
        let ref_x = on(&x, &reference).require_grad();
        let generic = msle(
            crate::network::softplus(ref_net.forward_raw(ref_x.clone())),
            on(&target, &reference),
        )
        .backward();
        let check = |name: &str, a: Option<Tensor<3>>, b: Option<Tensor<3>>| {
            let a = a.unwrap_or_else(|| panic!("no fused gradient of {name}"));
            let b = b.unwrap_or_else(|| panic!("no reference gradient of {name}"));
            let d = relative_difference(&a, &b);
            assert!(
                d < TOLERANCE,
                "{name}, batch {batch}, {frames} frames: {d:e}"
            );
        };
        let flat1 = |t: Option<Tensor<1>>| t.map(|t| t.reshape([1, 1, -1]));
        let flat2 = |t: Option<Tensor<2>>| t.map(|t| t.unsqueeze::<3>());
        check("positions", x.grad(&fused), ref_x.grad(&generic));
        let convs = |n: &ConvNet| {
            [
                n.conv1.clone(),
                n.conv2.clone(),
                n.conv3.clone(),
                n.conv4.clone(),
            ]
        };
        for (i, (ours, theirs)) in convs(&net).iter().zip(convs(&ref_net).iter()).enumerate() {
            check(
                &format!("conv {} weight", i + 1),
                ours.weight.val().grad(&fused),
                theirs.weight.val().grad(&generic),
            );
            check(
                &format!("conv {} bias", i + 1),
                flat1(ours.bias.as_ref().and_then(|b| b.val().grad(&fused))),
                flat1(theirs.bias.as_ref().and_then(|b| b.val().grad(&generic))),
            );
        }
        let fcs = |n: &ConvNet| [n.fc1.clone(), n.fc2.clone(), n.head.clone()];
        for (name, (ours, theirs)) in ["fc 1", "fc 2", "head"]
            .into_iter()
            .zip(fcs(&net).iter().zip(fcs(&ref_net).iter()))
        {
            check(
                &format!("{name} weight"),
                flat2(ours.weight.val().grad(&fused)),
                flat2(theirs.weight.val().grad(&generic)),
            );
            if let (Some(a), Some(b)) = (ours.bias.as_ref(), theirs.bias.as_ref()) {
                check(
                    &format!("{name} bias"),
                    flat1(a.val().grad(&fused)),
                    flat1(b.val().grad(&generic)),
                );
            }
        }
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
    let target = Tensor::<3>::random(
        [batch, frames, VGRF_OUTPUTS],
        Distribution::Uniform(0.0, 0.5),
        &device,
    );
    let msle = |f: Tensor<3>, t: Tensor<3>| (f.log1p() - t.log1p()).powi_scalar(2).mean();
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
            Tensor::<3>::from_data(x.clone().slice([b..b + 1]).into_data(), &device).require_grad();
        let tb = target.clone().slice([b..b + 1]);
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

#[test]
#[ignore]
fn tmp_time_training_parts() {
    use burn::optim::{AdamConfig, GradientsParams, Optimizer};
    let device = Device::flex().autodiff();
    for p in [0.2, 0.0] {
        let mut net = ConvNet::new(VGRF_OUTPUTS, &device);
        net.dropout = DropoutConfig::new(p).init();
        let x = Tensor::<3>::random([64, 240, 69], Distribution::Default, &device);
        let y = Tensor::<3>::random([64, 240, 32], Distribution::Default, &device);
        let mut optim = AdamConfig::new().init();
        for i in 0..3 {
            let t = std::time::Instant::now();
            let f = net.vgrf(x.clone());
            let loss = (f.log1p() - y.clone().log1p()).powi_scalar(2).mean();
            let _ = loss.clone().into_data();
            let t1 = t.elapsed();
            let g = loss.backward();
            let t2 = t.elapsed();
            let grads = GradientsParams::from_grads(g, &net);
            net = optim.step(3e-5, net.clone(), grads);
            let _ = net.conv1.weight.val().into_data();
            eprintln!(
                "p {p} run {i}: forward {t1:?}, backward {:?}, adam {:?}",
                t2 - t1,
                t.elapsed() - t2
            );
        }
    }
    let x = Tensor::<3>::random([64, 240, 256], Distribution::Default, &device);
    let d = DropoutConfig::new(0.2).init();
    for _ in 0..3 {
        let t = std::time::Instant::now();
        let y = d.forward(x.clone());
        let _ = y.into_data();
        eprintln!("one dropout forward: {:?}", t.elapsed());
    }
}
