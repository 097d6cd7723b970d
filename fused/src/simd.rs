//! Run-time choice of the widest vector unit for the fused layers' own loops
//! (transforms, bias, activations): the crate is built for baseline x86-64,
//! where they would run 4 lanes wide on a CPU that has 16. gemm dispatches its
//! own kernels; this does the same for the code around them.

/// Runs `f` compiled for AVX-512F, else AVX2 + FMA, else baseline, whichever
/// this CPU has. Pass an `#[inline(always)]` closure whose loops call only
/// `#[inline(always)]` functions: code inlined into the wrapper is compiled
/// with its features, anything called out of line is not.
#[inline(always)]
pub fn widest<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F, checked just above.
            return unsafe { avx512(f) };
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU has AVX2 and FMA, checked just above.
            return unsafe { avx2(f) };
        }
    }
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn avx512<R>(f: impl FnOnce() -> R) -> R {
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}
