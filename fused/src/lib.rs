//! underfoot-fused: the layers of the UnderPressure network Ψ fused for
//! burn's flex backend, as a burn backend extension with its own backward.
//!
//! # What it promises
//! - **Layers.** [`conv7`]: act(conv(edge-pad(x), weight) + bias), a temporal
//!   convolution of kernel 7 with 3 edge-replicated frames each side, on
//!   channels-last f32 tensors `[batch, frames, channels]`; [`dense`]: act(x ·
//!   weight + bias), a per-frame layer in burn's `Linear` layout, with or without
//!   a bias. [`Activation`] is the identity, ELU (alpha 1) or softplus, with
//!   exp's argument floored at -30 as Ψ's generic formulas do. With autodiff
//!   (training) a convolution is one GEMM over the whole batch with no im2col
//!   copy (`kernels`); without it (inference, evaluation) Winograd's F(2, 7)
//!   (`winograd`). Any batch, any number of frames (0 included), any widths.
//! - **CPUs.** Any x86-64: gemm picks its AVX-512, AVX2 + FMA or SSE2 kernels
//!   at run time, and this crate's own loops are compiled three times and
//!   chosen the same way (`simd`); the inference products run on an AVX-512F
//!   micro-kernel where the CPU has one (`microkernel`), on gemm elsewhere.
//!   Other targets take gemm's portable kernels. The tests run natively and,
//!   under QEMU's user-mode emulation, on a Haswell (AVX2 + FMA, no AVX-512)
//!   and a plain x86-64 (SSE2 only).
//! - **Agreement.** On [`supported`] devices (flex, with or without autodiff)
//!   each layer's outputs, and the gradients of its input, weights and bias,
//!   are within [`TOLERANCE`] (1e-5) of burn's generic layers on ndarray
//!   (`pad` with `PadMode::Edge`, `conv1d`, `matmul`, burn's `elu` and
//!   `softplus`), as the largest difference relative to the reference's
//!   largest magnitude. On any other device the caller takes the generic
//!   layers (`underfoot-models` does, and holds the whole of Ψ to them).
//!
//! # What is unsafe, and why it is sound
//! This is the only library crate with unsafe code (the others
//! `forbid(unsafe_code)`). Three kinds, each block with a `// SAFETY:` comment
//! (`clippy::undocumented_unsafe_blocks` and `unsafe_op_in_unsafe_fn` are
//! denied here):
//! - GEMMs through raw pointers and strides (`gemm::gemm` and the
//!   micro-kernel), where the convolution reads its padded input as an
//!   overlapping im2col matrix. Every safe entry checks each slice's length
//!   against the shape, and that the shape's sizes fit a `usize`, and panics
//!   naming the buffer before any pointer is formed; the strides are then
//!   products of those checked sizes.
//! - Buffers that a product or a parallel fill writes whole, given their
//!   length (`Vec::set_len`) without being zeroed first.
//! - AVX-512 intrinsics and `#[target_feature]` functions, called only after
//!   `is_x86_feature_detected!` has found the feature on this CPU.
//!
//! # Miri
//! The kernels' own tests (`kernels::`, `microkernel::`, `winograd::`) run
//! under Miri with a nightly toolchain that has it (`rustup component add
//! --toolchain nightly miri rust-src`):
//!
//! ```text
//! MIRIFLAGS="-Zmiri-tree-borrows -Zmiri-permissive-provenance -Zmiri-ignore-leaks" \
//!     cargo +nightly miri test -p underfoot-fused --lib -- kernels:: microkernel:: winograd::
//! ```
//!
//! Under Miri they take smaller shapes, that still span two tasks. The libm
//! sweeps (safe code, a million values each) and the layer tests through
//! burn's tensors are ignored. Tree borrows, because rayon's crossbeam-epoch
//! breaks the Stacked Borrows rules (inside crossbeam's own code, on rayon's
//! worker threads); ignore-leaks, because rayon's workers are still alive
//! when the test harness returns. Miri reports the target's baseline
//! features (SSE2), so gemm runs its kernels for CPUs without AVX2,
//! `simd::widest` the baseline loops, and the micro-kernel is not reached:
//! its AVX-512 arm is checked natively only (its tests compare every value
//! it writes, and that it writes no column past the product's).

#![deny(unsafe_op_in_unsafe_fn)]
#![deny(clippy::undocumented_unsafe_blocks)]

pub mod agreement;
// The kernels take slices and shapes; the tensors' entries below check those
// shapes, and the kernels check them again (they read through raw pointers).
mod kernels;
mod microkernel;
mod simd;
mod winograd;

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::autodiff::{Autodiff, NodeId};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Dispatch, DispatchDevice, Flex, backend_extension};
use burn::tensor::{DType, Device, Tensor, TensorData};
use burn_flex::FlexTensor;

pub use agreement::TOLERANCE;
pub use kernels::Activation;
use kernels::ConvShape;

/// Which kernels gemm runs on this CPU (it chooses at run time).
pub fn gemm_kernels() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            "AVX-512"
        } else if std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
        {
            "AVX2+FMA"
        } else {
            "scalar (no AVX2)"
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        "the target's portable kernels"
    }
}

#[backend_extension(Flex, Autodiff)]
pub trait FusedBackend: burn::backend::Backend {
    /// act(conv(edge-pad(x), weight) + bias): x `[batch, frames, inputs]`,
    /// weight `[outputs, inputs, 7]`, bias `[outputs]`; `[batch, frames, outputs]`.
    fn fused_conv7(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        activation: Activation,
    ) -> FloatTensor<Self>;

    /// act(x · weight + bias): x `[batch, frames, inputs]`, weight `[inputs,
    /// outputs]` (burn's `Linear` layout), bias `[outputs]`.
    fn fused_dense(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        activation: Activation,
    ) -> FloatTensor<Self>;

    /// act(x · weight), without a bias (Ψ's head).
    fn fused_dense_no_bias(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        activation: Activation,
    ) -> FloatTensor<Self>;
}

/// Whether tensors on `device` take the fused layers (flex, with or without
/// autodiff); elsewhere the network runs the generic ones.
pub fn supported(device: &Device) -> bool {
    match device.as_dispatch() {
        DispatchDevice::Flex(_) => true,
        DispatchDevice::Autodiff(inner) => matches!(**inner, DispatchDevice::Flex(_)),
        _ => false,
    }
}

/// A fused temporal convolution on channels-last tensors (see
/// [`FusedBackend::fused_conv7`]); `device` must be [`supported`].
pub fn conv7(
    x: Tensor<3>,
    weight: Tensor<3>,
    bias: Tensor<1>,
    activation: Activation,
) -> Tensor<3> {
    Tensor::from_dispatch(<Dispatch as FusedBackend>::fused_conv7(
        x.into_dispatch(),
        weight.into_dispatch(),
        bias.into_dispatch(),
        activation,
    ))
}

/// A fused per-frame layer (see [`FusedBackend::fused_dense`]).
pub fn dense(
    x: Tensor<3>,
    weight: Tensor<2>,
    bias: Option<Tensor<1>>,
    activation: Activation,
) -> Tensor<3> {
    Tensor::from_dispatch(match bias {
        Some(bias) => <Dispatch as FusedBackend>::fused_dense(
            x.into_dispatch(),
            weight.into_dispatch(),
            bias.into_dispatch(),
            activation,
        ),
        None => <Dispatch as FusedBackend>::fused_dense_no_bias(
            x.into_dispatch(),
            weight.into_dispatch(),
            activation,
        ),
    })
}

/// A contiguous f32 copy of a flex tensor's values (no copy when it already
/// is one) and its shape.
fn f32_tensor(t: FlexTensor) -> FlexTensor {
    if t.dtype() == DType::F32 {
        t.to_contiguous()
    } else {
        FlexTensor::from_data(t.into_data().convert::<f32>())
    }
}

fn values(t: &FlexTensor) -> &[f32] {
    // f32_tensor made it contiguous f32; a view with an offset is sliced.
    let start = t.layout().start_offset();
    &t.storage::<f32>()[start..start + t.layout().num_elements()]
}

fn dims<const D: usize>(t: &FlexTensor) -> [usize; D] {
    let shape = t.layout().shape();
    std::array::from_fn(|i| shape[i])
}

fn flex(values: Vec<f32>, shape: Vec<usize>) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(values, shape))
}

fn conv_shape(x: &FlexTensor, w: &FlexTensor) -> ConvShape {
    let [batch, frames, inputs] = dims::<3>(x);
    let [outputs, w_inputs, kernel] = dims::<3>(w);
    assert!(
        w_inputs == inputs && kernel == kernels::KERNEL,
        "fused conv7: input [{batch}, {frames}, {inputs}] and weight [{outputs}, {w_inputs}, {kernel}] do not fit"
    );
    ConvShape {
        batch,
        frames,
        inputs,
        outputs,
    }
}

/// The pre-activations of a fused convolution, and its shape.
fn conv_pre(x: &FlexTensor, w: &FlexTensor, bias: &FlexTensor) -> (Vec<f32>, ConvShape) {
    let s = conv_shape(x, w);
    (
        kernels::conv_forward(values(x), values(w), values(bias), s),
        s,
    )
}

/// A per-frame layer's shape `[rows, inputs, outputs]` and its output
/// tensor's shape.
fn dense_shape(x: &FlexTensor, w: &FlexTensor) -> ([usize; 3], Vec<usize>) {
    let shape = x.layout().shape().to_vec();
    let (inputs, rows) = match shape.split_last() {
        Some((&inputs, leading)) => (inputs, leading.iter().product()),
        None => (1, 1),
    };
    let [w_inputs, outputs] = dims::<2>(w);
    assert_eq!(
        w_inputs, inputs,
        "fused dense: input width and weight rows differ"
    );
    let mut out_shape = shape;
    if let Some(last) = out_shape.last_mut() {
        *last = outputs;
    }
    ([rows, inputs, outputs], out_shape)
}

/// The pre-activations of a per-frame layer, its shape `[rows, inputs,
/// outputs]` and the output's tensor shape.
fn dense_pre(
    x: &FlexTensor,
    w: &FlexTensor,
    bias: Option<&FlexTensor>,
) -> (Vec<f32>, [usize; 3], Vec<usize>) {
    let (dims, out_shape) = dense_shape(x, w);
    (
        kernels::dense_forward(values(x), values(w), bias.map(values), dims),
        dims,
        out_shape,
    )
}

/// act(x · w + bias) for inference, the epilogue fused into each task.
fn dense_inference(
    x: FlexTensor,
    w: FlexTensor,
    bias: Option<FlexTensor>,
    activation: Activation,
) -> FlexTensor {
    let (x, w, b) = (f32_tensor(x), f32_tensor(w), bias.map(f32_tensor));
    let (dims, shape) = dense_shape(&x, &w);
    let y = kernels::dense_forward_activated(
        values(&x),
        values(&w),
        b.as_ref().map(values),
        dims,
        activation,
    );
    flex(y, shape)
}

impl FusedBackend for Flex {
    fn fused_conv7(
        x: FlexTensor,
        weight: FlexTensor,
        bias: FlexTensor,
        activation: Activation,
    ) -> FlexTensor {
        let (x, w, b) = (f32_tensor(x), f32_tensor(weight), f32_tensor(bias));
        let s = conv_shape(&x, &w);
        let y = winograd::conv_forward_activated(values(&x), values(&w), values(&b), s, activation);
        flex(y, vec![s.batch, s.frames, s.outputs])
    }

    fn fused_dense(
        x: FlexTensor,
        weight: FlexTensor,
        bias: FlexTensor,
        activation: Activation,
    ) -> FlexTensor {
        dense_inference(x, weight, Some(bias), activation)
    }

    fn fused_dense_no_bias(
        x: FlexTensor,
        weight: FlexTensor,
        activation: Activation,
    ) -> FlexTensor {
        dense_inference(x, weight, None, activation)
    }
}

/// Hands each parent that asked for a gradient (`Some` in `parents`) its
/// gradient, in the parents' order.
fn register<const N: usize>(
    grads: &mut Gradients,
    parents: [Option<NodeId>; N],
    computed: [Option<FlexTensor>; N],
) {
    for (node, grad) in parents.into_iter().zip(computed) {
        if let (Some(node), Some(grad)) = (node, grad) {
            grads.register::<Flex>(node, grad);
        }
    }
}

#[derive(Debug)]
struct ConvBackward;

impl Backward<Flex, 3> for ConvBackward {
    /// Input, weights, pre-activations, shape, activation.
    type State = (FlexTensor, FlexTensor, FlexTensor, ConvShape, Activation);

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _: &mut Checkpointer) {
        let parents = ops.parents.map(|p| p.map(|node| node.id));
        let grad = f32_tensor(grads.consume::<Flex>(&ops.node));
        let (x, w, z, s, act) = ops.state;
        let (gx, gw, gb) = kernels::conv_backward(
            values(&grad),
            values(&x),
            values(&w),
            values(&z),
            act,
            s,
            parents[0].is_some(),
        );
        register(
            grads,
            parents,
            [
                gx.map(|gx| flex(gx, vec![s.batch, s.frames, s.inputs])),
                Some(flex(gw, vec![s.outputs, s.inputs, kernels::KERNEL])),
                Some(flex(gb, vec![s.outputs])),
            ],
        );
    }
}

/// A per-frame layer's backward: its parents are the input, the weights
/// and, where `N` is 3, the bias.
#[derive(Debug)]
struct DenseBackward<const N: usize>;

/// Input, weights, pre-activations, `[rows, inputs, outputs]`, the input's
/// shape, activation.
type DenseState = (
    FlexTensor,
    FlexTensor,
    FlexTensor,
    [usize; 3],
    Vec<usize>,
    Activation,
);

impl<const N: usize> Backward<Flex, N> for DenseBackward<N> {
    type State = DenseState;

    fn backward(self, ops: Ops<Self::State, N>, grads: &mut Gradients, _: &mut Checkpointer) {
        let parents = ops.parents.map(|p| p.map(|node| node.id));
        let grad = f32_tensor(grads.consume::<Flex>(&ops.node));
        let (x, w, z, dims, x_shape, act) = ops.state;
        let (gx, gw, gb) = kernels::dense_backward(
            values(&grad),
            values(&x),
            values(&w),
            values(&z),
            act,
            dims,
            parents[0].is_some(),
        );
        let mut computed = [
            gx.map(|gx| flex(gx, x_shape)),
            Some(flex(gw, vec![dims[1], dims[2]])),
            Some(flex(gb, vec![dims[2]])),
        ];
        // Without a bias (N = 2) the third has no parent to go to.
        register(grads, parents, std::array::from_fn(|i| computed[i].take()));
    }
}

/// A tracked per-frame layer's output, and what its backward pass keeps.
fn dense_tracked(
    x: FlexTensor,
    w: FlexTensor,
    bias: Option<FlexTensor>,
    activation: Activation,
) -> (DenseState, FlexTensor) {
    let (x, w, bias) = (f32_tensor(x), f32_tensor(w), bias.map(f32_tensor));
    let (z, dims, shape) = dense_pre(&x, &w, bias.as_ref());
    let (y, z) = kernels::activate_keeping(z, activation);
    let x_shape = x.layout().shape().to_vec();
    let z = flex(z, shape.clone());
    ((x, w, z, dims, x_shape, activation), flex(y, shape))
}

type AdTensor<C> = FloatTensor<Autodiff<Flex, C>>;

/// A fused layer's backward, put on the autodiff graph with its layer.
trait OnGraph<const N: usize>: Backward<Flex, N> {
    /// The layer on the graph: `tracked` computes its output and what this
    /// backward keeps where a parent needs a gradient, `untracked` the output
    /// alone where none does (the inputs' graph nodes are taken before their
    /// values, as burn requires).
    fn on_graph<C: CheckpointStrategy>(
        self,
        inputs: [AdTensor<C>; N],
        tracked: impl FnOnce([FlexTensor; N]) -> (Self::State, FlexTensor),
        untracked: impl FnOnce([FlexTensor; N]) -> FlexTensor,
    ) -> AdTensor<C> {
        let nodes = inputs.each_ref().map(|t| t.node());
        let inputs = inputs.map(|t| t.into_primitive());
        match self.prepare::<C>(nodes).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let (state, y) = tracked(inputs);
                prep.finish(state, y)
            }
            OpsKind::UnTracked(prep) => prep.finish(untracked(inputs)),
        }
    }
}

impl<B: Backward<Flex, N>, const N: usize> OnGraph<N> for B {}

impl<C: CheckpointStrategy> FusedBackend for Autodiff<Flex, C> {
    fn fused_conv7(
        x: AdTensor<C>,
        weight: AdTensor<C>,
        bias: AdTensor<C>,
        activation: Activation,
    ) -> AdTensor<C> {
        ConvBackward.on_graph::<C>(
            [x, weight, bias],
            |[x, w, b]| {
                let (x, w, b) = (f32_tensor(x), f32_tensor(w), f32_tensor(b));
                let (z, s) = conv_pre(&x, &w, &b);
                let (y, z) = kernels::activate_keeping(z, activation);
                let shape = vec![s.batch, s.frames, s.outputs];
                let z = flex(z, shape.clone());
                ((x, w, z, s, activation), flex(y, shape))
            },
            |[x, w, b]| Flex::fused_conv7(x, w, b, activation),
        )
    }

    fn fused_dense(
        x: AdTensor<C>,
        weight: AdTensor<C>,
        bias: AdTensor<C>,
        activation: Activation,
    ) -> AdTensor<C> {
        DenseBackward::<3>.on_graph::<C>(
            [x, weight, bias],
            |[x, w, b]| dense_tracked(x, w, Some(b), activation),
            |[x, w, b]| Flex::fused_dense(x, w, b, activation),
        )
    }

    fn fused_dense_no_bias(
        x: AdTensor<C>,
        weight: AdTensor<C>,
        activation: Activation,
    ) -> AdTensor<C> {
        DenseBackward::<2>.on_graph::<C>(
            [x, weight],
            |[x, w]| dense_tracked(x, w, None, activation),
            |[x, w]| Flex::fused_dense_no_bias(x, w, activation),
        )
    }
}

#[cfg(test)]
mod tests;
