"""The published UnderPressure network Ψ run on raw positions, with numpy only:
an independent reference for `underfoot import-torch` + inference.

usage: published_forward.py CHECKPOINT.tar INPUT.f32 FRAMES OUTPUT.f32

CHECKPOINT.tar is a `torch.save({"model": state_dict, ...})` zip archive (the
published `pretrained.tar`); it is read without PyTorch: the pickle is loaded
with stand-ins for the two torch names it refers to, and each tensor is a view
of its storage file. INPUT.f32 holds FRAMES x 69 global positions (metres, Z up,
23 segments x (x, y, z)), OUTPUT.f32 receives FRAMES x 32 vGRFs (body weights,
left cells 1-16 then right), little-endian float32.

The network, as the paper and its code describe it: four 1-D convolutions over
time (kernel 7, padding 3 by replicating the first and last frames, bias, ELU),
channels 69 -> 128 -> 128 -> 256 -> 256; per frame two fully connected layers of
256 with bias and ELU; one of 32 without bias; softplus. Dropout is inactive at
inference. The whole sequence is one pass: no centring, no chunking.
"""
import pickle
import sys
import zipfile

import numpy as np


class _Storage:
    """What the pickle's storage type resolves to; only its name matters."""


def _rebuild_tensor(storage, offset, size, stride, *_):
    itemsize = storage.itemsize
    return np.lib.stride_tricks.as_strided(
        storage[offset:], shape=tuple(size), strides=tuple(s * itemsize for s in stride)
    ).copy()


def load_state_dict(path, key="model"):
    archive = zipfile.ZipFile(path)
    pkl = next(n for n in archive.namelist() if n.endswith("data.pkl"))
    prefix = pkl[: -len("data.pkl")]

    class Unpickler(pickle.Unpickler):
        def find_class(self, module, name):
            if module == "torch._utils" and name == "_rebuild_tensor_v2":
                return _rebuild_tensor
            if module == "torch" and name.endswith("Storage"):
                return _Storage
            if module == "collections" and name == "OrderedDict":
                import collections

                return collections.OrderedDict
            raise pickle.UnpicklingError(f"unexpected global {module}.{name}")

        def persistent_load(self, pid):
            # ('storage', type, key, location, numel); only float32 here.
            _, _, name, _, _ = pid
            raw = archive.read(f"{prefix}data/{name}")
            return np.frombuffer(raw, dtype="<f4")

    state = Unpickler(archive.open(pkl)).load()
    return state[key] if key in state else state


def elu(x):
    return np.where(x > 0, x, np.expm1(np.minimum(x, 0)))


def softplus(x):
    # PyTorch's softplus: identity above 20.
    return np.where(x > 20, x, np.log1p(np.exp(np.minimum(x, 20))))


def conv_replicate(x, w, b):
    """x: frames x cin; w: cout x cin x k; returns frames x cout."""
    k = w.shape[2]
    pad = k // 2
    xp = np.concatenate([np.repeat(x[:1], pad, 0), x, np.repeat(x[-1:], pad, 0)], 0)
    frames = x.shape[0]
    out = np.zeros((frames, w.shape[0]), dtype=np.float64)
    for tap in range(k):
        out += xp[tap : tap + frames].astype(np.float64) @ w[:, :, tap].T.astype(np.float64)
    return out + b


def forward(state, x):
    h = x.astype(np.float64)
    for key in ("3", "6", "9", "12"):
        h = elu(conv_replicate(h, state[f"{key}.weight"], state[f"{key}.bias"].astype(np.float64)))
    for key in ("16", "19"):
        h = elu(h @ state[f"{key}.weight"].T.astype(np.float64) + state[f"{key}.bias"])
    return softplus(h @ state["22.weight"].T.astype(np.float64))


def main():
    ckpt, inp, frames, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
    state = load_state_dict(ckpt)
    x = np.fromfile(inp, dtype="<f4").reshape(frames, 69)
    y = forward(state, x).astype("<f4")
    y.tofile(out)


if __name__ == "__main__":
    main()
