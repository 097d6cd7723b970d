//! A checkpoint in PyTorch's format (written by a standard-library-and-numpy
//! script, so that no PyTorch is needed) imports into Ψ, and our forward pass
//! equals the script's independent numpy forward pass to 1e-5 on both backends.

use std::path::Path;

use burn::tensor::{Tensor, TensorData};
use underfoot_models::Backend;
use underfoot_models::torch::import_torch;

const SCRIPT: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/python/torch_checkpoint.py"
);

/// The Python that writes the checkpoint, or None where the running test
/// skips (see `underfoot_external`).
fn numpy() -> Option<underfoot_external::Found> {
    underfoot_external::needs!().python(&["numpy"]).check()
}

fn f32s(path: &Path) -> Vec<f32> {
    std::fs::read(path)
        .unwrap()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

fn write_checkpoint(
    ext: &underfoot_external::Found,
    dir: &Path,
    frames: usize,
    wrong: bool,
) -> (std::path::PathBuf, Vec<f32>, Vec<f32>) {
    let (pt, inp, reference) = (
        dir.join("model.pt"),
        dir.join("in.f32"),
        dir.join("ref.f32"),
    );
    let mut args = vec![
        SCRIPT.to_string(),
        pt.display().to_string(),
        inp.display().to_string(),
        reference.display().to_string(),
        frames.to_string(),
        "5".into(),
    ];
    if wrong {
        args.push("--wrong-shape".into());
    }
    let o = ext.python().args(&args).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = if wrong { vec![] } else { f32s(&reference) };
    (pt, f32s(&inp), r)
}

#[test]
fn imported_weights_reproduce_the_reference_forward_pass() {
    let Some(ext) = numpy() else { return };
    let dir = tempfile::tempdir().unwrap();
    let frames = 60;
    let (pt, input, reference) = write_checkpoint(&ext, dir.path(), frames, false);
    assert_eq!(reference.len(), frames * 32);
    for backend in Backend::ALL {
        let device = backend.device();
        let net = import_torch(&pt, Some("model"), &device).unwrap();
        let x = Tensor::<3>::from_data(TensorData::new(input.clone(), [1, frames, 69]), &device);
        let y: Vec<f32> = net.vgrf(x).into_data().try_to_vec::<f32>().unwrap();
        let worst = y
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(
            worst < 1e-5,
            "{}: max |ours - numpy| = {worst}",
            backend.name()
        );
    }
}

#[test]
fn a_checkpoint_of_another_network_is_a_clear_error() {
    let Some(ext) = numpy() else { return };
    let dir = tempfile::tempdir().unwrap();
    let device = Backend::Flex.device();
    let (pt, _, _) = write_checkpoint(&ext, dir.path(), 10, true);
    let e = import_torch(&pt, Some("model"), &device)
        .unwrap_err()
        .to_string();
    assert!(e.contains("does not match UnderPressure's network"), "{e}");
    assert!(e.contains("22") || e.contains("head"), "{e}");
}

#[test]
fn a_junk_or_absent_file_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let device = Backend::Flex.device();
    let junk = dir.path().join("junk.pt");
    std::fs::write(&junk, b"not a zip archive at all").unwrap();
    let e = import_torch(&junk, Some("model"), &device)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("junk.pt") && e.contains("not a readable PyTorch checkpoint"),
        "{e}"
    );
    let e = import_torch(&dir.path().join("absent.pt"), None, &device)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no such file"), "{e}");
}
