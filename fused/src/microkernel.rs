//! An AVX-512 GEMM for the inference layers' products, whose right-hand side
//! (the weights) is packed once per forward pass and whose left-hand rows are
//! already in cache: each task then multiplies with no packing at all.
//!
//! Why not gemm here: gemm packs both operands on every call, and in the
//! Winograd tasks (8 products of 192 rows each) that packing took 16 % of an
//! inference pass. With the weights packed once, this 12 x 32 kernel ran
//! 192 x 256 x 256 products at 160 GFLOP/s per core (76 % of the 210 that an
//! FMA loop reaches on this CPU), against gemm's 150 with its packing.
//! On a CPU without AVX-512F the callers take gemm instead.

/// Columns per packed panel: two 16-lane registers.
pub const NR: usize = 32;
/// Rows per micro-kernel call: 12 x 2 accumulators leave registers for the
/// two rhs loads and the broadcast.
const MR: usize = 12;

/// `planes` right-hand sides of `k x n` each, in panels of `NR` columns,
/// `[panel][plane][k][NR]`, the columns past `n` zero.
#[derive(Clone, Debug)]
pub struct PackedRhs {
    data: Vec<f32>,
    planes: usize,
    k: usize,
    n: usize,
}

impl PackedRhs {
    /// Packs what `fill(column, out)` writes: the `planes x k` values of one
    /// column of every plane, `out[plane * k + row]`, so that whatever a
    /// column's values share (a kernel's taps) is computed once.
    pub fn new(
        planes: usize,
        [k, n]: [usize; 2],
        fill: impl Fn(usize, &mut [f32]) + Sync,
    ) -> PackedRhs {
        use rayon::prelude::*;
        let panels = n.div_ceil(NR);
        let mut data = vec![0.0f32; panels * planes * k * NR];
        if k > 0 && planes > 0 {
            data.par_chunks_mut(planes * k * NR)
                .enumerate()
                .for_each(|(p, panel)| {
                    let mut column = vec![0.0f32; planes * k];
                    for c in 0..NR.min(n - p * NR) {
                        fill(p * NR + c, &mut column);
                        for (i, values) in column.chunks_exact(k).enumerate() {
                            for (row, &v) in values.iter().enumerate() {
                                panel[(i * k + row) * NR + c] = v;
                            }
                        }
                    }
                });
        }
        PackedRhs { data, planes, k, n }
    }
}

/// Whether this CPU runs the kernel (AVX-512F).
pub fn available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// c[r][j] = Σ_k a[r · lda + k] · rhs(plane, k, j) for r < m, j < rhs's
/// columns, c's rows `ldc` apart: every one of those values is written.
///
/// # Panics
/// Unless [`available`] (callers take gemm on a CPU without AVX-512F), and
/// unless `plane < rhs`'s planes; both are checked before any memory is
/// touched.
///
/// # Safety
/// `a` must hold `m` rows of `rhs`'s `k` values `lda` apart, `c` `m` rows of
/// `rhs`'s `n` values `ldc` apart, not overlapping `a`.
pub unsafe fn gemm(
    m: usize,
    a: *const f32,
    lda: usize,
    rhs: &PackedRhs,
    plane: usize,
    c: *mut f32,
    ldc: usize,
) {
    require(available(), rhs, plane);
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: AVX-512F and the plane checked just above; the rest
        // forwarded from the caller.
        unsafe { x86::gemm(m, a, lda, rhs, plane, c, ldc) }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (m, a, lda, c, ldc);
}

/// What `gemm` checks before it runs: that the CPU has AVX-512F
/// (`has_avx512`) and that `rhs` has plane `plane`.
#[track_caller]
fn require(has_avx512: bool, rhs: &PackedRhs, plane: usize) {
    assert!(
        plane < rhs.planes,
        "microkernel::gemm: plane {plane} of a PackedRhs of {} planes",
        rhs.planes
    );
    assert!(
        has_avx512,
        "microkernel::gemm: this CPU has no AVX-512F (check microkernel::available and take gemm)"
    );
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{MR, NR, PackedRhs};
    use std::arch::x86_64::*;

    /// `super::gemm` once its checks have passed.
    ///
    /// # Safety
    /// The CPU has AVX-512F, `plane < rhs.planes`, and `a` and `c` are as
    /// `super::gemm` requires.
    #[target_feature(enable = "avx512f")]
    pub unsafe fn gemm(
        m: usize,
        a: *const f32,
        lda: usize,
        rhs: &PackedRhs,
        plane: usize,
        c: *mut f32,
        ldc: usize,
    ) {
        let k = rhs.k;
        for p in 0..rhs.n.div_ceil(NR) {
            let width = NR.min(rhs.n - p * NR);
            // SAFETY: panel p, plane `plane` lies inside the packed data.
            let b = unsafe { rhs.data.as_ptr().add(((p * rhs.planes + plane) * k) * NR) };
            let masks = [lanes(width.min(16)), lanes(width.saturating_sub(16))];
            let mut i = 0;
            while i < m {
                let rows = MR.min(m - i);
                // SAFETY: rows i..i + rows of a and c exist (the caller's
                // contract); columns p·NR.. of c are `width` wide.
                unsafe {
                    let (a, c) = (a.add(i * lda), c.add(i * ldc + p * NR));
                    match rows {
                        12 => micro::<12>(k, a, lda, b, c, ldc, masks),
                        11 => micro::<11>(k, a, lda, b, c, ldc, masks),
                        10 => micro::<10>(k, a, lda, b, c, ldc, masks),
                        9 => micro::<9>(k, a, lda, b, c, ldc, masks),
                        8 => micro::<8>(k, a, lda, b, c, ldc, masks),
                        7 => micro::<7>(k, a, lda, b, c, ldc, masks),
                        6 => micro::<6>(k, a, lda, b, c, ldc, masks),
                        5 => micro::<5>(k, a, lda, b, c, ldc, masks),
                        4 => micro::<4>(k, a, lda, b, c, ldc, masks),
                        3 => micro::<3>(k, a, lda, b, c, ldc, masks),
                        2 => micro::<2>(k, a, lda, b, c, ldc, masks),
                        _ => micro::<1>(k, a, lda, b, c, ldc, masks),
                    }
                }
                i += rows;
            }
        }
    }

    fn lanes(n: usize) -> __mmask16 {
        ((1u32 << n) - 1) as __mmask16
    }

    /// R rows x 32 columns: every step broadcasts one value of each row and
    /// multiplies it into the panel's two registers.
    ///
    /// # Safety
    /// The CPU has AVX-512F; `a` holds R rows of `k` values `lda` apart, `b`
    /// `k` rows of `NR` values, and `c` R rows `ldc` apart, each at least as
    /// wide as `masks` select.
    #[inline(always)]
    unsafe fn micro<const R: usize>(
        k: usize,
        a: *const f32,
        lda: usize,
        b: *const f32,
        c: *mut f32,
        ldc: usize,
        masks: [__mmask16; 2],
    ) {
        // SAFETY: the caller's contract (see `gemm`); stores are masked to
        // the panel's width.
        unsafe {
            let mut acc = [[_mm512_setzero_ps(); 2]; R];
            let rows: [*const f32; R] = std::array::from_fn(|r| a.add(r * lda));
            for kk in 0..k {
                let b0 = _mm512_loadu_ps(b.add(kk * NR));
                let b1 = _mm512_loadu_ps(b.add(kk * NR + 16));
                for r in 0..R {
                    let v = _mm512_set1_ps(*rows[r].add(kk));
                    acc[r][0] = _mm512_fmadd_ps(v, b0, acc[r][0]);
                    acc[r][1] = _mm512_fmadd_ps(v, b1, acc[r][1]);
                }
            }
            for (r, acc) in acc.iter().enumerate() {
                _mm512_mask_storeu_ps(c.add(r * ldc), masks[0], acc[0]);
                _mm512_mask_storeu_ps(c.add(r * ldc + 16), masks[1], acc[1]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// gemm refuses to run, before touching memory, rather than leave c
    /// unwritten: on a CPU without AVX-512F it used to return doing nothing.
    #[test]
    #[should_panic(expected = "microkernel::gemm: this CPU has no AVX-512F")]
    fn without_avx512_the_kernel_panics() {
        let rhs = PackedRhs::new(1, [2, 3], |_, out| out.fill(1.0));
        require(false, &rhs, 0);
    }

    /// A plane past the packed ones panics (it used to do nothing, leaving c
    /// unwritten), on any CPU, with dangling pointers never dereferenced.
    #[test]
    #[should_panic(expected = "microkernel::gemm: plane 2 of a PackedRhs of 2 planes")]
    fn a_plane_past_the_packed_ones_panics() {
        let rhs = PackedRhs::new(2, [2, 3], |_, out| out.fill(1.0));
        let mut c = [0.0f32; 3];
        // SAFETY: gemm panics on the plane before reading a or writing c.
        unsafe { gemm(1, [0.0f32; 2].as_ptr(), 2, &rhs, 2, c.as_mut_ptr(), 3) };
    }

    /// Against a plain triple loop in f64, every remainder of rows (1..12)
    /// and of columns (1, 16, 17, 31, 32, 33), two planes, a row stride
    /// wider than k.
    #[test]
    fn the_kernel_is_a_matrix_product() {
        if !available() {
            eprintln!("skipped: this CPU has no AVX-512F (the callers take gemm)");
            return;
        }
        let value =
            |i: usize, r: usize, j: usize| ((i * 7 + r * 13 + j * 5) % 17) as f32 / 8.0 - 1.0;
        for (m, k, n) in [
            (1, 3, 1),
            (12, 5, 16),
            (13, 7, 17),
            (25, 9, 31),
            (23, 4, 32),
            (37, 11, 33),
        ] {
            let rhs = PackedRhs::new(2, [k, n], |j, out| {
                for i in 0..2 {
                    for r in 0..k {
                        out[i * k + r] = value(i, r, j);
                    }
                }
            });
            let lda = k + 3;
            let a: Vec<f32> = (0..m * lda)
                .map(|x| ((x * 11) % 19) as f32 / 9.0 - 1.0)
                .collect();
            for plane in 0..2 {
                let ldc = n + 2;
                let mut c = vec![f32::NAN; m * ldc];
                // SAFETY: a holds m rows of k values lda apart, c m rows of n.
                unsafe { gemm(m, a.as_ptr(), lda, &rhs, plane, c.as_mut_ptr(), ldc) };
                for r in 0..m {
                    for j in 0..ldc {
                        if j >= n {
                            assert!(c[r * ldc + j].is_nan(), "wrote past the columns");
                            continue;
                        }
                        let want: f64 = (0..k)
                            .map(|kk| f64::from(a[r * lda + kk]) * f64::from(value(plane, kk, j)))
                            .sum();
                        let got = f64::from(c[r * ldc + j]);
                        assert!(
                            (got - want).abs() < 1e-5,
                            "{m}x{k}x{n} ({r}, {j}): {got} vs {want}"
                        );
                    }
                }
            }
        }
    }
}
