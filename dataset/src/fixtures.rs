//! The unit tests' simulated recordings: a raw session folder and the
//! dataset built from it by default.

use std::path::Path;

use tempfile::TempDir;
use underfoot_sim::session::simulate_session;
use underfoot_sim::{Activity, SessionConfig};

use crate::build::{BuildOptions, TakeReport, build};

/// A simulated raw session of `subjects` subjects, one 6 s walk each (seed 5).
pub fn raw_walks(subjects: usize) -> TempDir {
    let raw = tempfile::tempdir().unwrap();
    let cfg = SessionConfig::new(subjects, vec![Activity::Walk], 6.0, 5);
    simulate_session(&cfg, raw.path(), 1, &mut |_| {}).unwrap();
    raw
}

/// The dataset built from `raw` with the default options, and its reports.
pub fn built(raw: &Path) -> (TempDir, Vec<TakeReport>) {
    let out = tempfile::tempdir().unwrap();
    let reports = build(raw, out.path(), &BuildOptions::default(), &mut |_, _, _| {}).unwrap();
    (out, reports)
}
