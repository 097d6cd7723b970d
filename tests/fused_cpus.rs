//! `underfoot bench models --check`: the whole of Ψ through the fused layers
//! held to the generic ones on ndarray (outputs and every gradient within
//! 1e-5), on this CPU. Each layer on CPUs without AVX-512 (QEMU's Haswell
//! and qemu64) is underfoot-fused's own test
//! (`every_fused_layer_agrees_on_cpus_without_avx512`).

use std::process::Command;

#[test]
fn the_fused_layers_agree_natively() {
    let output = Command::new(env!("CARGO_BIN_EXE_underfoot"))
        .args([
            "bench", "models", "--check", "--batch", "2", "--frames", "5",
        ])
        .output()
        .expect("run underfoot");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{output:?}");
    assert!(stdout.contains("gemm kernels: "), "{stdout}");
    assert!(stdout.contains("all 16 within 1e-5"), "{stdout}");
}
