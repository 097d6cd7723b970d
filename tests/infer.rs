//! The published checkpoint's path through the program: a PyTorch-format
//! checkpoint (written without PyTorch) imported with `import-torch`, then
//! `infer` on a 240 Hz MVNX file, resampled to 100 Hz.

use arrow_array::Array;
use underfoot_models::infer::INFERENCE_UNITS;

use crate::common;

use common::run_underfoot as underfoot;

#[test]
fn imported_checkpoint_infers_on_an_mvnx_file() {
    let Some(ext) = underfoot_external::needs!().python(&["numpy"]).check() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let p = |s: &str| dir.path().join(s).display().to_string();
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/models/tests/python/torch_checkpoint.py"
    );
    let o = ext
        .python()
        .args([
            script,
            &p("model.pt"),
            &p("in.f32"),
            &p("ref.f32"),
            "20",
            "1",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (ok, out, err) = underfoot(&["import-torch", &p("model.pt"), "--out", &p("ck/psi.bpk")]);
    assert!(ok, "{err}");
    assert!(out.contains("1,005,184 parameters"), "{out}");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p("ck/psi.json")).unwrap()).unwrap();
    assert_eq!(meta["kind"], "vgrf");

    let (ok, _, err) = underfoot(&[
        "sim",
        "--out",
        &p("raw"),
        "--subjects",
        "1",
        "--activities",
        "walk",
        "--seconds",
        "6",
        "--seed",
        "3",
    ]);
    assert!(ok, "{err}");
    let mvnx = p("raw/S1/xsens.mvnx/walk_1.mvnx");
    let (ok, out, err) = underfoot(&["infer", &p("ck/psi.bpk"), &mvnx, "--out", &p("out.parquet")]);
    assert!(ok, "{err}");
    assert!(out.contains("frames at 100 Hz"), "{out}");
    let batches = underfoot_dataset::table::read(&dir.path().join("out.parquet")).unwrap();
    let frames: usize = batches.iter().map(|b| b.num_rows()).sum();
    // The MVNX holds its frames at 240 Hz: 100 Hz frames span the same time.
    let mvnx_frames = underfoot_drivers::mvnx::MvnxReader::open(&mvnx)
        .unwrap()
        .count();
    let expected = ((mvnx_frames - 1) as f64 / 2.4).floor() as usize + 1;
    assert_eq!(frames, expected);
    let schema = batches[0].schema();
    // The frame number, then every column the inference documents a unit for.
    for c in std::iter::once("frame").chain(INFERENCE_UNITS.map(|(name, _)| name)) {
        assert!(schema.column_with_name(c).is_some(), "{c}");
    }
    let force = batches[0]
        .column_by_name("force_left")
        .unwrap()
        .as_any()
        .downcast_ref::<arrow_array::Float32Array>()
        .unwrap();
    assert!((0..force.len()).all(|i| force.value(i) >= 0.0 && force.value(i).is_finite()));

    // A wrong input names the file and what was expected.
    let (ok, _, err) = underfoot(&[
        "infer",
        &p("ck/psi.bpk"),
        &p("in.f32"),
        "--out",
        &p("x.parquet"),
    ]);
    assert!(!ok);
    assert!(
        err.contains("in.f32") && err.contains("expected an .mvnx or .parquet"),
        "{err}"
    );
}
