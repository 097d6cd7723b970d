//! The arithmetic of the fused layers on plain f32 slices, row-major, channels
//! last (`[batch, frames, channels]`), so that no layer transposes its input.
//!
//! A kernel-7 convolution with edge-replicated padding is one GEMM: in a
//! channels-last buffer padded by 3 frames each side, the 7 input frames a
//! kernel sees are 7·C consecutive floats, so the im2col matrix is the padded
//! buffer itself read with a row stride of C (rows overlap; nothing is copied).
//! The sequences of a batch are laid end to end, so that the whole batch is one
//! GEMM; the few output rows that straddle two sequences are discarded, which
//! costs 6 rows in T + 6 (2.4 % at 240 frames) and buys one large, well
//! parallelised product instead of 64 small ones.

use rayon::prelude::*;

use super::microkernel::{self, PackedRhs};
use super::simd;

pub const KERNEL: usize = 7;
const HALF: usize = KERNEL / 2;

/// Rows per parallel work item of the element-wise passes.
const ROWS_PER_TASK: usize = 256;

/// The number of values of a buffer of shape `dims`; panics, naming `what`,
/// where that count does not fit a `usize` (every size the kernels compute
/// from a checked shape then fits too).
#[track_caller]
fn elements(what: &str, dims: &[usize]) -> usize {
    dims.iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .unwrap_or_else(|| panic!("{what}: a buffer of shape {dims:?} overflows usize"))
}

/// Panics, naming `what` and the buffer, unless `values` holds exactly the
/// values of shape `dims`: every safe entry below checks its slices so, since
/// the GEMMs read them through raw pointers.
#[track_caller]
fn check_len(what: &str, name: &str, values: &[f32], dims: &[usize]) {
    let want = elements(what, dims);
    assert!(
        values.len() == want,
        "{what}: {name} holds {} values, its shape {dims:?} needs {want}",
        values.len()
    );
}

/// The most negative argument of exp: below it ELU is -1 and softplus 0 to f32
/// precision, and the values and gradients stay normal floats (subnormals are
/// many times slower). underfoot-models' generic `elu` and `softplus` use it too.
const EXP_FLOOR: f32 = -30.0;

/// What follows a fused layer's GEMM and bias.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    Identity,
    /// ELU (alpha 1): max(z, 0) + exp(clamp(z, -30, 0)) - 1.
    Elu,
    /// Softplus, ln(1 + e^z): max(z, 0) + ln(1 + e^-min(|z|, 30)).
    Softplus,
}

impl Activation {
    #[inline(always)]
    pub(super) fn apply(self, z: f32) -> f32 {
        match self {
            Activation::Identity => z,
            Activation::Elu => z.max(0.0) + exp(z.clamp(EXP_FLOOR, 0.0)) - 1.0,
            Activation::Softplus => z.max(0.0) + ln_1p_unit(exp(-z.abs().min(-EXP_FLOOR))),
        }
    }

    /// The derivative at the pre-activation `z`, as autodiff differentiates
    /// the generic formulas (a clamped argument has gradient 0).
    #[inline(always)]
    fn derivative(self, z: f32) -> f32 {
        match self {
            Activation::Identity => 1.0,
            Activation::Elu => {
                if z > 0.0 {
                    1.0
                } else if z >= EXP_FLOOR {
                    exp(z)
                } else {
                    0.0
                }
            }
            Activation::Softplus => {
                let e = exp(-z.abs());
                let tail = if z.abs() < -EXP_FLOOR {
                    e / (1.0 + e)
                } else {
                    0.0
                };
                if z > 0.0 { 1.0 - tail } else { tail }
            }
        }
    }
}

/// e^x for x in [-87, 88], within 2 ulp: Cody-Waite reduction by ln 2 and
/// Cephes' degree-6 polynomial, written without branches so that the
/// element-wise loops vectorise (libm's expf is a call per element).
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    const ROUND: f32 = 12_582_912.0; // 1.5 x 2^23: adding it rounds to an integer
    let x = x.clamp(-87.0, 88.0);
    let shifted = x * LOG2E + ROUND;
    let n = shifted - ROUND;
    // n as an integer, read from the rounded sum's mantissa (integer ops
    // vectorise where a float-to-int cast saturates element by element).
    let n_int = shifted.to_bits() as i32 - ROUND.to_bits() as i32;
    let r = x - n * LN2_HI - n * LN2_LO;
    let p = ((((1.987_569_1e-4 * r + 1.398_199_9e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r
        + 1.666_666_5e-1)
        * r
        + 0.5;
    let e = p * r * r + r + 1.0;
    e * f32::from_bits(((n_int + 127) as u32) << 23)
}

/// ln(1 + u) for u in [0, 1], within 2 ulp of libm's `ln_1p`, branch-free so
/// that softplus vectorises (libm's is a call per element): Cephes' logf
/// polynomial on 1 + u halved above √2, plus the rounding of 1 + u divided by
/// it (which keeps small u exact: 1 + u rounds to 1 below 6e-8).
#[inline(always)]
pub fn ln_1p_unit(u: f32) -> f32 {
    let y = 1.0 + u;
    let rounding = (u - (y - 1.0)) / y;
    let high = y > std::f32::consts::SQRT_2;
    let x = if high { 0.5 * y } else { y } - 1.0;
    let e = if high { std::f32::consts::LN_2 } else { 0.0 };
    const P: [f32; 9] = [
        7.037_683_6e-2,
        -1.151_461e-1,
        1.167_699_9e-1,
        -1.242_014_1e-1,
        1.424_932_3e-1,
        -1.666_805_8e-1,
        2.000_071_5e-1,
        -2.499_999_4e-1,
        3.333_333e-1,
    ];
    let p = P[1..].iter().fold(P[0], |p, &c| p * x + c);
    let z = x * x;
    x + (x * z * p - 0.5 * z) + e + rounding
}

/// Who runs a product's threads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Threads {
    /// gemm's own, over rayon, for products of a million multiply-adds or more.
    BySize,
    /// The calling thread only, for callers that are parallel tasks themselves.
    Caller,
}

/// dst = lhs · rhs, matrices given by pointer and strides in elements; gemm
/// picks AVX-512, AVX2 or SSE kernels at run time.
///
/// # Safety
/// Every element the strides address must lie inside its buffer, and `dst`
/// must not overlap the inputs.
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn matmul(
    threads: Threads,
    [m, n, k]: [usize; 3],
    dst: *mut f32,
    dst_rs: usize,
    lhs: *const f32,
    [lhs_rs, lhs_cs]: [usize; 2],
    rhs: *const f32,
    [rhs_rs, rhs_cs]: [usize; 2],
) {
    let parallelism = if threads == Threads::BySize && m * n * k >= 1 << 20 {
        gemm::Parallelism::Rayon(0)
    } else {
        gemm::Parallelism::None
    };
    // SAFETY: forwarded from the caller.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst,
            1,
            dst_rs as isize,
            false,
            lhs,
            lhs_cs as isize,
            lhs_rs as isize,
            rhs,
            rhs_cs as isize,
            rhs_rs as isize,
            0.0,
            1.0,
            false,
            false,
            false,
            parallelism,
        );
    }
}

/// A fresh `rows x cols` product written by `matmul` into uninitialised
/// memory: zeroing buffers that a GEMM overwrites cost 4 % of a training step.
///
/// # Safety
/// As for `matmul`; the product must write all `rows x cols` values.
unsafe fn product(
    [rows, cols, k]: [usize; 3],
    lhs: *const f32,
    lhs_strides: [usize; 2],
    rhs: *const f32,
    rhs_strides: [usize; 2],
) -> Vec<f32> {
    let mut out = Vec::with_capacity(rows * cols);
    // SAFETY: the capacity holds rows x cols values, which the product writes
    // (dst row stride cols, read_dst false) before the length covers them.
    unsafe {
        matmul(
            Threads::BySize,
            [rows, cols, k],
            out.as_mut_ptr(),
            cols,
            lhs,
            lhs_strides,
            rhs,
            rhs_strides,
        );
        out.set_len(rows * cols);
    }
    out
}

/// A fresh vector of `len` values, written chunk by chunk in parallel by
/// `fill` without being zeroed first.
///
/// # Safety
/// `fill(i, chunk)` must write every value of `chunk` (chunk `i`, `chunk`
/// values long but the last): the vector's length covers them unread.
unsafe fn written(
    len: usize,
    chunk: usize,
    fill: impl Fn(usize, &mut [std::mem::MaybeUninit<f32>]) + Sync + Send,
) -> Vec<f32> {
    let mut out = Vec::with_capacity(len);
    out.spare_capacity_mut()[..len]
        .par_chunks_mut(chunk)
        .enumerate()
        .for_each(|(i, c)| fill(i, c));
    // SAFETY: every chunk of the first `len` values was written by `fill`
    // (the caller's contract), and `len` is within the capacity.
    unsafe { out.set_len(len) };
    out
}

/// The shape of a fused convolution: `batch` sequences of `frames` frames,
/// `inputs` channels in, `outputs` out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConvShape {
    pub batch: usize,
    pub frames: usize,
    pub inputs: usize,
    pub outputs: usize,
}

impl ConvShape {
    /// Panics, naming `what`, unless `x` is `[batch, frames, inputs]`, `w`
    /// `[outputs, inputs, 7]` and `bias` `[outputs]`, and the padded working
    /// buffers (`[batch, frames + 12, max(inputs, outputs)]`) have a size.
    #[track_caller]
    pub(crate) fn check(self, what: &str, x: &[f32], w: &[f32], bias: &[f32]) {
        let ConvShape {
            batch,
            frames,
            inputs,
            outputs,
        } = self;
        check_len(what, "the input", x, &[batch, frames, inputs]);
        check_len(what, "the weights", w, &[outputs, inputs, KERNEL]);
        check_len(what, "the bias", bias, &[outputs]);
        let padded = frames.saturating_add(4 * HALF);
        elements(what, &[batch, padded, inputs.max(outputs)]);
    }
}

/// Copies `x` (`[batch, frames, channels]`) into blocks of `stride` rows, one
/// per sequence: 3 edge copies of the first frame, the frames, 3 of the last,
/// then zero rows up to `stride`.
fn pad_edges(x: &[f32], batch: usize, frames: usize, channels: usize, stride: usize) -> Vec<f32> {
    let mut padded = vec![0.0f32; batch * stride * channels];
    padded
        .par_chunks_mut(stride * channels)
        .zip(x.par_chunks(frames * channels))
        .for_each(|(block, seq)| {
            let (first, last) = (&seq[..channels], &seq[(frames - 1) * channels..]);
            for row in 0..HALF {
                block[row * channels..(row + 1) * channels].copy_from_slice(first);
                let tail = (HALF + frames + row) * channels;
                block[tail..tail + channels].copy_from_slice(last);
            }
            block[HALF * channels..(HALF + frames) * channels].copy_from_slice(seq);
        });
    padded
}

/// Weights `[outputs, inputs, 7]` as the GEMM's right-hand side
/// `[7 · inputs, outputs]`, row `k · inputs + c`.
fn forward_weights(w: &[f32], s: ConvShape) -> Vec<f32> {
    let (c_in, c_out) = (s.inputs, s.outputs);
    let mut r = vec![0.0f32; KERNEL * c_in * c_out];
    for o in 0..c_out {
        for c in 0..c_in {
            for k in 0..KERNEL {
                r[(k * c_in + c) * c_out + o] = w[(o * c_in + c) * KERNEL + k];
            }
        }
    }
    r
}

/// Weights `[outputs, inputs, 7]` as the right-hand side of the input
/// gradient `[7 · outputs, inputs]`: row `j · outputs + o` holds tap 6 − j.
fn backward_weights(w: &[f32], s: ConvShape) -> Vec<f32> {
    let (c_in, c_out) = (s.inputs, s.outputs);
    let mut r = vec![0.0f32; KERNEL * c_out * c_in];
    for o in 0..c_out {
        for c in 0..c_in {
            for j in 0..KERNEL {
                r[(j * c_out + o) * c_in + c] = w[(o * c_in + c) * KERNEL + (KERNEL - 1 - j)];
            }
        }
    }
    r
}

/// The pre-activations `[batch, frames, outputs]` of an edge-padded kernel-7
/// convolution of `x` (`[batch, frames, inputs]`) with weights `[outputs,
/// inputs, 7]` and `bias` (`[outputs]`). Panics unless the slices have these
/// shapes.
pub fn conv_forward(x: &[f32], w: &[f32], bias: &[f32], s: ConvShape) -> Vec<f32> {
    s.check("conv_forward", x, w, bias);
    let (t, c_in, c_out) = (s.frames, s.inputs, s.outputs);
    if s.batch * t == 0 {
        return Vec::new();
    }
    let stride = t + 2 * HALF;
    let padded = pad_edges(x, s.batch, t, c_in, stride);
    let weights = forward_weights(w, s);
    let rows = s.batch * stride - 2 * HALF;
    // SAFETY: row r < rows reads padded[r·C .. r·C + 7C] ≤ batch·stride·C;
    // the weights are 7C x O (the shape was checked, so no size overflows).
    // The last block of q is t rows long.
    let q = unsafe {
        product(
            [rows, c_out, KERNEL * c_in],
            padded.as_ptr(),
            [c_in, 1],
            weights.as_ptr(),
            [c_out, 1],
        )
    };
    let mut z = vec![0.0f32; s.batch * t * c_out];
    z.par_chunks_mut(t * c_out)
        .zip(q.par_chunks(stride * c_out))
        .for_each(|(seq, block)| {
            for (row, src) in seq.chunks_exact_mut(c_out).zip(block.chunks_exact(c_out)) {
                for ((v, &q), &b) in row.iter_mut().zip(src).zip(bias) {
                    *v = q + b;
                }
            }
        });
    z
}

/// The activated outputs of pre-activations `z`, with `z` itself (the
/// backward pass needs it): one pass over the values.
pub fn activate_keeping(z: Vec<f32>, act: Activation) -> (Vec<f32>, Vec<f32>) {
    let mut y = Vec::new();
    match act {
        Activation::Identity => y.clone_from(&z),
        Activation::Elu => map_into(&mut y, &z, elu),
        Activation::Softplus => map_into(&mut y, &z, softplus),
    }
    (y, z)
}

fn map_into(y: &mut Vec<f32>, z: &[f32], f: impl Fn(f32) -> f32 + Sync + Send) {
    const CHUNK: usize = ROWS_PER_TASK * 64;
    // SAFETY: chunk i is y's values i·CHUNK.., and z from i·CHUNK on is at
    // least as long (both are z.len() values), so the zip writes all of it.
    *y = unsafe {
        written(z.len(), CHUNK, |i, out| {
            let z = &z[i * CHUNK..];
            for (o, &z) in out.iter_mut().zip(z) {
                o.write(f(z));
            }
        })
    };
}

/// Runs `f` over `values` in parallel chunks, with the activation's branch
/// taken once per chunk so that each loop is straight-line and vectorises.
#[cfg(test)]
fn per_element(values: &mut [f32], f: impl Fn(f32) -> f32 + Sync) {
    values
        .par_chunks_mut(ROWS_PER_TASK * 64)
        .for_each(|chunk| chunk.iter_mut().for_each(|v| *v = f(*v)));
}

#[inline(always)]
fn elu(z: f32) -> f32 {
    Activation::Elu.apply(z)
}

#[inline(always)]
fn softplus(z: f32) -> f32 {
    Activation::Softplus.apply(z)
}

/// act(z) in place (the tests' reference for the fused epilogues).
#[cfg(test)]
pub fn activate_in_place(z: &mut [f32], act: Activation) {
    match act {
        Activation::Identity => {}
        Activation::Elu => per_element(z, elu),
        Activation::Softplus => per_element(z, softplus),
    }
}

/// The gradient at the pre-activations, g · act'(z), with its column sums
/// (the bias gradient), for `width` columns.
fn pre_activation_gradient(
    grad: &[f32],
    z: &[f32],
    act: Activation,
    width: usize,
) -> (Vec<f32>, Vec<f32>) {
    let mut gz = vec![0.0f32; grad.len()];
    let sums = gz
        .par_chunks_mut(ROWS_PER_TASK * width)
        .zip(grad.par_chunks(ROWS_PER_TASK * width))
        .zip(z.par_chunks(ROWS_PER_TASK * width))
        .map(|((out, g), z)| {
            let mut sum = vec![0.0f32; width];
            for ((out, g), z) in out
                .chunks_exact_mut(width)
                .zip(g.chunks_exact(width))
                .zip(z.chunks_exact(width))
            {
                match act {
                    Activation::Identity => row_gradient(out, g, z, &mut sum, |_| 1.0),
                    Activation::Elu => {
                        row_gradient(out, g, z, &mut sum, |z| Activation::Elu.derivative(z))
                    }
                    Activation::Softplus => {
                        row_gradient(out, g, z, &mut sum, |z| Activation::Softplus.derivative(z))
                    }
                }
            }
            sum
        })
        .reduce(
            || vec![0.0f32; width],
            |mut a, b| {
                a.iter_mut().zip(b).for_each(|(a, b)| *a += b);
                a
            },
        );
    (gz, sums)
}

#[inline(always)]
fn row_gradient(out: &mut [f32], g: &[f32], z: &[f32], sum: &mut [f32], d: impl Fn(f32) -> f32) {
    for (((o, &g), &z), s) in out.iter_mut().zip(g).zip(z).zip(sum.iter_mut()) {
        *o = g * d(z);
        *s += *o;
    }
}

/// The gradients of a fused convolution: of its input `[batch, frames,
/// inputs]`, its weights `[outputs, inputs, 7]` and its bias `[outputs]`, from
/// the gradient `grad` of its activated output, its input `x`, its weights and
/// its pre-activations `z`. Panics unless the slices have these shapes
/// (`grad` and `z` `[batch, frames, outputs]`).
pub fn conv_backward(
    grad: &[f32],
    x: &[f32],
    w: &[f32],
    z: &[f32],
    act: Activation,
    s: ConvShape,
    need_x: bool,
) -> (Option<Vec<f32>>, Vec<f32>, Vec<f32>) {
    const WHAT: &str = "conv_backward";
    let (t, c_in, c_out) = (s.frames, s.inputs, s.outputs);
    check_len(WHAT, "the gradient", grad, &[s.batch, t, c_out]);
    check_len(WHAT, "the pre-activations", z, &[s.batch, t, c_out]);
    check_len(WHAT, "the input", x, &[s.batch, t, c_in]);
    check_len(WHAT, "the weights", w, &[c_out, c_in, KERNEL]);
    elements(
        WHAT,
        &[s.batch, t.saturating_add(4 * HALF), c_in.max(c_out)],
    );
    if s.batch * t == 0 {
        let grad_x = need_x.then(Vec::new);
        return (grad_x, vec![0.0; w.len()], vec![0.0; c_out]);
    }
    let (gz, grad_bias) = pre_activation_gradient(grad, z, act, c_out);
    // Blocks of t + 12 rows: the gradient sits 6 rows in, between zero rows,
    // so that the input gradient (a full convolution with the flipped kernel)
    // and the weight gradient are each one GEMM over the whole batch.
    let stride = t + 4 * HALF;
    let mut zg = vec![0.0f32; s.batch * stride * c_out];
    zg.par_chunks_mut(stride * c_out)
        .zip(gz.par_chunks(t * c_out))
        .for_each(|(block, seq)| {
            block[2 * HALF * c_out..(2 * HALF + t) * c_out].copy_from_slice(seq);
        });

    // The padded input in the same blocks: row b·stride + t' is padded frame t'.
    let padded = pad_edges(x, s.batch, t, c_in, stride);
    let rows = s.batch * stride - 4 * HALF;
    let mut grad_wr = vec![0.0f32; KERNEL * c_in * c_out];
    // SAFETY: lhs element (i, r) = padded[r·C + i], r < rows, i < 7C, stays
    // below batch·stride·C; rhs row r is zg's row r + 6 < batch·stride.
    unsafe {
        matmul(
            Threads::BySize,
            [KERNEL * c_in, c_out, rows],
            grad_wr.as_mut_ptr(),
            c_out,
            padded.as_ptr(),
            [1, c_in],
            zg.as_ptr().add(2 * HALF * c_out),
            [c_out, 1],
        );
    }
    let mut grad_w = vec![0.0f32; w.len()];
    for o in 0..c_out {
        for c in 0..c_in {
            for k in 0..KERNEL {
                grad_w[(o * c_in + c) * KERNEL + k] = grad_wr[(k * c_in + c) * c_out + o];
            }
        }
    }

    if !need_x {
        return (None, grad_w, grad_bias);
    }
    // d padded[s'] = Σ_j zg[s' + j] · W_{6-j}ᵀ for s' < t + 6 in each block.
    let flipped = backward_weights(w, s);
    let rows = s.batch * stride - 2 * HALF;
    // SAFETY: row r < rows reads zg[r·O .. r·O + 7O] ≤ batch·stride·O. The
    // last block is t + 6 rows long.
    let grad_padded = unsafe {
        product(
            [rows, c_in, KERNEL * c_out],
            zg.as_ptr(),
            [c_out, 1],
            flipped.as_ptr(),
            [c_in, 1],
        )
    };
    // The edge padding's gradient folds onto the first and last frames.
    let mut grad_x = vec![0.0f32; x.len()];
    grad_x
        .par_chunks_mut(t * c_in)
        .zip(grad_padded.par_chunks(stride * c_in))
        .for_each(|(seq, block)| {
            seq.copy_from_slice(&block[HALF * c_in..(HALF + t) * c_in]);
            for row in 0..HALF {
                let head = &block[row * c_in..(row + 1) * c_in];
                seq[..c_in].iter_mut().zip(head).for_each(|(a, b)| *a += b);
                let tail = (HALF + t + row) * c_in;
                let tail = &block[tail..tail + c_in];
                let last = (t - 1) * c_in;
                seq[last..last + c_in]
                    .iter_mut()
                    .zip(tail)
                    .for_each(|(a, b)| *a += b);
            }
        });
    (Some(grad_x), grad_w, grad_bias)
}

/// The pre-activations `[rows, outputs]` of a per-frame layer: x (`[rows,
/// inputs]`) · w (`[inputs, outputs]`, burn's `Linear` layout) + bias
/// (`[outputs]`). Panics unless the slices have these shapes.
pub fn dense_forward(
    x: &[f32],
    w: &[f32],
    bias: Option<&[f32]>,
    [rows, inputs, outputs]: [usize; 3],
) -> Vec<f32> {
    check_dense("dense_forward", x, w, bias, [rows, inputs, outputs]);
    // SAFETY: x is rows x inputs, w inputs x outputs (checked just above),
    // and the product writes all rows x outputs values (zeros where inputs
    // is 0).
    let mut z = unsafe {
        product(
            [rows, outputs, inputs],
            x.as_ptr(),
            [inputs, 1],
            w.as_ptr(),
            [outputs, 1],
        )
    };
    if let Some(bias) = bias {
        z.par_chunks_mut(ROWS_PER_TASK * outputs).for_each(|chunk| {
            for row in chunk.chunks_exact_mut(outputs) {
                row.iter_mut().zip(bias).for_each(|(v, b)| *v += b);
            }
        });
    }
    z
}

/// Panics, naming `what`, unless x is `[rows, inputs]`, w `[inputs,
/// outputs]`, the bias (if any) `[outputs]` and the output `[rows, outputs]`
/// has a size.
#[track_caller]
fn check_dense(
    what: &str,
    x: &[f32],
    w: &[f32],
    bias: Option<&[f32]>,
    [rows, inputs, outputs]: [usize; 3],
) {
    check_len(what, "the input", x, &[rows, inputs]);
    check_len(what, "the weights", w, &[inputs, outputs]);
    if let Some(bias) = bias {
        check_len(what, "the bias", bias, &[outputs]);
    }
    elements(what, &[rows, outputs]);
}

/// Rows per task of the inference per-frame layers: x's rows (256 KB at 256
/// inputs) and the product's stay in L2 between the GEMM and the epilogue.
const DENSE_ROWS_PER_TASK: usize = 240;

/// act(x · w + bias) for inference: tasks of `DENSE_ROWS_PER_TASK` rows, each
/// a serial GEMM with the bias and activation applied while the rows are
/// still in cache. Per core a serial GEMM of this size ran at 156 GFLOP/s
/// here, where gemm's own threading over the whole product reached 111.
/// Panics unless the slices have the shapes `dense_forward` takes.
pub fn dense_forward_activated(
    x: &[f32],
    w: &[f32],
    bias: Option<&[f32]>,
    [rows, inputs, outputs]: [usize; 3],
    act: Activation,
) -> Vec<f32> {
    dense_with(
        x,
        w,
        bias,
        [rows, inputs, outputs],
        act,
        microkernel::available(),
    )
}

/// `dense_forward_activated` through the micro-kernel or through gemm.
fn dense_with(
    x: &[f32],
    w: &[f32],
    bias: Option<&[f32]>,
    [rows, inputs, outputs]: [usize; 3],
    act: Activation,
    packed: bool,
) -> Vec<f32> {
    check_dense(
        "dense_forward_activated",
        x,
        w,
        bias,
        [rows, inputs, outputs],
    );
    if rows * outputs == 0 {
        return Vec::new();
    }
    // Without AVX-512 the micro-kernel would write nothing: gemm then.
    let packed = (packed && microkernel::available()).then(|| {
        PackedRhs::new(1, [inputs, outputs], |o, column| {
            for (r, v) in column.iter_mut().enumerate() {
                *v = w[r * outputs + o];
            }
        })
    });
    let mut z = Vec::with_capacity(rows * outputs);
    z.spare_capacity_mut()[..rows * outputs]
        .par_chunks_mut(DENSE_ROWS_PER_TASK * outputs)
        .enumerate()
        .for_each(|(i, chunk)| {
            let n = chunk.len() / outputs;
            let first = i * DENSE_ROWS_PER_TASK;
            let (dst, lhs) = (
                chunk.as_mut_ptr().cast::<f32>(),
                x[first * inputs..].as_ptr(),
            );
            // SAFETY: x's rows first..first + n are n x inputs, w is inputs x
            // outputs (both checked above), and the chunk n x outputs, which
            // the product writes whole: gemm (zeros where inputs is 0), or the
            // micro-kernel, taken only where it runs (it panics elsewhere).
            let chunk = unsafe {
                match &packed {
                    Some(rhs) => microkernel::gemm(n, lhs, inputs, rhs, 0, dst, outputs),
                    None => matmul(
                        Threads::Caller,
                        [n, outputs, inputs],
                        dst,
                        outputs,
                        lhs,
                        [inputs, 1],
                        w.as_ptr(),
                        [outputs, 1],
                    ),
                }
                &mut *(std::ptr::from_mut(chunk) as *mut [f32])
            };
            simd::widest(
                #[inline(always)]
                || epilogue(chunk, bias, outputs, act),
            );
        });
    // SAFETY: every chunk of the first rows x outputs values was written.
    unsafe { z.set_len(rows * outputs) };
    z
}

/// act(z + bias) in place, row by row, the activation's branch taken once.
#[inline(always)]
fn epilogue(z: &mut [f32], bias: Option<&[f32]>, width: usize, act: Activation) {
    #[inline(always)]
    fn each(z: &mut [f32], bias: Option<&[f32]>, width: usize, f: impl Fn(f32) -> f32) {
        match bias {
            Some(bias) => {
                for row in z.chunks_exact_mut(width) {
                    row.iter_mut().zip(bias).for_each(|(v, b)| *v = f(*v + b));
                }
            }
            None => z.iter_mut().for_each(|v| *v = f(*v)),
        }
    }
    match act {
        Activation::Identity => each(z, bias, width, |z| z),
        Activation::Elu => each(z, bias, width, elu),
        Activation::Softplus => each(z, bias, width, softplus),
    }
}

/// The gradients of a per-frame layer: of x (`[rows, inputs]`), w (`[inputs,
/// outputs]`) and the bias (`[outputs]`), from the gradient `grad` of its
/// activated output and its pre-activations `z` (both `[rows, outputs]`).
/// Panics unless the slices have these shapes.
pub fn dense_backward(
    grad: &[f32],
    x: &[f32],
    w: &[f32],
    z: &[f32],
    act: Activation,
    [rows, inputs, outputs]: [usize; 3],
    need_x: bool,
) -> (Option<Vec<f32>>, Vec<f32>, Vec<f32>) {
    const WHAT: &str = "dense_backward";
    check_dense(WHAT, x, w, None, [rows, inputs, outputs]);
    check_len(WHAT, "the gradient", grad, &[rows, outputs]);
    check_len(WHAT, "the pre-activations", z, &[rows, outputs]);
    if rows * outputs == 0 {
        let grad_x = need_x.then(|| vec![0.0; rows * inputs]);
        return (grad_x, vec![0.0; inputs * outputs], vec![0.0; outputs]);
    }
    let (gz, grad_bias) = pre_activation_gradient(grad, z, act, outputs);
    // SAFETY: gz is rows x outputs (grad's length, checked); wᵀ is read as
    // (o, i) = w[i·O + o], w inputs x outputs (checked).
    let grad_x = need_x.then(|| unsafe {
        product(
            [rows, inputs, outputs],
            gz.as_ptr(),
            [outputs, 1],
            w.as_ptr(),
            [1, outputs],
        )
    });
    let mut grad_w = vec![0.0f32; inputs * outputs];
    // SAFETY: xᵀ is read as (i, r) = x[r·I + i], x rows x inputs (checked);
    // gz is rows x outputs.
    unsafe {
        matmul(
            Threads::BySize,
            [inputs, outputs, rows],
            grad_w.as_mut_ptr(),
            outputs,
            x.as_ptr(),
            [1, inputs],
            gz.as_ptr(),
            [outputs, 1],
        );
    }
    (grad_x, grad_w, grad_bias)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The inference per-frame layer (tasks, fused epilogue, either GEMM)
    /// against the training one's pre-activations activated separately.
    #[test]
    fn the_inference_dense_layer_is_the_training_one() {
        // Under Miri, narrow layers whose rows still span two tasks (240 rows).
        let shapes: &[(usize, usize, usize)] = if cfg!(miri) {
            &[(1, 3, 2), (241, 3, 5), (7, 5, 33)]
        } else {
            &[(1, 3, 2), (241, 256, 32), (500, 69, 256), (7, 5, 33)]
        };
        for &(rows, inputs, outputs) in shapes {
            let x = noise(rows * inputs, 1);
            let w = noise(inputs * outputs, 2);
            let bias = noise(outputs, 3);
            for act in [Activation::Identity, Activation::Elu, Activation::Softplus] {
                for b in [Some(bias.as_slice()), None] {
                    let mut want = dense_forward(&x, &w, b, [rows, inputs, outputs]);
                    activate_in_place(&mut want, act);
                    for packed in [microkernel::available(), false] {
                        let got = dense_with(&x, &w, b, [rows, inputs, outputs], act, packed);
                        let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs()));
                        let worst = got
                            .iter()
                            .zip(&want)
                            .fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
                        assert!(
                            got.len() == want.len() && worst <= 1e-6 * scale,
                            "{rows}x{inputs}x{outputs} {act:?} packed {packed}: {worst:e}"
                        );
                    }
                }
            }
        }
    }

    /// Every entry checks its slices against the shape it is given: a short
    /// slice used to be read past its end (the GEMMs take raw pointers).
    #[test]
    #[should_panic(expected = "dense_forward: the input holds 5 values, its shape [2, 3] needs 6")]
    fn dense_forward_refuses_a_short_input() {
        dense_forward(&[0.0; 5], &[0.0; 6], None, [2, 3, 2]);
    }

    #[test]
    #[should_panic(expected = "dense_forward: the bias holds 1 values, its shape [2] needs 2")]
    fn dense_forward_refuses_a_short_bias() {
        dense_forward(&[0.0; 6], &[0.0; 6], Some(&[0.0]), [2, 3, 2]);
    }

    #[test]
    #[should_panic(
        expected = "dense_forward_activated: the weights holds 4 values, its shape [3, 2] needs 6"
    )]
    fn dense_forward_activated_refuses_short_weights() {
        dense_forward_activated(&[0.0; 6], &[0.0; 4], None, [2, 3, 2], Activation::Elu);
    }

    /// The gemm path too (the micro-kernel's is the public entry's where the
    /// CPU has AVX-512).
    #[test]
    #[should_panic(expected = "dense_forward_activated: the input holds 0 values")]
    fn dense_with_gemm_refuses_a_short_input() {
        dense_with(&[], &[0.0; 6], None, [2, 3, 2], Activation::Identity, false);
    }

    #[test]
    #[should_panic(
        expected = "dense_backward: the gradient holds 3 values, its shape [2, 2] needs 4"
    )]
    fn dense_backward_refuses_a_short_gradient() {
        let z = [0.0; 4];
        dense_backward(
            &[0.0; 3],
            &[0.0; 6],
            &[0.0; 6],
            &z,
            Activation::Elu,
            [2, 3, 2],
            true,
        );
    }

    #[test]
    #[should_panic(expected = "dense_backward: the input holds 2 values, its shape [2, 3] needs 6")]
    fn dense_backward_refuses_a_short_input() {
        let g = [0.0; 4];
        dense_backward(
            &g,
            &[0.0; 2],
            &[0.0; 6],
            &g,
            Activation::Identity,
            [2, 3, 2],
            false,
        );
    }

    /// A shape whose sizes overflow is refused, not wrapped into a small
    /// buffer that the GEMM then writes past.
    #[test]
    #[should_panic(expected = "dense_forward: a buffer of shape")]
    fn dense_forward_refuses_a_shape_that_overflows() {
        dense_forward(&[], &[], None, [usize::MAX, 0, 2]);
    }

    /// Zero rows and zero inputs are shapes too: empty, and zeros.
    #[test]
    fn dense_layers_take_empty_shapes() {
        assert!(dense_forward(&[], &[0.0; 6], None, [0, 3, 2]).is_empty());
        assert_eq!(
            dense_forward(&[], &[], Some(&[1.0, 2.0]), [2, 0, 2]),
            [1.0, 2.0, 1.0, 2.0]
        );
        for packed in [microkernel::available(), false] {
            let y = dense_with(&[], &[], None, [3, 0, 2], Activation::Identity, packed);
            assert_eq!(y, [0.0; 6], "packed {packed}");
        }
        let (gx, gw, gb) =
            dense_backward(&[], &[], &[0.0; 6], &[], Activation::Elu, [0, 3, 2], true);
        assert_eq!((gx, gw, gb), (Some(vec![]), vec![0.0; 6], vec![0.0; 2]));
    }

    fn small_conv() -> ConvShape {
        ConvShape {
            batch: 2,
            frames: 3,
            inputs: 2,
            outputs: 2,
        }
    }

    #[test]
    #[should_panic(expected = "conv_forward: the bias holds 1 values, its shape [2] needs 2")]
    fn conv_forward_refuses_a_short_bias() {
        conv_forward(&[0.0; 12], &[0.0; 28], &[0.0], small_conv());
    }

    #[test]
    #[should_panic(
        expected = "conv_backward: the weights holds 27 values, its shape [2, 2, 7] needs 28"
    )]
    fn conv_backward_refuses_short_weights() {
        let g = [0.0; 12];
        conv_backward(
            &g,
            &g,
            &[0.0; 27],
            &g,
            Activation::Identity,
            small_conv(),
            true,
        );
    }

    #[test]
    #[should_panic(expected = "conv_backward: the pre-activations holds 11 values")]
    fn conv_backward_refuses_short_pre_activations() {
        let g = [0.0; 12];
        conv_backward(
            &g,
            &g,
            &[0.0; 28],
            &g[1..],
            Activation::Elu,
            small_conv(),
            false,
        );
    }

    #[test]
    #[cfg_attr(miri, ignore = "a million values: safe code, hours under Miri")]
    fn ln_1p_is_within_two_ulp_of_libm() {
        let mut u = 0.0f32;
        let mut worst = 0u32;
        while u <= 1.0 {
            let (ours, libm) = (ln_1p_unit(u), u.ln_1p());
            worst = worst.max(ours.to_bits().abs_diff(libm.to_bits()));
            // Every float below 1e-6, then steps of about 1e-6 to 1.
            u = if u < 1e-6 {
                f32::from_bits(u.to_bits() + 1)
            } else {
                u + 9.5e-7
            };
        }
        assert!(worst <= 2, "{worst} ulp");
        assert_eq!(ln_1p_unit(1.0), 2.0f32.ln());
    }

    #[test]
    #[cfg_attr(miri, ignore = "a million values: safe code, hours under Miri")]
    fn exp_is_within_two_ulp_of_libm() {
        let mut x = -87.0f32;
        while x < 88.0 {
            let (ours, libm) = (exp(x), x.exp());
            let ulp = (libm.to_bits() as i64 - ours.to_bits() as i64).abs();
            assert!(ulp <= 2, "exp({x}) = {ours}, libm {libm}: {ulp} ulp");
            x += 0.001_37;
        }
        assert_eq!(exp(0.0), 1.0);
    }

    /// A direct, loop-by-loop edge-padded convolution in f64.
    fn direct(x: &[f32], w: &[f32], bias: &[f32], s: ConvShape) -> Vec<f64> {
        let mut z = vec![0.0f64; s.batch * s.frames * s.outputs];
        for b in 0..s.batch {
            for t in 0..s.frames {
                for o in 0..s.outputs {
                    let mut acc = bias[o] as f64;
                    for k in 0..KERNEL {
                        let src = (t + k).saturating_sub(HALF).min(s.frames - 1);
                        for c in 0..s.inputs {
                            acc += x[(b * s.frames + src) * s.inputs + c] as f64
                                * w[(o * s.inputs + c) * KERNEL + k] as f64;
                        }
                    }
                    z[(b * s.frames + t) * s.outputs + o] = acc;
                }
            }
        }
        z
    }

    fn noise(n: usize, seed: u32) -> Vec<f32> {
        let mut state = seed.wrapping_mul(2_654_435_761).max(1);
        (0..n)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 17;
                state ^= state << 5;
                state as f32 / u32::MAX as f32 - 0.5
            })
            .collect()
    }

    #[test]
    fn the_one_gemm_convolution_is_the_direct_one() {
        for (batch, frames) in [(0, 4), (2, 0), (1, 1), (2, 5), (3, 17)] {
            let s = ConvShape {
                batch,
                frames,
                inputs: 5,
                outputs: 4,
            };
            let x = noise(batch * frames * 5, 1);
            let w = noise(4 * 5 * KERNEL, 2);
            let bias = noise(4, 3);
            let ours = conv_forward(&x, &w, &bias, s);
            assert_eq!(ours.len(), batch * frames * 4);
            for (a, b) in ours.iter().zip(direct(&x, &w, &bias, s)) {
                assert!((*a as f64 - b).abs() < 1e-5, "{a} vs {b}");
            }
        }
    }

    #[test]
    fn the_convolution_gradients_are_its_finite_differences() {
        let s = ConvShape {
            batch: 2,
            frames: 4,
            inputs: 3,
            outputs: 2,
        };
        let x = noise(2 * 4 * 3, 4);
        let w = noise(2 * 3 * KERNEL, 5);
        let bias = noise(2, 6);
        let g = noise(2 * 4 * 2, 7);
        // L = Σ g · identity(z): the gradients are linear maps of g.
        let z = conv_forward(&x, &w, &bias, s);
        let (gx, gw, gb) = conv_backward(&g, &x, &w, &z, Activation::Identity, s, true);
        let gx = gx.expect("asked for");
        let loss = |x: &[f32], w: &[f32], bias: &[f32]| -> f64 {
            direct(x, w, bias, s)
                .iter()
                .zip(&g)
                .map(|(z, g)| z * *g as f64)
                .sum()
        };
        let h = 1e-3f32;
        let check = |analytic: &[f32], perturb: &dyn Fn(usize, f32) -> f64| {
            for (i, &a) in analytic.iter().enumerate() {
                let numeric = (perturb(i, h) - perturb(i, -h)) / (2.0 * h as f64);
                assert!((a as f64 - numeric).abs() < 1e-3, "{i}: {a} vs {numeric}");
            }
        };
        check(&gx, &|i, d| {
            let mut x = x.clone();
            x[i] += d;
            loss(&x, &w, &bias)
        });
        check(&gw, &|i, d| {
            let mut w = w.clone();
            w[i] += d;
            loss(&x, &w, &bias)
        });
        check(&gb, &|i, d| {
            let mut b = bias.clone();
            b[i] += d;
            loss(&x, &w, &b)
        });
    }
}
