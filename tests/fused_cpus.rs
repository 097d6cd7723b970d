//! The same binary on CPUs without AVX-512: gemm picks its kernels at run
//! time, so `underfoot bench models --check` (the fused layers held to the
//! generic ones on ndarray, outputs and every gradient within 1e-5) runs here
//! natively and under QEMU's user-mode emulation of a Haswell (AVX2 + FMA, no
//! AVX-512) and of a plain x86-64 (SSE2 only). Skips, saying why, where
//! `qemu-x86_64` is absent (`.ci/run` installs Debian's qemu-user; under
//! `UNDERFOOT_REQUIRE_EXTERNAL=1` its absence fails).

use std::process::Command;

const CHECK: [&str; 7] = [
    "bench", "models", "--check", "--batch", "2", "--frames", "5",
];

fn check(output: std::process::Output, expect_kernels: &str, cpu: &str) {
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success(),
        "{cpu}: the check failed\n{stdout}\n{stderr}"
    );
    assert!(
        stdout.contains(&format!("gemm kernels: {expect_kernels}")),
        "{cpu}: expected gemm's {expect_kernels} kernels\n{stdout}"
    );
    assert!(stdout.contains("all 16 within 1e-5"), "{cpu}:\n{stdout}");
}

#[test]
fn the_fused_layers_agree_natively() {
    let output = Command::new(env!("CARGO_BIN_EXE_underfoot"))
        .args(CHECK)
        .output()
        .expect("run underfoot");
    assert!(output.status.success(), "{output:?}");
    assert!(String::from_utf8_lossy(&output.stdout).contains("all 16 within 1e-5"));
}

#[cfg(target_arch = "x86_64")]
#[test]
fn the_fused_layers_agree_on_cpus_without_avx512() {
    let needs = underfoot_external::needs!().tool(
        "qemu-x86_64",
        &["--version"],
        "install Debian's qemu-user (.ci/run does)",
    );
    if needs.check().is_none() {
        return;
    }
    for (cpu, kernels) in [("Haswell", "AVX2+FMA"), ("qemu64", "scalar (no AVX2)")] {
        let output = Command::new("qemu-x86_64")
            .args(["-cpu", cpu, env!("CARGO_BIN_EXE_underfoot")])
            .args(CHECK)
            .output()
            .expect("run underfoot under qemu");
        check(output, kernels, cpu);
    }
}
