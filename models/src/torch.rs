//! Import of the published PyTorch checkpoint: `torch.save` of a dict whose
//! `model` entry is the state dict of UnderPressure's `nn.Sequential`, keys
//! `3.*`, `6.*`, `9.*`, `12.*` (convolutions), `16.*`, `19.*` (fully connected)
//! and `22.weight` (the bias-free output layer), mapped onto Ψ's layers with
//! every shape checked.

use std::path::Path;

use burn::store::{ModuleSnapshot, PytorchStore};
use burn::tensor::Device;

use crate::error::ModelError;
use crate::network::{ConvNet, VGRF_OUTPUTS};

/// (PyTorch key prefix, our layer).
pub const KEY_MAP: [(&str, &str); 7] = [
    ("3", "conv1"),
    ("6", "conv2"),
    ("9", "conv3"),
    ("12", "conv4"),
    ("16", "fc1"),
    ("19", "fc2"),
    ("22", "head"),
];

const EXPECTED: &str = "does not match UnderPressure's network (keys 3, 6, 9, 12: Conv1d 69->128->128->256->256 kernel 7; 16, 19: Linear 256->256; 22: Linear 256->32 without bias)";

/// Reads a PyTorch checkpoint into Ψ. `top_level_key` is the dict entry that
/// holds the state dict (`model` in the published file; `None` for a bare
/// state dict).
pub fn import_torch(
    path: &Path,
    top_level_key: Option<&str>,
    device: &Device,
) -> Result<ConvNet, ModelError> {
    let bad = |what: String| ModelError::Checkpoint {
        path: path.display().to_string(),
        what,
    };
    if !path.is_file() {
        return Err(bad("no such file".into()));
    }
    let mut store = PytorchStore::from_file(path).map_indices_contiguous(false);
    if let Some(k) = top_level_key {
        store = store.with_top_level_key(k);
    }
    for (from, to) in KEY_MAP {
        store = store.with_key_remapping(format!(r"^{from}\.(weight|bias)$"), format!("{to}.$1"));
    }
    let mut net = ConvNet::new(VGRF_OUTPUTS, device);
    let result = net.load_from(&mut store).map_err(|e| {
        let text = e.to_string();
        // burn reports shape and key problems of a readable file as errors too.
        if text.contains("mismatch") || text.contains("Missing") || text.contains("Unused") {
            bad(format!("{EXPECTED}: {text}"))
        } else {
            bad(format!("not a readable PyTorch checkpoint: {text}"))
        }
    })?;
    if !result.errors.is_empty() || !result.missing.is_empty() || !result.unused.is_empty() {
        return Err(bad(format!(
            "{EXPECTED}: missing {:?}, unexpected {:?}, errors {:?}",
            result.missing.iter().map(|m| &m.0).collect::<Vec<_>>(),
            result.unused,
            result
                .errors
                .iter()
                .map(|e| e.to_string())
                .collect::<Vec<_>>()
        )));
    }
    Ok(net)
}
