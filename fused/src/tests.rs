//! Each fused layer against burn's generic layers on ndarray: outputs, and
//! the gradients of the input, the weights and the bias, for Ψ's widths and
//! every activation; on this CPU, and re-run under QEMU on CPUs without
//! AVX-512 (the AVX2 and SSE2 arms of gemm and of `simd::widest`, and gemm in
//! place of the micro-kernel).

use std::process::Command;

use burn::tensor::activation::{elu, softplus};
use burn::tensor::module::conv1d;
use burn::tensor::ops::{ConvOptions, PadMode};
use burn::tensor::{Device, Distribution, Tensor};

use crate::agreement::{TOLERANCE, reference_device, relative_difference};
use crate::{Activation, conv7, dense, gemm_kernels, supported};

/// Set by the emulated runs: the kernels gemm must find on the emulated CPU.
const EXPECT_KERNELS: &str = "UNDERFOOT_FUSED_EXPECT_KERNELS";

const ACTIVATIONS: [Activation; 3] = [Activation::Identity, Activation::Elu, Activation::Softplus];

/// `[batch, frames]`: one frame (the padding is all of the kernel's input),
/// fewer frames than the kernel, an odd count (a half Winograd tile), and
/// rows enough for two Winograd tasks (96 tiles each), two inference dense
/// tasks (240 rows) and two gradient chunks (256 rows).
const SHAPES: [[usize; 2]; 4] = [[1, 1], [1, 5], [2, 7], [3, 100]];

/// The convolutions `[inputs, outputs]` and activations: Ψ's three widths
/// with its ELU, and the other activations at the first width.
const CONVS: [([usize; 2], Activation); 5] = [
    ([69, 128], Activation::Elu),
    ([128, 256], Activation::Elu),
    ([256, 256], Activation::Elu),
    ([69, 128], Activation::Identity),
    ([69, 128], Activation::Softplus),
];

fn on<const D: usize>(t: &Tensor<D>, device: &Device) -> Tensor<D> {
    Tensor::from_data(t.clone().into_data(), device)
}

fn uniform<const D: usize>(shape: [usize; D], half_width: f64, device: &Device) -> Tensor<D> {
    Tensor::random(
        shape,
        Distribution::Uniform(-half_width, half_width),
        device,
    )
}

fn generic_activation(z: Tensor<3>, act: Activation) -> Tensor<3> {
    match act {
        Activation::Identity => z,
        Activation::Elu => elu(z, 1.0),
        Activation::Softplus => softplus(z, 1.0),
    }
}

/// The reference convolution: channels first, 3 edge frames each side,
/// burn's `conv1d`, channels last again.
fn generic_conv7(x: Tensor<3>, w: Tensor<3>, b: Tensor<1>, act: Activation) -> Tensor<3> {
    let padded = x.swap_dims(1, 2).pad([(3, 3)], PadMode::Edge);
    let z = conv1d(padded, w, Some(b), ConvOptions::new([1], [0], [1], 1));
    generic_activation(z.swap_dims(1, 2), act)
}

fn generic_dense(x: Tensor<3>, w: Tensor<2>, b: Option<Tensor<1>>, act: Activation) -> Tensor<3> {
    let z = x.matmul(w.unsqueeze::<3>());
    let z = match b {
        Some(b) => z + b.unsqueeze::<3>(),
        None => z,
    };
    generic_activation(z, act)
}

fn tracked_on<const D: usize>(t: &Tensor<D>, device: &Device) -> Tensor<D> {
    let t = on(t, device);
    if device.is_autodiff() {
        t.require_grad()
    } else {
        t
    }
}

/// A layer's inputs: x `[batch, frames, inputs]`, its weights and its bias.
struct Inputs<const W: usize> {
    x: Tensor<3>,
    w: Tensor<W>,
    b: Option<Tensor<1>>,
}

impl<const W: usize> Inputs<W> {
    /// A copy on `device`, its tensors tracked where `device` is autodiff's.
    fn on(&self, device: &Device) -> Inputs<W> {
        Inputs {
            x: tracked_on(&self.x, device),
            w: tracked_on(&self.w, device),
            b: self.b.as_ref().map(|b| tracked_on(b, device)),
        }
    }
}

/// The relative differences of a layer's output and of its three gradients
/// (of Σ y · r, r random, so that every output's gradient differs), fused
/// on flex against generic on ndarray, each named.
fn compare<const W: usize>(
    inputs: &Inputs<W>,
    fused: impl Fn(&Inputs<W>) -> Tensor<3>,
    generic: impl Fn(&Inputs<W>) -> Tensor<3>,
) -> Vec<(&'static str, f64)> {
    let (ours, reference) = (Device::flex().autodiff(), reference_device().autodiff());
    assert!(supported(&ours) && supported(&Device::flex()) && !supported(&reference));
    let (a, b) = (inputs.on(&ours), inputs.on(&reference));
    let (ya, yb) = (fused(&a), generic(&b));
    let r = uniform(ya.dims(), 1.0, &ours);
    let ga = (ya.clone() * r.clone()).sum().backward();
    let gb = (yb.clone() * on(&r, &reference)).sum().backward();
    let inference = fused(&inputs.on(&Device::flex()));
    let grad = |t: Option<Tensor<3>>, u: Option<Tensor<3>>| match (t, u) {
        (Some(t), Some(u)) => relative_difference(&t, &u),
        _ => f64::INFINITY,
    };
    let flat = |t: &Tensor<W>, g| t.grad(g).map(|t: Tensor<W>| t.reshape([1, 1, -1]));
    let mut out = vec![
        ("training output", relative_difference(&ya, &yb)),
        ("inference output", relative_difference(&inference, &yb)),
        ("input gradient", grad(a.x.grad(&ga), b.x.grad(&gb))),
        ("weight gradient", grad(flat(&a.w, &ga), flat(&b.w, &gb))),
    ];
    if let (Some(ba), Some(bb)) = (&a.b, &b.b) {
        let flat = |t: &Tensor<1>, g| t.grad(g).map(|t| t.reshape([1, 1, -1]));
        out.push(("bias gradient", grad(flat(ba, &ga), flat(bb, &gb))));
    }
    out
}

/// Every layer Ψ has, and each activation, at `shapes`: the failures, named.
fn disagreements(shapes: &[[usize; 2]]) -> Vec<String> {
    let flex = Device::flex();
    let mut failed = Vec::new();
    let mut judge = |what: String, compared: Vec<(&str, f64)>, want: usize| {
        if compared.len() != want {
            failed.push(format!("{what}: {} of {want} compared", compared.len()));
        }
        for (name, d) in compared {
            if d.is_nan() || d >= TOLERANCE {
                failed.push(format!("{what}, {name}: {d:e}"));
            }
        }
    };
    for &[batch, frames] in shapes {
        for ([inputs, outputs], act) in CONVS {
            let layer = Inputs {
                x: uniform([batch, frames, inputs], 1.0, &flex),
                w: uniform([outputs, inputs, 7], 0.1, &flex),
                b: Some(uniform([outputs], 0.5, &flex)),
            };
            let compared = compare(
                &layer,
                |l| conv7(l.x.clone(), l.w.clone(), l.b.clone().expect("bias"), act),
                |l| generic_conv7(l.x.clone(), l.w.clone(), l.b.clone().expect("bias"), act),
            );
            let what = format!("conv7 {inputs} -> {outputs}, {act:?}, {batch} x {frames}");
            judge(what, compared, 5);
        }
        for act in ACTIVATIONS {
            // fc 1 and fc 2 (256 -> 256, biased), and the head (256 -> 32, no bias).
            for (outputs, biased) in [(256, true), (32, false)] {
                let layer = Inputs {
                    x: uniform([batch, frames, 256], 1.0, &flex),
                    w: uniform([256, outputs], 0.1, &flex),
                    b: biased.then(|| uniform([outputs], 0.5, &flex)),
                };
                let compared = compare(
                    &layer,
                    |l| dense(l.x.clone(), l.w.clone(), l.b.clone(), act),
                    |l| generic_dense(l.x.clone(), l.w.clone(), l.b.clone(), act),
                );
                let what = format!("dense 256 -> {outputs}, {act:?}, {batch} x {frames}");
                judge(what, compared, if biased { 5 } else { 4 });
            }
        }
    }
    failed
}

/// Natively at every shape; under emulation (`EXPECT_KERNELS` set), after
/// checking that gemm found the emulated CPU's kernels, at the three short
/// ones (the same code paths; the longest only splits them into more tasks,
/// and emulation is some 10 times slower).
#[test]
#[cfg_attr(
    miri,
    ignore = "burn's tensors: the kernels' own tests cover the unsafe code"
)]
fn every_fused_layer_agrees_with_the_generic_one() {
    let shapes = match std::env::var(EXPECT_KERNELS) {
        Ok(want) => {
            assert_eq!(gemm_kernels(), want, "the emulated CPU's kernels");
            &SHAPES[..3]
        }
        Err(_) => &SHAPES[..],
    };
    println!("gemm kernels: {}", gemm_kernels());
    let failed = disagreements(shapes);
    assert!(
        failed.is_empty(),
        "beyond {TOLERANCE:e}:\n{}",
        failed.join("\n")
    );
}

/// This test binary again under QEMU's user-mode emulation of a Haswell
/// (AVX2 + FMA, no AVX-512) and of a plain x86-64 (SSE2 only). Skips, saying
/// why, where `qemu-x86_64` is absent (`.ci/run` installs Debian's
/// qemu-user; under `UNDERFOOT_REQUIRE_EXTERNAL=1` its absence fails).
#[cfg(target_arch = "x86_64")]
#[test]
#[cfg_attr(
    miri,
    ignore = "burn's tensors: the kernels' own tests cover the unsafe code"
)]
fn every_fused_layer_agrees_on_cpus_without_avx512() {
    let needs = underfoot_external::needs!().tool(
        "qemu-x86_64",
        &["--version"],
        "install Debian's qemu-user (.ci/run does)",
    );
    if needs.check().is_none() {
        return;
    }
    let exe = std::env::current_exe().expect("this test binary's path");
    for (cpu, kernels) in [("Haswell", "AVX2+FMA"), ("qemu64", "scalar (no AVX2)")] {
        let output = Command::new("qemu-x86_64")
            .args(["-cpu", cpu])
            .arg(&exe)
            .args([
                "--exact",
                "tests::every_fused_layer_agrees_with_the_generic_one",
                "--nocapture",
            ])
            .env(EXPECT_KERNELS, kernels)
            .output()
            .expect("run the tests under qemu");
        let stdout = String::from_utf8_lossy(&output.stdout);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            output.status.success(),
            "{cpu}: the layers disagree\n{stdout}\n{stderr}"
        );
        assert!(
            stdout.contains(&format!("gemm kernels: {kernels}")) && stdout.contains("1 passed"),
            "{cpu}: expected the one test on gemm's {kernels} kernels\n{stdout}\n{stderr}"
        );
    }
}
