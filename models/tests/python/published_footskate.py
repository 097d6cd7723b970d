"""The published footskate cleanup's formulas (footskate.py, anim.py, util.py of
InterDigitalInc/UnderPressure), computed independently in numpy from their
definitions, for tests/footskate_reference.rs: forward kinematics of the
extended skeleton through local rotations and homogeneous matrices composed
down the chain, the contact ranges (nonzero_ranges), the range weights
(sigmoid_like / weights with a margin), the targets, the quaternion, trajectory
and contact losses, the MSLE, the foot-height regression and the Gaussian
moving average with replicate padding.

Usage: published_footskate.py IN.json OUT.json
IN: {"angles": [F][23][4] (w,x,y,z, global), "skeleton": [23][3] (global rest
positions), "trajectory": [F][3], "contacts": [F][4] (left heel, left toe,
right heel, right toe), "margin": m, "moved_angles", "moved_trajectory",
"vgrf_a": [..], "vgrf_b": [..], "series": [N]}
"""
import json
import math
import sys

import numpy as np

# The published topology, in MVN segment order (pelvis, L5, L3, T12, T8, neck,
# head, right arm x4, left arm x4, right leg x4, left leg x4).
PARENTS = [-1, 0, 1, 2, 3, 4, 5, 4, 7, 8, 9, 4, 11, 12, 13, 0, 15, 16, 17, 0, 19, 20, 21]
# Contact joints (published order foot/ankle x left/right, here ours): left
# heel under left_ankle (21), left toe under left_foot (22), right heel under
# right_ankle (17), right toe under right_foot (18).
CONTACT_PARENTS = [21, 22, 17, 18]
EXT_PARENTS = PARENTS + CONTACT_PARENTS
FH_COEFFS = [0.096244677901268, 0.5001924633979797]  # foot (toe), ankle (heel)
FRAMERATE = 100


def to_so3(q):
    w, x, y, z = q
    x2, y2, z2 = 2 * x, 2 * y, 2 * z
    wx, xx = w * x2, x * x2
    wy, xy, yy = w * y2, x * y2, y * y2
    wz, xz, yz, zz = w * z2, x * z2, y * z2, z * z2
    return np.array([
        [1 - (yy + zz), xy - wz, xz + wy],
        [xy + wz, 1 - (xx + zz), yz - wx],
        [xz - wy, yz + wx, 1 - (xx + yy)],
    ])


def fk(angles, skeleton, trajectory, parents):
    """anim.FK: local rotations R_p^T R_j, local offsets s_j - s_p, 4x4
    matrices composed from the root down; positions plus the trajectory."""
    frames, joints = angles.shape[0], len(parents)
    out = np.zeros((frames, joints, 3))
    for f in range(frames):
        rot = [to_so3(angles[f, j]) for j in range(joints)]
        glob = [None] * joints
        for j in range(joints):
            p = parents[j]
            local = np.eye(4)
            if p < 0:
                local[:3, :3] = rot[j]
                local[:3, 3] = skeleton[j]
                glob[j] = local
            else:
                local[:3, :3] = rot[p].T @ rot[j]
                local[:3, 3] = skeleton[j] - skeleton[p]
                glob[j] = glob[p] @ local
            out[f, j] = glob[j][:3, 3] + trajectory[f]
    return out


def nonzero_ranges(x):
    """util.nonzero_ranges of one boolean series: [start, stop) runs."""
    x = np.asarray(x, dtype=bool)
    dx = np.diff(x.astype(int), prepend=int(not x[0]), append=int(not x[-1])) != 0
    idx = np.nonzero(dx)[0]
    pairs = list(zip(idx[:-1], idx[1:]))
    return [(int(a), int(b)) for a, b in pairs[(0 if x[0] else 1)::2]]


def sigmoid_like(x, degree=2):
    m = (x > 0.5).astype(float)
    s = 1 - 2 * m
    return m + 0.5 * s * (2 * (m + s * x)) ** degree


def weights(t, m):
    w = sigmoid_like(np.arange(m) / (m - 1), degree=2)
    if t >= 2 * m:
        return np.concatenate([w, np.ones(t - 2 * m), 1 - w])
    return np.concatenate([w[: t // 2 + t % 1], (1 - w)[-t // 2:]])


def gma(series, size, std):
    x = 0.5 * (1 + np.arange(-size, size, 2.0))
    kernel = 1 / (std * math.sqrt(math.tau)) * np.exp(-0.5 * (x / std) ** 2)
    left = (size - size % 2) // 2
    right = size - left - 1
    padded = np.concatenate([[series[0]] * left, series, [series[-1]] * right])
    kernel = kernel * (len(kernel) / kernel.sum())
    windows = np.stack([padded[i:i + size] for i in range(len(series))])
    return (kernel * windows).mean(axis=-1)


def main():
    data = json.load(open(sys.argv[1]))
    angles = np.array(data["angles"], dtype=np.float64)
    skeleton = np.array(data["skeleton"], dtype=np.float64)
    trajectory = np.array(data["trajectory"], dtype=np.float64)
    contacts = np.array(data["contacts"], dtype=bool)
    margin = int(data["margin"])
    frames = angles.shape[0]

    # Feet.extend with regressed heights: foot length = mean over sides of
    # |foot - ankle| in the rest skeleton.
    lengths = [np.linalg.norm(skeleton[22] - skeleton[21]), np.linalg.norm(skeleton[18] - skeleton[17])]
    length = float(np.mean(lengths))
    toe_h, heel_h = length * FH_COEFFS[0], length * FH_COEFFS[1]
    heights = [heel_h, toe_h, heel_h, toe_h]
    ext_skeleton = np.concatenate(
        [skeleton, np.array([skeleton[p] + np.array([0, 0, -h]) for p, h in zip(CONTACT_PARENTS, heights)])]
    )
    # Contact joints: identity local rotation, so their global angle is their parent's.
    ext_angles = np.concatenate([angles, angles[:, CONTACT_PARENTS]], axis=1)
    positions = fk(ext_angles, ext_skeleton, trajectory, EXT_PARENTS)

    ranges, targets = [], []
    for loc in range(4):
        for a, b in nonzero_ranges(contacts[:, loc]):
            xy = positions[(a + b) // 2, 23 + loc, :2]
            ranges.append([loc, a, b])
            targets.append([float(xy[0]), float(xy[1]), 0.0])

    def losses(ang, traj):
        # Quaternion loss over the extended body's 27 joints (the contact
        # joints' own quaternions are unit and never move).
        ext = np.concatenate([ang, angles[:, CONTACT_PARENTS] / np.linalg.norm(angles[:, CONTACT_PARENTS], axis=-1, keepdims=True)], axis=1)
        q = float(((np.linalg.norm(ext, axis=-1) - 1) ** 2).mean())
        v0 = np.diff(trajectory, axis=0) * FRAMERATE
        v = np.diff(traj, axis=0) * FRAMERATE
        t = float(((v - v0) ** 2).sum(axis=-1).mean())
        unit = ang / np.linalg.norm(ang, axis=-1, keepdims=True)
        ext_unit = np.concatenate([unit, unit[:, CONTACT_PARENTS]], axis=1)
        pos = fk(ext_unit, ext_skeleton, traj, EXT_PARENTS)
        c = 0.0
        for (loc, a, b), target in zip(ranges, targets):
            d2 = ((pos[a:b, 23 + loc] - np.array(target)) ** 2).sum(axis=-1)
            c += float((weights(b - a, margin) * d2).mean())
        return {"quaternion": q, "trajectory": t, "contact": c}

    moved = losses(np.array(data["moved_angles"]), np.array(data["moved_trajectory"]))
    a, b = np.array(data["vgrf_a"]), np.array(data["vgrf_b"])
    msle = float(((np.log(a + 1) - np.log(b + 1)) ** 2).mean())
    out = {
        "foot_heights": {"heel_m": heel_h, "toe_m": toe_h},
        "positions": positions.reshape(-1).tolist(),
        "ranges": ranges,
        "targets": targets,
        "weights": {str(t): weights(t, margin).tolist() for t in [1, 2, 3, 4, 7, 9, 10, 11, 25]},
        "losses": moved,
        "msle": msle,
        "gma": gma(np.array(data["series"], dtype=np.float64), 15, 3.0).tolist(),
    }
    json.dump(out, open(sys.argv[2], "w"))


if __name__ == "__main__":
    main()
