"""A BVH clip: the skeleton and every joint's world position at every frame.

The file is parsed by `bvhio` (a maintained BVH reader: any channel order, any frame rate) after
robotd has checked it against `robotd.core.bounds` (size, joints, frames, the number of values on
every motion line, finite and bounded values, a frame time > 0): bvhio itself loops for ever on a
file cut short and keeps a Python object per joint and frame, so nothing reaches it unchecked. World
positions are computed here with numpy from bvhio's local poses (one pass per joint over all
frames).
"""

from __future__ import annotations

import math
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robotd.core.bounds import LIMITS
from robotd.core.errors import UserError
from robotd.core.yamlio import read_regular

_CHANNELS = {"Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"}
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


@dataclass(frozen=True)
class Clip:
    """A BVH clip in the file's own units and axes (positions `frames × joints × 3`).

    `names[j]` is joint j (end sites as `PARENT_end`), `parents[j]` its parent index (−1 for the
    root), `rest` the joint positions of the skeleton's rest pose (its offsets chained)."""

    path: Path
    names: list[str]
    parents: list[int]
    rest: np.ndarray  # joints × 3
    positions: np.ndarray  # frames × joints × 3
    rotations: np.ndarray  # frames × joints × 3 × 3 (world orientation of each joint)
    frame_time: float

    @property
    def frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def duration(self) -> float:
        return (self.frames - 1) * self.frame_time

    def index(self, name: str) -> int:
        return self.names.index(name)


def _fail(path: Path, line: int | None, message: str, got: str = "", expected: str = "") -> None:
    detail = ", ".join(d for d in (f"got {got}" if got else "",
                                   f"expected {expected}" if expected else "") if d)
    where = f"{path}:{line}" if line is not None else f"{path}"
    raise UserError(f"{where}: {message}" + (f" ({detail})" if detail else ""))


def _short(text: str, n: int = 40) -> str:
    return repr(text if len(text) <= n else text[:n] + "…")


@dataclass
class _Header:
    channels: int
    joints: int
    frames: int
    frame_time: float
    motion_line: int  # index (0-based) of the first motion data line


class _Cursor:
    """The next non-blank line's tokens of a BVH file (`i`: the lines read so far)."""

    def __init__(self, path: Path, lines: list[str]):
        self.path, self.lines, self.i = path, lines, 0

    def next_tokens(self) -> tuple[int, list[str]]:
        """The next non-blank line's number (1-based) and tokens; the file's end fails."""
        lines, n = self.lines, len(self.lines)
        while self.i < n:
            tokens = lines[self.i].split()
            self.i += 1
            if tokens:
                return self.i, tokens
        _fail(self.path, n, "file ends inside the hierarchy (cut short?)",
              expected="a HIERARCHY section, then MOTION, Frames:, Frame Time: and the frames")
        raise AssertionError

    def text(self, ln: int) -> str:
        """Line `ln` (1-based), shortened for a message."""
        return _short(self.lines[ln - 1].strip())


@dataclass
class _Tree:
    """What the hierarchy's lines have said so far."""

    names: set[str]
    depth: int = 0
    channels: int = 0
    joints: int = 1
    end_site: bool = False


def _tree_line(cur: _Cursor, tree: _Tree, ln: int, tokens: list[str]) -> bool:
    """Check one line of the hierarchy into `tree`; True once its root's block is closed."""
    path, head = cur.path, tokens[0]
    if head == "{":
        tree.depth += 1
        if tree.depth > LIMITS.yaml_depth:
            _fail(path, ln, "hierarchy nested too deep", f"depth {tree.depth}",
                  f"at most {LIMITS.yaml_depth}: limits.yaml_depth")
    elif head == "}":
        tree.depth -= 1
        tree.end_site = False
        if tree.depth == 0:
            return True
        if tree.depth < 0:
            _fail(path, ln, "unbalanced '}'")
    elif head == "JOINT":
        _joint(cur, tree, ln, tokens)
    elif head == "End":
        tree.end_site = True
    elif head == "OFFSET":
        if len(tokens) != 4 or not all(_finite(x, 1e6) for x in tokens[1:]):
            _fail(path, ln, "bad OFFSET", _short(" ".join(tokens[1:])), "three finite numbers")
    elif head == "CHANNELS":
        _channels(cur, tree, ln, tokens)
    else:
        _fail(path, ln, "unexpected line in the hierarchy", cur.text(ln),
              "JOINT, End Site, OFFSET, CHANNELS, { or }")
    return False


def _joint(cur: _Cursor, tree: _Tree, ln: int, tokens: list[str]) -> None:
    path = cur.path
    if len(tokens) != 2:
        _fail(path, ln, "a JOINT needs one name", cur.text(ln))
    tree.joints += 1
    if tree.joints > LIMITS.mocap_joints:
        _fail(path, ln, "too many joints", f"more than {LIMITS.mocap_joints}",
              f"at most {LIMITS.mocap_joints}: limits.mocap_joints")
    if tokens[1] in tree.names:
        _fail(path, ln, "joint name used twice", _short(tokens[1]), "unique joint names")
    tree.names.add(tokens[1])


def _channels(cur: _Cursor, tree: _Tree, ln: int, tokens: list[str]) -> None:
    path = cur.path
    if tree.end_site:
        _fail(path, ln, "an End Site has no channels")
    if len(tokens) < 2 or not tokens[1].isdigit() or int(tokens[1]) != len(tokens) - 2 \
            or not set(tokens[2:]) <= _CHANNELS or len(set(tokens[2:])) != len(tokens) - 2:
        _fail(path, ln, "bad CHANNELS", _short(" ".join(tokens[1:])),
              "a count, then that many distinct of " + " ".join(sorted(_CHANNELS)))
    tree.channels += int(tokens[1])


def _hierarchy(cur: _Cursor) -> _Tree:
    """HIERARCHY, ROOT and the root's block, checked."""
    path = cur.path
    ln, tokens = cur.next_tokens()
    if tokens != ["HIERARCHY"]:
        _fail(path, ln, "not a BVH file", cur.text(ln), "HIERARCHY first")
    ln, tokens = cur.next_tokens()
    if tokens[0] != "ROOT" or len(tokens) != 2:
        _fail(path, ln, "no ROOT joint", cur.text(ln), "ROOT NAME")
    tree = _Tree({tokens[1]})
    while not _tree_line(cur, tree, *cur.next_tokens()):
        pass
    return tree


def _motion_header(cur: _Cursor) -> tuple[int, float]:
    """MOTION, Frames: and Frame Time:, checked: the frame count and the frame time [s]."""
    path = cur.path
    ln, tokens = cur.next_tokens()
    if tokens != ["MOTION"]:
        _fail(path, ln, "no MOTION section after the hierarchy", cur.text(ln), "MOTION")
    ln, tokens = cur.next_tokens()
    if len(tokens) != 2 or tokens[0] != "Frames:" or not tokens[1].isdigit():
        _fail(path, ln, "bad frame count", cur.text(ln), "Frames: N")
    frames = int(tokens[1]) if len(tokens[1]) <= 12 else LIMITS.mocap_frames + 1
    if frames > LIMITS.mocap_frames:
        _fail(path, ln, "too many frames", f"{tokens[1][:12]}",
              f"at most {LIMITS.mocap_frames}: limits.mocap_frames")
    if frames < 2:
        _fail(path, ln, "too few frames", f"{frames}", "at least 2")
    ln, tokens = cur.next_tokens()
    if len(tokens) != 3 or tokens[:2] != ["Frame", "Time:"] or not _finite(tokens[2], 1e3):
        _fail(path, ln, "bad frame time", cur.text(ln), "Frame Time: SECONDS")
    frame_time = float(tokens[2])
    if not 1e-4 <= frame_time <= 1.0:
        _fail(path, ln, "frame time out of range", f"{frame_time:g} s",
              "0.0001 to 1 s (10 kHz to 1 Hz)")
    if frames * frame_time > 2 * LIMITS.choreography_seconds:
        _fail(path, ln, "clip too long", f"{frames * frame_time:g} s",
              f"at most {2 * LIMITS.choreography_seconds:g} s")
    return frames, frame_time


def _motion_lines(cur: _Cursor, frames: int, channels: int) -> None:
    """Exactly `frames` motion lines after the header, each of `channels` values."""
    path, lines, n = cur.path, cur.lines, len(cur.lines)
    data = [k for k in range(cur.i, n) if lines[k].strip()]
    if len(data) < frames:
        _fail(path, n, "file ends before its last frame (cut short?)",
              f"{len(data)} of {frames} frames", "the frame count the header gives")
    if len(data) > frames:
        _fail(path, data[frames] + 1, "more motion lines than the header's frame count",
              f"{len(data)} lines", f"{frames} (Frames:)")
    for k in data:
        values = lines[k].split()
        if len(values) != channels:
            _fail(path, k + 1, "wrong number of values on a motion line", f"{len(values)}",
                  f"{channels}: one per channel of the hierarchy")


def _scan(path: Path, lines: list[str]) -> _Header:
    """Checks the hierarchy's shape, the header and every motion line before bvhio reads it."""
    cur = _Cursor(path, lines)
    tree = _hierarchy(cur)
    frames, frame_time = _motion_header(cur)
    first = cur.i
    _motion_lines(cur, frames, tree.channels)
    return _Header(tree.channels, tree.joints, frames, frame_time, first)


def _finite(text: str, bound: float) -> bool:
    if not _NUMBER.match(text) or len(text) > LIMITS.number_digits:
        return False
    x = float(text)
    return math.isfinite(x) and abs(x) <= bound


def _check_values(path: Path, header: _Header, lines: list[str]) -> np.ndarray:
    rows = [k for k in range(header.motion_line, len(lines)) if lines[k].strip()]
    try:
        values = np.array([np.array(lines[k].split(), dtype=float) for k in rows])
    except ValueError:
        for k in rows:
            for tok in lines[k].split():
                if not _NUMBER.match(tok):
                    _fail(path, k + 1, "not a number on a motion line", _short(tok),
                          "numbers only")
        raise
    bad = ~np.isfinite(values) | (np.abs(values) > LIMITS.mocap_channel_value)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        _fail(path, rows[r] + 1, f"channel value out of range (value {c + 1} of the line)",
              f"{values[r, c]:g}", f"finite, |x| ≤ {LIMITS.mocap_channel_value:g}: "
              "limits.mocap_channel_value")
    return values


def read_bvh(path: str | Path) -> Clip:
    """Read and check a BVH file; raise UserError (one line: FILE:LINE: what, got, expected)."""
    try:
        import bvhio  # lazy: bvhio, the retarget extra
    except ImportError:
        raise UserError("reading a BVH clip needs bvhio: pip install 'robotd[retarget]'") from None

    path = Path(path)
    raw = read_regular(path, LIMITS.mocap_bytes, "mocap_bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    if "\0" in text:
        _fail(path, None, "binary data in the file", expected="a text BVH file")
    lines = text.splitlines()
    header = _scan(path, lines)
    _check_values(path, header, lines)
    # bvhio reads a path: it gets a copy of exactly the bytes checked above
    with tempfile.NamedTemporaryFile("w", suffix=".bvh", delete=False, encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")
        tmp = f.name
    try:
        bvh = bvhio.readAsBvh(tmp)
    except (SyntaxError, ValueError, IndexError) as exc:
        _fail(path, None, "not a BVH file bvhio can read", _short(str(exc)))
    finally:
        os.unlink(tmp)
    return _world(path, bvh)


def _world(path: Path, bvh) -> Clip:
    names, parents, local_p, local_q, rest = [], [], [], [], []
    stack = [(bvh.Root, -1)]
    while stack:
        joint, parent = stack.pop()
        idx = len(names)
        names.append(joint.Name)
        parents.append(parent)
        keys = joint.Keyframes
        local_p.append(np.array([[k.Position.x, k.Position.y, k.Position.z] for k in keys]))
        local_q.append(np.array([[k.Rotation.w, k.Rotation.x, k.Rotation.y, k.Rotation.z]
                                 for k in keys]))
        rest.append(np.array([joint.Offset.x, joint.Offset.y, joint.Offset.z]))
        if not joint.Children:
            names.append(f"{joint.Name}_end")
            parents.append(idx)
            frames = len(keys)
            local_p.append(np.tile([joint.EndSite.x, joint.EndSite.y, joint.EndSite.z],
                                   (frames, 1)))
            local_q.append(np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1)))
            rest.append(np.array([joint.EndSite.x, joint.EndSite.y, joint.EndSite.z]))
        stack.extend((c, idx) for c in reversed(joint.Children))
    frames = local_p[0].shape[0]
    world_p = np.zeros((frames, len(names), 3))
    world_r = np.zeros((frames, len(names), 3, 3))
    rest_w = np.zeros((len(names), 3))
    for j, parent in enumerate(parents):
        r = quat_matrix(local_q[j])
        if parent < 0:
            world_p[:, j] = local_p[j]
            world_r[:, j] = r
            rest_w[j] = 0.0
        else:
            world_p[:, j] = world_p[:, parent] + np.einsum("fab,fb->fa", world_r[:, parent],
                                                           local_p[j])
            world_r[:, j] = world_r[:, parent] @ r
            rest_w[j] = rest_w[parent] + rest[j]
    if not np.all(np.isfinite(world_p)):
        _fail(path, None, "the skeleton's positions are not finite")
    return Clip(path, names, parents, rest_w, world_p, world_r, float(bvh.FrameTime))


def quat_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (… × 3 × 3) of unit quaternions (… × 4, w x y z)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)
