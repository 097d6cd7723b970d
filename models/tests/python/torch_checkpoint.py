"""Writes a checkpoint in PyTorch's format without PyTorch, and a reference
forward pass of UnderPressure's network computed independently with numpy.

usage: torch_checkpoint.py OUT.pt INPUT.f32 REFERENCE.f32 FRAMES SEED [--wrong-shape]

OUT.pt is what `torch.save({"model": state_dict, "epoch": 1}, OUT.pt)` writes:
a zip archive with archive/data.pkl (protocol 2, tensors as
torch._utils._rebuild_tensor_v2 over persistent storages) and one file per
storage under archive/data/. INPUT.f32 holds FRAMES x 69 positions and
REFERENCE.f32 the FRAMES x 32 vGRFs, little-endian float32.
"""
import collections, io, pickle, sys, types, zipfile
import numpy as np

out, inp, ref, frames, seed = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5])
wrong = "--wrong-shape" in sys.argv
rng = np.random.default_rng(seed)

# The layers of the nn.Sequential with their state-dict keys (torch's uniform init bounds).
layers = []
for key, cin, cout in [(3, 69, 128), (6, 128, 128), (9, 128, 256), (12, 256, 256)]:
    k = 1 / np.sqrt(cin * 7)
    layers.append((f"{key}.weight", rng.uniform(-k, k, (cout, cin, 7)).astype(np.float32)))
    layers.append((f"{key}.bias", rng.uniform(-k, k, cout).astype(np.float32)))
for key in (16, 19):
    k = 1 / np.sqrt(256)
    layers.append((f"{key}.weight", rng.uniform(-k, k, (256, 256)).astype(np.float32)))
    layers.append((f"{key}.bias", rng.uniform(-k, k, 256).astype(np.float32)))
layers.append(("22.weight", rng.uniform(-1 / 16, 1 / 16, (32, 30 if wrong else 256)).astype(np.float32)))
state = collections.OrderedDict(layers)

# Stand-ins for the torch names the pickle refers to, so that pickle writes
# GLOBAL torch._utils _rebuild_tensor_v2 and torch FloatStorage as torch does.
torch = types.ModuleType("torch")
utils = types.ModuleType("torch._utils")
class FloatStorage:  # noqa: E301
    pass
FloatStorage.__module__ = "torch"
torch.FloatStorage = FloatStorage
def _rebuild_tensor_v2(*args):  # noqa: E302
    raise RuntimeError("never called: only pickled")
_rebuild_tensor_v2.__module__ = "torch._utils"
utils._rebuild_tensor_v2 = _rebuild_tensor_v2
torch._utils = utils
sys.modules["torch"], sys.modules["torch._utils"] = torch, utils

class Storage:
    def __init__(self, key, array):
        self.key, self.array = key, array

class Tensor:
    def __init__(self, storage, shape):
        self.storage, self.shape = storage, shape
    def __reduce__(self):
        strides = tuple(int(np.prod(self.shape[i + 1:])) for i in range(len(self.shape)))
        return (_rebuild_tensor_v2, (self.storage, 0, tuple(self.shape), strides, False, collections.OrderedDict()))

storages = []
tensors = collections.OrderedDict()
for name, array in state.items():
    s = Storage(str(len(storages)), np.ascontiguousarray(array))
    storages.append(s)
    tensors[name] = Tensor(s, array.shape)

class Pickler(pickle.Pickler):
    def persistent_id(self, obj):
        if isinstance(obj, Storage):
            return ("storage", FloatStorage, obj.key, "cpu", obj.array.size)
        return None

buf = io.BytesIO()
Pickler(buf, protocol=2).dump({"model": tensors, "epoch": 1})
with zipfile.ZipFile(out, "w", zipfile.ZIP_STORED) as z:
    z.writestr("archive/data.pkl", buf.getvalue())
    z.writestr("archive/byteorder", "little")
    z.writestr("archive/version", "3\n")
    for s in storages:
        z.writestr(f"archive/data/{s.key}", s.array.astype("<f4").tobytes())

# The reference forward pass, in float64: edge-replicated padding of 3, conv
# (cross-correlation), ELU; per frame FC + ELU twice; FC without bias; softplus.
x = rng.uniform(-1.0, 1.5, (frames, 69)).astype(np.float32)
x.astype("<f4").tofile(inp)
if wrong:
    sys.exit(0)
h = x.astype(np.float64).T  # channels x frames
elu = lambda v: np.where(v > 0, v, np.expm1(np.minimum(v, 0)))
for key in (3, 6, 9, 12):
    w, b = state[f"{key}.weight"].astype(np.float64), state[f"{key}.bias"].astype(np.float64)
    p = np.concatenate([np.repeat(h[:, :1], 3, 1), h, np.repeat(h[:, -1:], 3, 1)], 1)
    y = np.zeros((w.shape[0], frames))
    for k in range(7):
        y += w[:, :, k] @ p[:, k:k + frames]
    h = elu(y + b[:, None])
h = h.T
for key in (16, 19):
    h = elu(h @ state[f"{key}.weight"].astype(np.float64).T + state[f"{key}.bias"].astype(np.float64))
z = h @ state["22.weight"].astype(np.float64).T
f = np.where(z > 20, z, np.log1p(np.exp(np.minimum(z, 20))))
f.astype("<f4").tofile(ref)
print(frames, f.shape[1], float(f.mean()))
