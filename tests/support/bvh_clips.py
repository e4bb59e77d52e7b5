"""Small synthetic BVH clips for the retargeting tests: a CMU-named skeleton (y up, facing +z,
units of about 5.6 cm like CMU's) and motions made from its channels."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

# name, parent, offset (the CMU layout of tests/data/mocap, fewer spine joints)
JOINTS = [
    ("Hips", None, (0, 0, 0)),
    ("LeftHip", "Hips", (1.2, -1.6, 0.0)),
    ("LeftKnee", "LeftHip", (0.0, -7.3, 0.0)),
    ("LeftAnkle", "LeftKnee", (0.0, -6.9, 0.0)),
    ("LeftToe", "LeftAnkle", (0.0, -1.2, 2.2)),
    ("RightHip", "Hips", (-1.2, -1.6, 0.0)),
    ("RightKnee", "RightHip", (0.0, -7.3, 0.0)),
    ("RightAnkle", "RightKnee", (0.0, -6.9, 0.0)),
    ("RightToe", "RightAnkle", (0.0, -1.2, 2.2)),
    ("Chest", "Hips", (0.0, 4.0, 0.0)),
    ("Head", "Chest", (0.0, 5.0, 0.0)),
    ("LeftShoulder", "Chest", (3.0, 3.0, 0.0)),
    ("LeftElbow", "LeftShoulder", (0.0, -4.2, 0.0)),
    ("LeftWrist", "LeftElbow", (0.0, -3.3, 0.0)),
    ("RightShoulder", "Chest", (-3.0, 3.0, 0.0)),
    ("RightElbow", "RightShoulder", (0.0, -4.2, 0.0)),
    ("RightWrist", "RightElbow", (0.0, -3.3, 0.0)),
]
HIP_HEIGHT = 1.6 + 7.3 + 6.9 + 1.2  # the toe's offset puts the toe 1.2 below the ankle

Motion = Callable[[float], dict[str, tuple[float, float, float]]]


def _children(name: str) -> list[str]:
    return [j for j, p, _ in JOINTS if p == name]


def write_clip(path: Path, motion: Motion, seconds: float, rate: float = 120.0,
               order: str = "ZXY", names: dict[str, str] | None = None) -> Path:
    """Write a clip: `motion(t)` gives {"Hips_pos": (x, y, z), joint: (rx, ry, rz) degrees}
    (missing: 0); rotations written in `order` (intrinsic, as BVH means it); `names` renames
    joints (a map test's own skeleton)."""
    names = names or {}
    lines = ["HIERARCHY"]
    order_ch = [f"{axis}rotation" for axis in order]

    def emit(name: str, depth: int) -> None:
        pad = "  " * depth
        off = next(o for j, _, o in JOINTS if j == name)
        kind = "ROOT" if depth == 0 else "JOINT"
        lines.append(f"{pad}{kind} {names.get(name, name)}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {off[0]:.4f} {off[1]:.4f} {off[2]:.4f}")
        ch = (["Xposition", "Yposition", "Zposition"] if depth == 0 else []) + order_ch
        lines.append(f"{pad}  CHANNELS {len(ch)} {' '.join(ch)}")
        kids = _children(name)
        for c in kids:
            emit(c, depth + 1)
        if not kids:
            lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET 0 0 1.0",
                          f"{pad}  }}"])
        lines.append(f"{pad}}}")

    emit("Hips", 0)
    frames = int(round(seconds * rate)) + 1
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {1 / rate:.7f}"]
    walk = []

    def collect(name: str) -> None:
        walk.append(name)
        for c in _children(name):
            collect(c)

    collect("Hips")
    for k in range(frames):
        m = motion(k / rate)
        row = list(m.get("Hips_pos", (0.0, HIP_HEIGHT, 0.0)))
        for j in walk:
            rx, ry, rz = m.get(j, (0.0, 0.0, 0.0))
            row += [{"X": rx, "Y": ry, "Z": rz}[a] for a in order]
        lines.append(" ".join(f"{v:.5f}" for v in row))
    path.write_text("\n".join(lines) + "\n")
    return path


def _bump(t: float, t0: float, t1: float) -> float:
    """0 outside [t0, t1], a smooth sin² bump to 1 in the middle."""
    if not t0 < t < t1:
        return 0.0
    return float(np.sin(np.pi * (t - t0) / (t1 - t0)) ** 2)


def lift_left(t: float) -> dict:
    """Stand, lift the left foot (hip and knee flexed) between 1.0 and 1.8 s, stand."""
    b = _bump(t, 1.0, 1.8)
    return {"LeftHip": (-35.0 * b, 0.0, 0.0), "LeftKnee": (60.0 * b, 0.0, 0.0),
            "LeftAnkle": (-25.0 * b, 0.0, 0.0)}


def lift_left_turning(t: float) -> dict:
    """`lift_left`, the left leg turning 40° out about the vertical while the foot is up (and
    staying turned): a quick twist of the swing foot."""
    m = lift_left(t)
    s = float(np.clip((t - 1.1) / 0.5, 0.0, 1.0))
    m["LeftHip"] = (m["LeftHip"][0], 40.0 * s * s * (3.0 - 2.0 * s), 0.0)
    return m


def hop(t: float) -> dict:
    """Stand, hop straight up 3 units (about 17 cm) between 1.0 and 1.4 s, stand."""
    return {"Hips_pos": (0.0, HIP_HEIGHT + 3.0 * _bump(t, 1.0, 1.4), 0.0)}


def stand(t: float) -> dict:
    return {}
