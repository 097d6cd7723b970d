//! What the end-to-end tests share: running the program, asking whether a
//! Python package is there (skipping with the reason when not), and reading
//! the raw little-endian files the Python references write.

#![allow(dead_code)]

use std::path::Path;
use std::process::Command;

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

/// Whether python3 imports `modules` (e.g. "numpy"); prints why a test skips
/// when it does not.
pub fn python_has(modules: &str, install: &str) -> bool {
    let ok = Command::new("python3")
        .args(["-c", &format!("import {modules}")])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        eprintln!("skipped: python3 with {modules} is not available (pip install {install})");
    }
    ok
}

/// A file of little-endian float32 values.
pub fn f32s(path: &Path) -> Vec<f32> {
    std::fs::read(path)
        .unwrap()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}
