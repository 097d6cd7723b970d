//! The process's allocator policy: freed memory is kept for reuse.
//!
//! Why: Ψ's passes allocate and free tensors of several MB each, layer after
//! layer. glibc's malloc maps the large ones afresh and hands the top of the
//! heap back to the kernel on free, so every pass paid the page faults and
//! the zeroing of fresh pages again: in `bench models`, 119–124 ms per
//! inference batch against 100–102 ms with the memory kept (same binary,
//! same session). The cost is that the process's resident size stays at its
//! peak until it exits, which suits a command-line run.

/// Blocks up to this size come from the heap, not from a fresh mapping (the
/// largest glibc accepts).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
const MMAP_THRESHOLD_BYTES: libc::c_int = 32 << 20;
/// Free memory at the heap's top kept before trimming.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
const TRIM_THRESHOLD_BYTES: libc::c_int = 1 << 30;

/// Sets the policy; whether the allocator took it (elsewhere than glibc on
/// Linux there is nothing to set, and `false`).
pub fn keep_freed_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt takes two integers and touches no memory of ours.
        // glibc's manual marks it MT-Unsafe (const:mallopt: other threads'
        // malloc reads the parameters it sets), so `main` calls it first,
        // before any other thread starts. The unit test below calls it beside
        // other test threads: glibc sets the parameters under the main
        // arena's lock, and a racing malloc reads a threshold old or new.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) == 1
                && libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES) == 1
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    /// glibc accepts both values (it refuses a mapping threshold above 32 MB).
    #[test]
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    fn glibc_takes_the_policy() {
        assert!(super::keep_freed_memory());
    }
}
