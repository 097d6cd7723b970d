//! `underfoot build` against the published UnderPressure preprocessing, on
//! UnderPressure-layout takes with a `sync.csv`: the expected values come from
//! `tests/python/published_preprocess.py`, an independent numpy
//! reimplementation of the published formulas (MVNX skeleton and motion, row
//! filling of the text export, the `sync.csv` index mapping in float32, slerp,
//! forward kinematics, vGRF, Γ), never from our own output.
//!
//! Bounds: per-cell vGRF within 1e-6 body weights, positions within 0.01 mm
//! (float32 rounding of the two implementations, measured at a few µm), contact
//! labels equal on at least 99.95 % of label-frames.

use crate::common;

use std::path::Path;

use common::{f32s, underfoot};

use underfoot_dataset::Dataset;

/// The published code has cell areas for insole sizes 4 and 6 only: the
/// subjects are given those sizes (what the pressures are does not matter to
/// a comparison of two pipelines on the same numbers).
fn published_sizes(raw: &Path) {
    let path = raw.join("subjects.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut out = String::new();
    for (i, line) in text.lines().enumerate() {
        if i == 0 {
            out.push_str(line);
        } else {
            let (head, size) = line.rsplit_once(',').unwrap();
            let size: u32 = size.trim().parse().unwrap();
            let published = if size <= 5 { 4 } else { 6 };
            out.push_str(&format!("{head},{}", if i == 2 { 6 } else { published }));
        }
        out.push('\n');
    }
    std::fs::write(&path, out).unwrap();
}

#[test]
fn build_equals_the_published_preprocessing() {
    let Some(ext) = underfoot_external::needs!().python(&["numpy"]).check() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let p = |s: &str| dir.path().join(s).display().to_string();
    let _ = underfoot(&[
        "sim",
        "--out",
        &p("raw"),
        "--subjects",
        "2",
        "--activities",
        "walk,run,hop,stairs-up",
        "--seconds",
        "6",
        "--seed",
        "21",
        "--sync-csv",
    ]);
    published_sizes(&dir.path().join("raw"));
    let _ = underfoot(&["build", &p("raw"), "--out", &p("ds")]);
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/python/published_preprocess.py"
    );
    let ds = Dataset::open(&dir.path().join("ds")).unwrap();
    assert_eq!(ds.takes().len(), 8);
    let (mut worst_pos, mut worst_vgrf) = (0.0f32, 0.0f32);
    let (mut same, mut labels) = (0usize, 0usize);
    for row in ds.takes() {
        let (subject, take) = (&row.subject, &row.take);
        let prefix = dir.path().join(format!("ref-{subject}-{take}"));
        let o = ext
            .python()
            .arg(script)
            .arg(dir.path().join("raw"))
            .args([subject, take])
            .arg(&prefix)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let file = |ext: &str| prefix.with_extension(ext);
        let positions = f32s(&file("positions.f32"));
        let vgrf = f32s(&file("vgrf.f32"));
        let contacts: Vec<bool> = std::fs::read(file("contacts.u8"))
            .unwrap()
            .iter()
            .map(|b| *b != 0)
            .collect();
        let ours = ds.take(row).unwrap();
        let n = ours.frames;
        assert_eq!(positions.len(), n * 69, "{subject}/{take}: frames");
        for (a, b) in ours.position.iter().zip(&positions) {
            worst_pos = worst_pos.max((a - b).abs());
        }
        for k in 0..n {
            for s in 0..2 {
                for c in 0..16 {
                    let d = (ours.vgrf[s][16 * k + c] - vgrf[32 * k + 16 * s + c]).abs();
                    worst_vgrf = worst_vgrf.max(d);
                }
            }
            for l in 0..4 {
                same += usize::from(ours.contact[l][k] == contacts[4 * k + l]);
                labels += 1;
            }
        }
    }
    let share = same as f64 / labels as f64;
    eprintln!(
        "{} takes, {} label-frames: positions max {:.4} mm, vGRF max {worst_vgrf:.2e} BW, contacts agree on {:.4} %",
        ds.takes().len(),
        labels,
        1e3 * worst_pos,
        100.0 * share
    );
    assert!(
        worst_pos <= 1e-5,
        "positions differ by {} mm",
        1e3 * worst_pos
    );
    assert!(worst_vgrf <= 1e-6, "vGRFs differ by {worst_vgrf} BW");
    assert!(share >= 0.9995, "contacts agree on {share}");
}
