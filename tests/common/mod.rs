//! What the end-to-end tests share: running the program and reading the raw
//! little-endian files the Python references write. Whether a test that needs
//! Python or the fixtures runs is `underfoot_external`'s to say.

#![allow(dead_code)]

use std::path::Path;
use std::process::Command;

/// Runs `underfoot` with `args`: whether it succeeded, its stdout and its
/// stderr.
pub fn run_underfoot(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_underfoot"))
        .args(args)
        .output()
        .expect("run underfoot");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Runs `underfoot` with `args`; panics with its stderr if it fails.
pub fn underfoot(args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_underfoot"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "underfoot {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A file of little-endian float32 values.
pub fn f32s(path: &Path) -> Vec<f32> {
    std::fs::read(path)
        .unwrap()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}
