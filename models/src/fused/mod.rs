//! Ψ's layers fused for the flex backend, as a burn backend extension with its
//! own backward: each temporal convolution (kernel 7, edge-replicated padding,
//! bias, activation) is one GEMM over the whole batch with no im2col copy and
//! no transposes, and each per-frame layer (GEMM, bias, activation; softplus at
//! the head) one GEMM and one element-wise pass. Without autodiff (inference,
//! evaluation, validation) the convolutions take Winograd's F(2, 7) instead
//! (`winograd`), and the products run on an AVX-512 micro-kernel where the CPU
//! has one (`microkernel`). The generic path (burn's `Conv1d`, `pad`, `Linear`
//! and element-wise ops) stays the reference: on any other backend the network
//! takes it, and the tests hold the two equal.

pub mod check;
// The kernels take slices and shapes; the tensors' entries above and below
// check those shapes, and the kernels check them again (they read through
// raw pointers), but they are this crate's business only.
pub(crate) mod kernels;
pub(crate) mod microkernel;
mod simd;
pub(crate) mod winograd;

use burn::backend::autodiff::Autodiff;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Dispatch, DispatchDevice, Flex, backend_extension};
use burn::tensor::{DType, Device, Distribution, Tensor, TensorData};
use burn_flex::FlexTensor;

pub use kernels::Activation;
use kernels::ConvShape;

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
fn dropout_seed(draws: &TensorData) -> Result<u64, crate::ModelError> {
    let values = draws
        .try_to_vec_as::<f64>()
        .map_err(|e| crate::ModelError::Tensor {
            shape: draws.shape().to_vec(),
            what: format!("the seed drawn from the device RNG could not be read: {e}"),
        })?;
    if values.len() != 2 {
        return Err(crate::ModelError::Tensor {
            shape: draws.shape().to_vec(),
            what: format!(
                "the seed takes 2 draws, the device RNG gave {}",
                values.len()
            ),
        });
    }
    Ok(values.iter().fold(0u64, |s, &v| (s << 24) | v as u64))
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

#[derive(Debug)]
struct ConvBackward;

impl Backward<Flex, 3> for ConvBackward {
    /// Input, weights, pre-activations, shape, activation.
    type State = (FlexTensor, FlexTensor, FlexTensor, ConvShape, Activation);

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [node_x, node_w, node_b] = ops.parents;
        let grad = f32_tensor(grads.consume::<Flex>(&ops.node));
        let (x, w, z, s, act) = ops.state;
        let (gx, gw, gb) = kernels::conv_backward(
            values(&grad),
            values(&x),
            values(&w),
            values(&z),
            act,
            s,
            node_x.is_some(),
        );
        if let (Some(node), Some(gx)) = (node_x, gx) {
            grads.register::<Flex>(node.id, flex(gx, vec![s.batch, s.frames, s.inputs]));
        }
        if let Some(node) = node_w {
            grads.register::<Flex>(
                node.id,
                flex(gw, vec![s.outputs, s.inputs, kernels::KERNEL]),
            );
        }
        if let Some(node) = node_b {
            grads.register::<Flex>(node.id, flex(gb, vec![s.outputs]));
        }
    }
}

#[derive(Debug)]
struct DenseBackward;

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

fn dense_gradients(
    state: DenseState,
    grad: FlexTensor,
    need_x: bool,
) -> (Option<FlexTensor>, FlexTensor, FlexTensor) {
    let (x, w, z, dims, x_shape, act) = state;
    let grad = f32_tensor(grad);
    let (gx, gw, gb) = kernels::dense_backward(
        values(&grad),
        values(&x),
        values(&w),
        values(&z),
        act,
        dims,
        need_x,
    );
    (
        gx.map(|gx| flex(gx, x_shape)),
        flex(gw, vec![dims[1], dims[2]]),
        flex(gb, vec![dims[2]]),
    )
}

impl Backward<Flex, 3> for DenseBackward {
    type State = DenseState;

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [node_x, node_w, node_b] = ops.parents;
        let grad = grads.consume::<Flex>(&ops.node);
        let (gx, gw, gb) = dense_gradients(ops.state, grad, node_x.is_some());
        if let (Some(node), Some(gx)) = (node_x, gx) {
            grads.register::<Flex>(node.id, gx);
        }
        if let Some(node) = node_w {
            grads.register::<Flex>(node.id, gw);
        }
        if let Some(node) = node_b {
            grads.register::<Flex>(node.id, gb);
        }
    }
}

#[derive(Debug)]
struct DenseNoBiasBackward;

impl Backward<Flex, 2> for DenseNoBiasBackward {
    type State = DenseState;

    fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [node_x, node_w] = ops.parents;
        let grad = grads.consume::<Flex>(&ops.node);
        let (gx, gw, _) = dense_gradients(ops.state, grad, node_x.is_some());
        if let (Some(node), Some(gx)) = (node_x, gx) {
            grads.register::<Flex>(node.id, gx);
        }
        if let Some(node) = node_w {
            grads.register::<Flex>(node.id, gw);
        }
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

impl<C: CheckpointStrategy> FusedBackend for Autodiff<Flex, C> {
    fn fused_conv7(
        x: AdTensor<C>,
        weight: AdTensor<C>,
        bias: AdTensor<C>,
        activation: Activation,
    ) -> AdTensor<C> {
        let nodes = [x.node(), weight.node(), bias.node()];
        match ConvBackward.prepare::<C>(nodes).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let x = f32_tensor(x.into_primitive());
                let w = f32_tensor(weight.into_primitive());
                let b = f32_tensor(bias.into_primitive());
                let (z, s) = conv_pre(&x, &w, &b);
                let (y, z) = kernels::activate_keeping(z, activation);
                let shape = vec![s.batch, s.frames, s.outputs];
                let z = flex(z, shape.clone());
                prep.finish((x, w, z, s, activation), flex(y, shape))
            }
            OpsKind::UnTracked(prep) => prep.finish(Flex::fused_conv7(
                x.into_primitive(),
                weight.into_primitive(),
                bias.into_primitive(),
                activation,
            )),
        }
    }

    fn fused_dense(
        x: AdTensor<C>,
        weight: AdTensor<C>,
        bias: AdTensor<C>,
        activation: Activation,
    ) -> AdTensor<C> {
        let nodes = [x.node(), weight.node(), bias.node()];
        match DenseBackward.prepare::<C>(nodes).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let (state, y) = dense_tracked(
                    x.into_primitive(),
                    weight.into_primitive(),
                    Some(bias.into_primitive()),
                    activation,
                );
                prep.finish(state, y)
            }
            OpsKind::UnTracked(prep) => prep.finish(Flex::fused_dense(
                x.into_primitive(),
                weight.into_primitive(),
                bias.into_primitive(),
                activation,
            )),
        }
    }

    fn fused_dense_no_bias(
        x: AdTensor<C>,
        weight: AdTensor<C>,
        activation: Activation,
    ) -> AdTensor<C> {
        let nodes = [x.node(), weight.node()];
        match DenseNoBiasBackward
            .prepare::<C>(nodes)
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let (state, y) = dense_tracked(
                    x.into_primitive(),
                    weight.into_primitive(),
                    None,
                    activation,
                );
                prep.finish(state, y)
            }
            OpsKind::UnTracked(prep) => prep.finish(Flex::fused_dense_no_bias(
                x.into_primitive(),
                weight.into_primitive(),
                activation,
            )),
        }
    }
}

#[cfg(test)]
mod tests;
