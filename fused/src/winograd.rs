//! Ψ's kernel-7 convolutions for inference by Winograd's minimal filtering
//! F(2, 7): each tile of 2 output frames is computed from 8 input frames with
//! 8 products per channel pair instead of 14, so the GEMMs, nearly all of Ψ's
//! forward arithmetic, do 4/7 of the direct convolution's multiply-adds. On a
//! CPU already at most of its f32 peak that is the only way left to go faster
//! without giving up f32 accuracy.
//!
//! The transforms come from Toom-Cook interpolation at the points 0, ±1, ±2,
//! ±1/2 and ∞, derived below in f64 from the points themselves: a correlation
//! y = Tᵀ d is the transpose of the linear convolution s = T x = V⁻¹ [(G g) ⊙
//! (X x)], so y = Xᵀ [(G g) ⊙ (V⁻ᵀ d)]. Each row of V⁻ᵀ is scaled to a largest
//! magnitude of 1 and the scale moved into G, which is applied to the weights
//! in f64. Larger tiles (F(3, 7), F(4, 7)) save more but, with 9 or 10 points,
//! put one layer's rounding error at 7e-6 to 3e-5 of its largest output
//! (measured in numpy, f32): too close to or past the 1e-5 that the fused
//! layers are held to. F(2, 7) measured 1.2e-6 to 2.1e-6 per layer.
//!
//! The batch's tiles are cut into tasks of `TILES_PER_TASK`, each transformed,
//! multiplied (8 serial GEMMs) and transformed back in buffers that stay in
//! the core's L2 cache; rayon spreads the tasks over the cores.

use std::cell::RefCell;
use std::mem::MaybeUninit;
use std::sync::OnceLock;

use rayon::prelude::*;

use super::kernels::{Activation, ConvShape, KERNEL, Threads, matmul};
use super::microkernel::{self, PackedRhs};
use super::simd::widest;

/// Output frames per tile.
const OUT: usize = 2;
/// Input frames per tile, and points of the interpolation.
const TILE: usize = OUT + KERNEL - 1;
/// The finite interpolation points; the last is ∞.
const POINTS: [f64; TILE - 1] = [0.0, 1.0, -1.0, 2.0, -2.0, 0.5, -0.5];
/// Tiles per parallel task: 8 x 96 x 256 floats of transformed input (768 KB)
/// and as many of products stay in L2 while the GEMMs run over them.
const TILES_PER_TASK: usize = 96;

thread_local! {
    /// A task's transformed inputs and products (see `TILES_PER_TASK`).
    static SCRATCH: RefCell<(Vec<f32>, Vec<f32>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

/// The three transforms of F(2, 7).
#[derive(Clone, Debug)]
pub struct Transforms {
    /// Bᵀ (`TILE x TILE`): the input frames of a tile to its 8 evaluations.
    pub input: [[f32; TILE]; TILE],
    /// G (`TILE x 7`): the kernel taps to their 8 evaluations, in f64.
    pub kernel: [[f64; KERNEL]; TILE],
    /// Aᵀ (`OUT x TILE`): the 8 products back to the tile's 2 outputs.
    pub output: [[f32; TILE]; OUT],
}

/// The powers 0..len of an interpolation point; ∞ (`None`) evaluates a
/// polynomial to its leading coefficient.
fn powers<const N: usize>(point: Option<f64>) -> [f64; N] {
    std::array::from_fn(|j| match point {
        Some(p) => p.powi(j as i32),
        None => f64::from(u8::from(j == N - 1)),
    })
}

fn point(i: usize) -> Option<f64> {
    POINTS.get(i).copied()
}

/// The transforms, derived once from the points.
pub fn transforms() -> &'static Transforms {
    static T: OnceLock<Transforms> = OnceLock::new();
    T.get_or_init(|| {
        let v = nalgebra::SMatrix::<f64, TILE, TILE>::from_fn(|i, j| powers::<TILE>(point(i))[j]);
        let inverse = v
            .try_inverse()
            .expect("the Vandermonde matrix of distinct points is invertible");
        let mut t = Transforms {
            input: [[0.0; TILE]; TILE],
            kernel: [[0.0; KERNEL]; TILE],
            output: [[0.0; TILE]; OUT],
        };
        for i in 0..TILE {
            // Row i of V⁻ᵀ is column i of V⁻¹.
            let row: [f64; TILE] = std::array::from_fn(|j| inverse[(j, i)]);
            let scale = row.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            t.input[i] = row.map(|v| (v / scale) as f32);
            t.kernel[i] = powers::<KERNEL>(point(i)).map(|p| p * scale);
            let x = powers::<OUT>(point(i));
            for (j, &p) in x.iter().enumerate() {
                t.output[j][i] = p as f32;
            }
        }
        t
    })
}

/// The transformed weights, for the GEMM that this CPU runs.
enum Weights {
    /// Packed for [`microkernel`], plane i its rhs plane i (`[inputs, outputs]`).
    Packed(PackedRhs),
    /// `TILE` planes `[outputs, inputs]` for gemm (which reads each transposed).
    Plain(Vec<f32>),
}

/// Tap-transformed weights of output `o`, input `c`: G · (the 7 taps), in f64.
#[inline(always)]
fn transformed_taps(taps: &[f32]) -> [f32; TILE] {
    let g = &transforms().kernel;
    std::array::from_fn(|i| {
        g[i].iter()
            .zip(taps)
            .map(|(g, &w)| g * f64::from(w))
            .sum::<f64>() as f32
    })
}

/// The weights `[outputs, inputs, 7]` transformed into the `TILE` matrices
/// that the tiles' evaluations are multiplied by.
fn kernel_transform(w: &[f32], s: ConvShape, packed: bool) -> Weights {
    let (c_in, c_out) = (s.inputs, s.outputs);
    if packed {
        return Weights::Packed(PackedRhs::new(TILE, [c_in, c_out], |o, column| {
            for (c, taps) in w[o * c_in * KERNEL..][..c_in * KERNEL]
                .chunks_exact(KERNEL)
                .enumerate()
            {
                for (i, u) in transformed_taps(taps).into_iter().enumerate() {
                    column[i * c_in + c] = u;
                }
            }
        }));
    }
    let mut u = vec![0.0f32; TILE * c_out * c_in];
    u.par_chunks_mut(c_out * c_in)
        .enumerate()
        .for_each(|(i, plane)| {
            for (v, taps) in plane.iter_mut().zip(w.chunks_exact(KERNEL)) {
                *v = transformed_taps(taps)[i];
            }
        });
    Weights::Plain(u)
}

/// act(conv(edge-pad(x), w) + bias), `kernels::conv_forward`'s convolution
/// activated, by F(2, 7): x `[batch, frames, inputs]`, w `[outputs, inputs,
/// 7]`; `[batch, frames, outputs]`. Panics unless the slices have these
/// shapes.
pub fn conv_forward_activated(
    x: &[f32],
    w: &[f32],
    bias: &[f32],
    s: ConvShape,
    act: Activation,
) -> Vec<f32> {
    conv_with(x, w, bias, s, act, microkernel::available())
}

/// `conv_forward_activated` through the micro-kernel or through gemm.
fn conv_with(
    x: &[f32],
    w: &[f32],
    bias: &[f32],
    s: ConvShape,
    act: Activation,
    packed: bool,
) -> Vec<f32> {
    s.check("winograd::conv_forward_activated", x, w, bias);
    let (t, c_in, c_out) = (s.frames, s.inputs, s.outputs);
    if s.batch * t == 0 {
        return Vec::new();
    }
    // Without AVX-512 the micro-kernel would write nothing: gemm then.
    let u = kernel_transform(w, s, packed && microkernel::available());
    let per_sequence = t.div_ceil(OUT);
    let tiles = s.batch * per_sequence;
    // The first output row of tile g (sequences end to end, tile by tile).
    let first_row = |g: usize| {
        if g == tiles {
            s.batch * t
        } else {
            (g / per_sequence) * t + OUT * (g % per_sequence)
        }
    };
    // Written row by row by the tasks, not zeroed first (a memset of the
    // whole output was 2.6 % of a pass).
    let mut y = Vec::with_capacity(s.batch * t * c_out);
    let mut tasks = Vec::with_capacity(tiles.div_ceil(TILES_PER_TASK));
    let mut rest = &mut y.spare_capacity_mut()[..s.batch * t * c_out];
    for start in (0..tiles).step_by(TILES_PER_TASK) {
        let end = (start + TILES_PER_TASK).min(tiles);
        let rows = first_row(end) - first_row(start);
        let (out, tail) = std::mem::take(&mut rest).split_at_mut(rows * c_out);
        rest = tail;
        tasks.push((start, end, out));
    }
    let job = Job {
        x,
        weights: &u,
        bias,
        s,
        per_sequence,
        act,
    };
    let (need_v, need_m) = (TILE * TILES_PER_TASK * c_in, TILE * TILES_PER_TASK * c_out);
    tasks.into_par_iter().for_each(|(start, end, out)| {
        // Each thread keeps its buffers between tasks and passes: fresh
        // zeroed ones per task cost a memset of 1.5 MB each.
        SCRATCH.with_borrow_mut(|(v, m)| {
            if v.len() < need_v {
                v.resize(need_v, 0.0);
            }
            if m.len() < need_m {
                m.resize(need_m, 0.0);
            }
            job.run(start..end, out, v, m)
        })
    });
    // SAFETY: the tasks' rows tile the output (first_row(0) = 0 to
    // first_row(tiles) = batch·t) and each task writes every value of its rows.
    unsafe { y.set_len(s.batch * t * c_out) };
    y
}

/// The first rows of the (p, −p) pairs of points: rows 1 and 2 (±1), 3 and 4
/// (±2), 5 and 6 (±1/2).
const PAIRED: [usize; 3] = [1, 3, 5];

/// dst = Σ_j b[j] · frames[j] over the frames `take(j)` keeps and whose
/// coefficient is not zero; the first term assigns, so nothing is zeroed.
#[inline(always)]
fn accumulate(
    dst: &mut [f32],
    b: &[f32; TILE],
    frames: &[&[f32]; TILE],
    take: impl Fn(usize) -> bool,
) {
    let mut first = true;
    for (j, (&b, frame)) in b.iter().zip(frames).enumerate() {
        if b == 0.0 || !take(j) {
            continue;
        }
        if first {
            dst.iter_mut().zip(*frame).for_each(|(d, &x)| *d = b * x);
            first = false;
        } else {
            dst.iter_mut().zip(*frame).for_each(|(d, &x)| *d += b * x);
        }
    }
    if first {
        dst.fill(0.0);
    }
}

/// What every task of one convolution shares.
struct Job<'a> {
    x: &'a [f32],
    weights: &'a Weights,
    bias: &'a [f32],
    s: ConvShape,
    per_sequence: usize,
    act: Activation,
}

impl Job<'_> {
    /// Tiles `tiles` into `out` (their output rows), with `v` and `m` as the
    /// transformed inputs and the products.
    fn run(
        &self,
        tiles: std::ops::Range<usize>,
        out: &mut [MaybeUninit<f32>],
        v: &mut [f32],
        m: &mut [f32],
    ) {
        widest(
            #[inline(always)]
            || self.run_inline(tiles, out, v, m),
        )
    }

    #[inline(always)]
    fn run_inline(
        &self,
        tiles: std::ops::Range<usize>,
        out: &mut [MaybeUninit<f32>],
        v: &mut [f32],
        m: &mut [f32],
    ) {
        let (c_in, c_out) = (self.s.inputs, self.s.outputs);
        let n = tiles.len();
        let (v, m) = (&mut v[..TILE * n * c_in], &mut m[..TILE * n * c_out]);
        self.transform_inputs(tiles.clone(), v);
        for i in 0..TILE {
            let (vi, mi) = (v[i * n * c_in..].as_ptr(), m[i * n * c_out..].as_mut_ptr());
            match self.weights {
                // SAFETY: plane i of v is n x c_in, of m n x c_out, apart;
                // the packed plane i < TILE is c_in x c_out (the weights were
                // packed only where the micro-kernel runs).
                Weights::Packed(rhs) => unsafe {
                    microkernel::gemm(n, vi, c_in, rhs, i, mi, c_out)
                },
                // SAFETY: as above, u's plane c_out x c_in read transposed.
                Weights::Plain(u) => unsafe {
                    matmul(
                        Threads::Caller,
                        [n, c_out, c_in],
                        mi,
                        c_out,
                        vi,
                        [c_in, 1],
                        u.as_ptr().add(i * c_out * c_in),
                        [1, c_in],
                    )
                },
            }
        }
        match self.act {
            Activation::Identity => self.transform_outputs(tiles, m, out, |z| z),
            Activation::Elu => self.transform_outputs(tiles, m, out, |z| Activation::Elu.apply(z)),
            Activation::Softplus => {
                self.transform_outputs(tiles, m, out, |z| Activation::Softplus.apply(z))
            }
        }
    }

    /// v plane i, row p = Σ_j Bᵀ[i][j] · (input frame j of tile p), the frames
    /// clamped to the sequence (the edge padding, and the last tile's frames
    /// past the end when the length is odd).
    #[inline(always)]
    fn transform_inputs(&self, tiles: std::ops::Range<usize>, v: &mut [f32]) {
        let (t, c_in) = (self.s.frames, self.s.inputs);
        let n = tiles.len();
        let bt = &transforms().input;
        for (p, g) in tiles.enumerate() {
            let (b, first) = (g / self.per_sequence, OUT * (g % self.per_sequence));
            let frames: [&[f32]; TILE] = std::array::from_fn(|j| {
                let f = (first + j).saturating_sub(KERNEL / 2).min(t - 1);
                &self.x[(b * t + f) * c_in..][..c_in]
            });
            let at = |i: usize| (i * n + p) * c_in;
            // The unpaired rows (points 0 and ∞), plane by plane and frame by
            // frame, each loop two slices wide so that it vectorises, Bᵀ's
            // zeros skipped.
            for i in [0, TILE - 1] {
                accumulate(&mut v[at(i)..][..c_in], &bt[i], &frames, |_| true);
            }
            // Rows i and i + 1 of the points p and −p differ in the sign of
            // the odd frames' terms: the even sum E and the odd sum O give
            // E + O and E − O, half the products of two rows.
            for i in PAIRED {
                let (low, high) = v.split_at_mut(at(i + 1));
                let (even, odd) = (&mut low[at(i)..][..c_in], &mut high[..c_in]);
                accumulate(even, &bt[i], &frames, |j| j % 2 == 0);
                accumulate(odd, &bt[i], &frames, |j| j % 2 == 1);
                for (e, o) in even.iter_mut().zip(odd.iter_mut()) {
                    (*e, *o) = (*e + *o, *e - *o);
                }
            }
        }
    }

    /// Output frame j of tile p = f(Σ_i Aᵀ[j][i] · (m plane i, row p) + bias),
    /// for the frames that lie inside the sequence.
    #[inline(always)]
    fn transform_outputs(
        &self,
        tiles: std::ops::Range<usize>,
        m: &[f32],
        out: &mut [MaybeUninit<f32>],
        f: impl Fn(f32) -> f32,
    ) {
        let (t, c_out) = (self.s.frames, self.s.outputs);
        let n = tiles.len();
        let at = &transforms().output;
        let mut rows = out.chunks_exact_mut(c_out);
        for (p, g) in tiles.enumerate() {
            let first = OUT * (g % self.per_sequence);
            let planes: [&[f32]; TILE] =
                std::array::from_fn(|i| &m[(i * n + p) * c_out..][..c_out]);
            for coefficients in at.iter().take(t - first) {
                let Some(row) = rows.next() else { return };
                for (y, &b) in row.iter_mut().zip(&self.bias[..c_out]) {
                    y.write(b);
                }
                // SAFETY: every value of the row was written just above.
                let row = unsafe { &mut *(std::ptr::from_mut(row) as *mut [f32]) };
                for (&a, plane) in coefficients.iter().zip(planes) {
                    if a != 0.0 {
                        row.iter_mut().zip(plane).for_each(|(y, &m)| *y += a * m);
                    }
                }
                row.iter_mut().for_each(|y| *y = f(*y));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::{activate_in_place, conv_forward};

    fn noise(n: usize, seed: u64) -> Vec<f32> {
        let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        (0..n)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 40) as f32 / (1u64 << 23) as f32 - 1.0
            })
            .collect()
    }

    #[test]
    #[should_panic(
        expected = "winograd::conv_forward_activated: the input holds 5 values, its shape [1, 3, 2] needs 6"
    )]
    fn winograd_refuses_a_short_input() {
        let s = ConvShape {
            batch: 1,
            frames: 3,
            inputs: 2,
            outputs: 2,
        };
        conv_forward_activated(&[0.0; 5], &[0.0; 28], &[0.0; 2], s, Activation::Identity);
    }

    /// The transforms reproduce a correlation exactly (in f64, to rounding):
    /// y_j = Σ_k g_k d_{j+k} for random taps and frames.
    #[test]
    fn the_transforms_compute_a_correlation() {
        let t = transforms();
        let (g, d) = (noise(KERNEL, 1), noise(TILE, 2));
        let ug: Vec<f64> = (0..TILE)
            .map(|i| (0..KERNEL).map(|k| t.kernel[i][k] * f64::from(g[k])).sum())
            .collect();
        let vd: Vec<f64> = (0..TILE)
            .map(|i| {
                (0..TILE)
                    .map(|j| f64::from(t.input[i][j]) * f64::from(d[j]))
                    .sum()
            })
            .collect();
        for j in 0..OUT {
            let ours: f64 = (0..TILE)
                .map(|i| f64::from(t.output[j][i]) * ug[i] * vd[i])
                .sum();
            let direct: f64 = (0..KERNEL)
                .map(|k| f64::from(g[k]) * f64::from(d[j + k]))
                .sum();
            // Bᵀ is rounded to f32 (4/21, 4/17 are not dyadic), so 1e-6.
            assert!(
                (ours - direct).abs() < 1e-6,
                "output {j}: {ours} vs {direct}"
            );
        }
    }

    /// Bᵀ's known entries: row 0 is (4/21, 0, −1, 0, 1, 0, −4/21, 0) and
    /// Aᵀ's second row the finite points and 1 for ∞.
    #[test]
    fn the_transforms_are_the_points_ones() {
        let t = transforms();
        let row0 = [4.0 / 21.0, 0.0, -1.0, 0.0, 1.0, 0.0, -4.0 / 21.0, 0.0];
        for (a, b) in t.input[0].iter().zip(row0) {
            assert!((f64::from(*a) - b).abs() < 1e-7, "{:?}", t.input[0]);
        }
        assert_eq!(t.output[0], [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0]);
        assert_eq!(t.output[1], [0.0, 1.0, -1.0, 2.0, -2.0, 0.5, -0.5, 1.0]);
        // G's first row: the kernel at 0 is its first tap, scaled by 21/4.
        assert!((t.kernel[0][0] - 21.0 / 4.0).abs() < 1e-12);
        assert!(t.kernel[0][1..].iter().all(|&g| g == 0.0));
    }

    /// The rows paired in the input transform are ±p's: the odd frames'
    /// terms change sign, the even ones do not, exactly (both rows are one f64
    /// row scaled alike and rounded).
    #[test]
    fn the_paired_rows_differ_in_the_odd_terms_sign() {
        let bt = &transforms().input;
        for i in PAIRED {
            assert_eq!(POINTS[i], -POINTS[i + 1]);
            for (j, (&a, &b)) in bt[i].iter().zip(&bt[i + 1]).enumerate() {
                let sign = if j % 2 == 0 { 1.0 } else { -1.0 };
                assert_eq!(b, sign * a, "rows {i}, {}: {j}", i + 1);
            }
        }
    }

    /// Against the one-GEMM direct convolution, relative to the largest
    /// output: odd and even lengths, one frame, several tasks, every
    /// activation.
    #[test]
    fn winograd_equals_the_direct_convolution() {
        // Under Miri, narrow layers whose tiles still span two tasks (96 tiles).
        let shapes: &[(usize, usize, usize, usize)] = if cfg!(miri) {
            &[(1, 1, 3, 2), (1, 2, 5, 4), (3, 5, 8, 8), (1, 200, 3, 2)]
        } else {
            &[
                (1, 1, 3, 2),
                (1, 2, 5, 4),
                (2, 3, 69, 16),
                (3, 5, 8, 8),
                (2, 240, 69, 128),
                (5, 97, 128, 256),
            ]
        };
        for &(batch, frames, inputs, outputs) in shapes {
            let s = ConvShape {
                batch,
                frames,
                inputs,
                outputs,
            };
            let x = noise(batch * frames * inputs, 3);
            let w: Vec<f32> = noise(outputs * inputs * KERNEL, 4)
                .iter()
                .map(|v| v / ((inputs * KERNEL) as f32).sqrt())
                .collect();
            let bias = noise(outputs, 5);
            // The micro-kernel where this CPU has AVX-512, and gemm always.
            let paths = [microkernel::available(), false];
            for (act, packed) in [Activation::Identity, Activation::Elu, Activation::Softplus]
                .into_iter()
                .flat_map(|a| paths.iter().map(move |&p| (a, p)))
            {
                let ours = conv_with(&x, &w, &bias, s, act, packed);
                // The one-GEMM convolution, then the activation on its own.
                let mut theirs = conv_forward(&x, &w, &bias, s);
                activate_in_place(&mut theirs, act);
                assert_eq!(ours.len(), theirs.len());
                let scale = theirs.iter().fold(0.0f32, |m, v| m.max(v.abs()));
                let worst = ours
                    .iter()
                    .zip(&theirs)
                    .fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
                assert!(
                    worst <= 5e-6 * scale,
                    "{s:?} {act:?} packed {packed}: {worst:e} of {scale}"
                );
            }
        }
    }
}
