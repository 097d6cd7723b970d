"""Independent reimplementation of the published UnderPressure preprocessing of one take.

usage: published_preprocess.py RAW_DIR SUBJECT TAKE OUT_PREFIX

Written from the published formulas alone (no published code was read or
adapted), with numpy and the standard library, as a cross-check of underfoot's
Rust pipeline. Every array is float32, as PyTorch computes by default, so the
rounding matches what the published pipeline produces closely.

Inputs (the UnderPressure raw layout): RAW_DIR/subjects.csv,
RAW_DIR/SUBJECT/xsens.mvnx/TAKE.mvnx, .../moticon.txt/TAKE.txt and
.../sync.csv/TAKE.csv. Outputs, little-endian raw arrays over n frames at 100 Hz:
  OUT_PREFIX.positions.f32     n x 23 x 3  metres, Z up
  OUT_PREFIX.orientations.f32  n x 23 x 4  global quaternions w, x, y, z
  OUT_PREFIX.vgrf.f32          n x 2 x 16  body-weight fractions, left foot first
  OUT_PREFIX.contacts.u8       n x 4       left heel, left toe, right heel, right toe
  OUT_PREFIX.json              {"frames": n, "insole_size": s, "weight_kg": w}
Exit code 3 when the insole size is neither 4 nor 6; 1 on any other problem.
"""
import csv, json, os, re, sys
import xml.etree.ElementTree as ET
import numpy as np

F = np.float32
NS = "{http://www.xsens.com/mvn/mvnx}"
INSOLE_RATE = 100.0
PARENTS = [-1, 0, 1, 2, 3, 4, 5, 4, 7, 8, 9, 4, 11, 12, 13, 0, 15, 16, 17, 0, 19, 20, 21]
# Cell areas in cm², cells 1..16, for the only two insole sizes the publication covers.
AREAS = {
    4: [9.461907386779785, 8.415483474731445, 10.215210914611816, 10.031301498413086,
        10.03982162475586, 9.951156616210938, 13.936635971069336, 13.902280807495117,
        11.974284172058105, 9.510015487670898, 9.57705020904541, 9.693796157836914,
        7.969557762145996, 7.802539825439453, 9.645974159240723, 5.009629726409912],
    6: [11.304717063903809, 10.080912590026855, 12.208270072937012, 11.987248420715332,
        11.995275497436523, 11.900033950805664, 16.465539932250977, 16.648794174194336,
        14.309170722961426, 11.36436939239502, 11.437858581542969, 11.5789794921875,
        9.409321784973145, 9.276507377624512, 11.4599609375, 5.939790725708008],
}


class Failure(Exception):
    def __init__(self, message, code=1):
        super().__init__(message)
        self.code = code


def lerp(a, b, w):
    # torch.lerp's two-sided form: exact at both ends, and it rounds differently
    # from a + w * (b - a) for w >= 0.5.
    return np.where(w < F(0.5), a + w * (b - a), b - (b - a) * (F(1) - w)).astype(F)


def subject_row(raw, subject):
    with open(os.path.join(raw, "subjects.csv"), newline="", encoding="utf-8-sig") as f:
        for row in csv.DictReader(f):
            if row.get("Id", "").strip() == subject:
                try:
                    size = float(row["Insoles Size"])
                    weight = float(row["Weight"])
                except (KeyError, ValueError) as e:
                    raise Failure(f"subjects.csv: bad row for {subject}: {e}")
                return size, weight
    raise Failure(f"subjects.csv: no subject {subject!r}")


def read_mvnx(path):
    root = ET.parse(path).getroot()
    subject = root.find(NS + "subject")
    frames = None if subject is None else subject.find(NS + "frames")
    if frames is None:
        raise Failure(f"{path}: no subject/frames element")
    rate = float(subject.get("frameRate"))
    children = frames.findall(NS + "frame")
    if len(children) < 5:
        raise Failure(f"{path}: {len(children)} frames, need 3 calibration frames and motion")

    def values(frame, name, count):
        el = frame.find(NS + name)
        if el is None or el.text is None:
            raise Failure(f"{path}: frame {frame.get('index')} has no {name}")
        v = np.array([float(t) for t in el.text.split()], dtype=F)
        if v.size != 23 * count:
            raise Failure(f"{path}: {name} holds {v.size} values, expected {23 * count}")
        return v.reshape(23, count)

    # Frame 0 is the identity-pose calibration frame: its positions are the skeleton.
    rest = values(children[0], "position", 3)
    skeleton = (rest - rest[0]).astype(F)
    motion = children[3:]
    quats = np.stack([values(fr, "orientation", 4) for fr in motion])
    traj = np.stack([values(fr, "position", 3)[0] for fr in motion])
    return rate, skeleton, quats, traj


def read_pressures(path):
    header, rows = None, []
    with open(path, encoding="utf-8") as f:
        for line in f:
            line = line.rstrip("\r\n")
            if line.startswith("#"):
                if line[1:].lstrip().startswith("time"):
                    header = line[1:].lstrip().split("\t")
            elif line.strip():
                rows.append(line.split("\t"))
    if header is None:
        raise Failure(f"{path}: no '# time' column header line")
    if not rows:
        raise Failure(f"{path}: no data rows")
    cols = {}
    for i, name in enumerate(header):
        m = re.fullmatch(r"(?:External Input )?(left|right) pressure (\d+)\s*(?:\[.*\])?", name.strip())
        if m and 1 <= int(m.group(2)) <= 16:
            cols[(m.group(1), int(m.group(2)))] = i
    sides = []
    for side in ("left", "right"):
        missing = [c for c in range(1, 17) if (side, c) not in cols]
        if missing:
            raise Failure(f"{path}: no column '{side} pressure {missing[0]}'")
        idx = [cols[(side, c)] for c in range(1, 17)]
        # Short rows (trailing empty fields dropped) read as missing values.
        data = np.array([[float(r[i]) if i < len(r) and r[i].strip() else np.nan for i in idx]
                         for r in rows], dtype=F)
        sides.append(fill_missing(data, f"{path}: {side}"))
    return sides


def fill_missing(v, what):
    v = v.copy()
    for c in range(v.shape[1]):
        col = v[:, c]
        valid = np.flatnonzero(~np.isnan(col))
        if valid.size == 0:
            raise Failure(f"{what} pressure {c + 1} has no value at all")
        # The ends always take the first and last valid values, so every gap is inner.
        col[0], col[-1] = col[valid[0]], col[valid[-1]]
        valid = np.flatnonzero(~np.isnan(col))
        for a, b in zip(valid[:-1], valid[1:]):
            if b - a > 1:
                r = np.arange(a + 1, b)
                w = (r - a).astype(F) / F(b - a)
                col[a + 1:b] = lerp(col[a], col[b], w)
    return v


def read_sync(path):
    out = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            out[row["obj"].strip()] = (int(row["start"]), int(row["stop"]))
    for need in ("mocap", "left_insole", "right_insole"):
        if need not in out:
            raise Failure(f"{path}: no row {need!r}")
    return out


def fractional(start, stop, n, length, what):
    k = np.arange(n, dtype=F)
    idx = (k / F(n)) * F(stop - start) + F(start)
    lo = np.floor(idx).astype(np.int64)
    if n <= 0 or lo.min() < 0 or lo.max() > length - 1:
        raise Failure(f"sync: {what} frames {start}..{stop} fall outside its {length} frames")
    hi = np.minimum(np.ceil(idx).astype(np.int64), length - 1)
    return lo, hi, np.fmod(idx, F(1)).astype(F)


def slerp(q0, q1, w):
    w = w[:, None]
    d = np.clip(np.sum(q0 * q1, axis=-1), F(-1), F(1))
    q0 = np.sign(d)[..., None] * q0  # the shorter arc
    d = np.abs(d)
    angle = np.arccos(d)
    theta = w * angle
    with np.errstate(divide="ignore", invalid="ignore"):
        wy = np.where(angle <= F(1e-20), np.broadcast_to(w, angle.shape), np.sin(theta) / np.sin(angle))
    wx = np.cos(theta) - d * wy
    return (wx[..., None] * q0 + wy[..., None] * q1).astype(F)


def rotation(q):
    w, x, y, z = (q[..., i] for i in range(4))
    two = F(2)
    return np.stack([
        np.stack([1 - two * (y * y + z * z), two * (x * y - w * z), two * (x * z + w * y)], -1),
        np.stack([two * (x * y + w * z), 1 - two * (x * x + z * z), two * (y * z - w * x)], -1),
        np.stack([two * (x * z - w * y), two * (y * z + w * x), 1 - two * (x * x + y * y)], -1),
    ], -2).astype(F)


def forward_kinematics(skeleton, quats, traj):
    # Global orientations rotate identity-pose offsets directly: converting to
    # local rotations and back, as the publication does, only adds rounding.
    R = rotation(quats)
    pos = np.zeros(quats.shape[:2] + (3,), dtype=F)
    for j, p in enumerate(PARENTS):
        if p >= 0:
            offset = (skeleton[j] - skeleton[p]).astype(F)
            pos[:, j] = pos[:, p] + np.einsum("nij,j->ni", R[:, p], offset)
    return (pos + traj[:, None, :]).astype(F)


def contacts(vgrf):
    n = vgrf.shape[0]
    x = np.arange(-2, 3, dtype=F)
    kernel = np.exp(F(-0.5) * (x / F(1.667)) ** 2).astype(F)
    kernel = kernel / kernel.sum()
    padded = np.concatenate([vgrf[:1], vgrf[:1], vgrf, vgrf[-1:], vgrf[-1:]])
    smooth = np.zeros_like(vgrf)
    for t, k in enumerate(kernel):
        smooth = smooth + k * padded[t:t + n]
    foot = smooth.sum(-1)                      # n x 2
    total = foot.sum(-1, keepdims=True)        # both feet: the body's load
    heel = smooth[..., 0:4].sum(-1)
    toe = smooth[..., 8:16].sum(-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.nan_to_num(total / (heel + toe))
    # Rescaling by the total load lets a barely loaded foot's locations pass the
    # location threshold; the foot threshold keeps it out.
    loc = np.stack([heel * ratio, toe * ratio], -1)  # n x 2 x 2
    labels = (foot[..., None] >= F(0.10)) & (loc >= F(0.05))
    labels = labels.reshape(n, 4)
    # Iterated 11-frame majority: converges to a signal it leaves unchanged.
    for _ in range(n + 1):
        p = np.concatenate([np.repeat(labels[:1], 5, 0), labels, np.repeat(labels[-1:], 5, 0)]).astype(F)
        c = np.concatenate([np.zeros((1, 4), F), np.cumsum(p, 0, dtype=F)])
        new = (c[11:] - c[:-11]) / F(11) > F(0.5)
        if np.array_equal(new, labels):
            return labels.astype(np.uint8)
        labels = new
    raise Failure("contact filtering did not converge")


def main(raw, subject, take, out):
    size, weight = subject_row(raw, subject)
    if size not in AREAS:
        raise Failure(f"{subject}: insole size {size:g} has no published cell areas (only 4 and 6)", 3)
    size = int(size)
    base = os.path.join(raw, subject)
    rate, skeleton, quats, traj = read_mvnx(os.path.join(base, "xsens.mvnx", take + ".mvnx"))
    left, right = read_pressures(os.path.join(base, "moticon.txt", take + ".txt"))
    sync = read_sync(os.path.join(base, "sync.csv", take + ".csv"))

    m0, m1 = sync["mocap"]
    # Python's round (half to even), on the float64 quotient, fixes the length.
    n = round((m1 - m0) * INSOLE_RATE / rate)
    lo, hi, w = fractional(m0, m1, n, len(quats), "mocap")
    q = slerp(quats[lo], quats[hi], w)
    t = lerp(traj[lo], traj[hi], w[:, None])
    positions = forward_kinematics(skeleton, q, t)

    pressures = []
    for side, data in (("left_insole", left), ("right_insole", right)):
        lo, hi, w = fractional(*sync[side], n, len(data), side)
        pressures.append(lerp(data[lo], data[hi], w[:, None]))
    # The divisor is formed in float64 and rounded once, as a Python scalar
    # divisor of a float32 tensor is.
    vgrf = (np.array(AREAS[size], dtype=F) * np.stack(pressures, 1) / F(9.81 * weight)).astype(F)
    labels = contacts(vgrf)

    for name, arr in (("positions.f32", positions), ("orientations.f32", q),
                      ("vgrf.f32", vgrf), ("contacts.u8", labels)):
        arr.astype(arr.dtype.newbyteorder("<")).tofile(f"{out}.{name}")
    with open(out + ".json", "w") as f:
        json.dump({"frames": n, "insole_size": size, "weight_kg": weight}, f)


if __name__ == "__main__":
    if len(sys.argv) != 5:
        sys.exit(__doc__.split("\n\n")[1])
    try:
        main(*sys.argv[1:])
    except Failure as e:
        print(f"published_preprocess: {e}", file=sys.stderr)
        sys.exit(e.code)
    except (OSError, ET.ParseError, ValueError, KeyError, TypeError) as e:
        print(f"published_preprocess: {type(e).__name__}: {e}", file=sys.stderr)
        sys.exit(1)
