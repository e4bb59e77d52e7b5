"""The person of a clip, scaled to the robot and set in the robot's ground frame.

Axes: the clip's up axis becomes z; the person faces +x at the first frame (forward = the hips'
left-to-right line × up), stands on z = 0 (the ground: the lowest the feet come, a low
percentile over the clip) with the midpoint of the feet at the origin. Lengths are scaled by
robot leg length / person leg length (hip to ankle along the bones plus the ankle's height over
the ground), so a step of the person is the same fraction of a leg on the robot. `--mirror`
reflects the person in its sagittal plane (y → −y) and swaps left and right.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robotd.retarget.bvh import Clip
from robotd.retarget.skeleton_map import SkeletonMap

# Share of the body mass per segment (Dempster's figures, rounded), between two roles' joints;
# the trunk runs from the pelvis to the head joint. Used for the person's CoM path.
_SEGMENTS = (("pelvis", "head", 0.578), ("head", "head", 0.081),
             ("left_hip", "left_knee", 0.1), ("right_hip", "right_knee", 0.1),
             ("left_knee", "left_ankle", 0.0465), ("right_knee", "right_ankle", 0.0465),
             ("left_ankle", "left_toe", 0.0145), ("right_ankle", "right_toe", 0.0145),
             ("left_shoulder", "left_elbow", 0.028), ("right_shoulder", "right_elbow", 0.028),
             ("left_elbow", "left_wrist", 0.022), ("right_elbow", "right_wrist", 0.022))


@dataclass(frozen=True)
class Person:
    """Role trajectories (frames × 3, robot-scaled metres in the ground frame) at times `t`."""

    t: np.ndarray
    parts: dict[str, np.ndarray]
    scale: float  # robot length per clip unit
    leg: float  # the person's leg length in clip units
    com: np.ndarray  # frames × 3, the person's estimated CoM (scaled)
    turns: dict[str, np.ndarray]  # role → frames × 3 × 3: its rotation since the first frame
    mirrored: bool = False
    speed: float = 1.0  # the clip plays this many times as fast (`t` is the robot's time)
    clip_t: np.ndarray | None = None  # the clip's own time [s] of each sample (held in pauses)

    def __getitem__(self, role: str) -> np.ndarray:
        return self.parts[role]


def _to_z_up(p: np.ndarray, up: str) -> np.ndarray:
    return p[..., [2, 0, 1]] if up == "y" else p


def leg_length(clip: Clip, m: SkeletonMap, z_up: np.ndarray, ground: float) -> float:
    """Hip to ankle along the rest pose's bones, plus the ankle's height over the ground standing
    flat (its 5th percentile; both legs averaged), in clip units."""
    out = []
    for side in ("left", "right"):
        hip, knee, ankle = (m.joints[f"{side}_{r}"] for r in ("hip", "knee", "ankle"))
        bones = (np.linalg.norm(clip.rest[knee] - clip.rest[hip])
                 + np.linalg.norm(clip.rest[ankle] - clip.rest[knee]))
        out.append(bones + max(0.0, float(np.percentile(z_up[:, ankle, 2], 5.0) - ground)))
    return float(np.mean(out))


def ground_height(z_up: np.ndarray, m: SkeletonMap) -> float:
    """The floor: a low percentile of the lowest foot point over the clip."""
    feet = [m.joints[f"{s}_{r}"] for s in ("left", "right") for r in ("ankle", "toe")]
    lowest = z_up[:, feet, 2].min(axis=1)
    return float(np.percentile(lowest, 2.0))


def ground_points(clip: Clip, m: SkeletonMap, robot_leg: float, *, first: int = 0,
                  mirror: bool = False) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Every frame of the clip, every joint, scaled to a robot whose leg is `robot_leg` m and set
    in the ground frame of frame `first` (z up, facing +x, the feet's midpoint at the origin,
    mirrored with `mirror`): (frames × joints × 3 m, the clip axes → ground axes 3 × 3, the
    scale in m per clip unit, the person's leg in clip units). The person and the studio's
    skeleton (`robotd studio --mocap`) are both drawn from it."""
    z_up = _to_z_up(clip.positions, m.up)
    ground = ground_height(z_up, m)
    leg = leg_length(clip, m, z_up, ground)
    scale = robot_leg / leg
    ref = z_up[first]
    lh, rh = ref[m.joints["left_hip"]], ref[m.joints["right_hip"]]
    left = (lh - rh)[:2]
    left = left / max(np.linalg.norm(left), 1e-9)
    forward = np.array([left[1], -left[0]])  # left × up
    rot = np.array([[forward[0], forward[1]], [left[0], left[1]]])  # rows: new x, new y
    feet0 = np.mean([ref[m.joints[f"{s}_{r}"]] for s in ("left", "right")
                     for r in ("ankle", "toe")], axis=0)
    out = np.empty_like(z_up)
    out[..., :2] = (z_up[..., :2] - feet0[:2]) @ rot.T
    out[..., 2] = z_up[..., 2] - ground
    out *= scale
    if mirror:
        out[..., 1] *= -1.0
    axes = np.zeros((3, 3))  # clip axes → ground axes
    axes[:2] = rot @ (np.eye(3)[[2, 0]] if m.up == "y" else np.eye(3)[[0, 1]])
    axes[2] = np.eye(3)[1] if m.up == "y" else np.eye(3)[2]
    if mirror:
        axes[1] *= -1.0
    return out, axes, scale, leg


def make_person(clip: Clip, m: SkeletonMap, robot_leg: float, *, first: int = 0,
                last: int | None = None, speed: float = 1.0, mirror: bool = False) -> Person:
    """The clip's frames [first, last) as a Person for a robot whose leg is `robot_leg` m,
    played `speed` times as fast."""
    points, axes, scale, leg = ground_points(clip, m, robot_leg, first=first, mirror=mirror)
    out = points[first:last]
    parts, turns = {}, {}
    for role, j in m.joints.items():
        if mirror:
            role = _swap(role)
        parts[role] = out[:, j]
        r = np.einsum("ab,fbc,dc->fad", axes, clip.rotations[first:last, j], axes)
        turns[role] = r @ r[0].T  # R(t) R(0)ᵀ: the turn since the start, in world axes
    # the toe's own end site, when the toe joint has one, marks the tip of the foot
    t = np.arange(len(out)) * clip.frame_time / speed
    clip_t = (first + np.arange(len(out))) * clip.frame_time
    return Person(t, parts, scale, leg, _com(parts), turns, mirror, speed, clip_t)


def padded(person: Person, before: float, after: float) -> Person:
    """The person standing still as in its first frame for `before` s and as in its last for
    `after` s: time for the CoM to move over the stance foot before a clip that starts with a
    step, and to settle after one that ends in one."""
    dt = float(person.t[1] - person.t[0])
    nb, na = int(round(before / dt)), int(round(after / dt))

    def pad(x: np.ndarray) -> np.ndarray:
        return np.concatenate([np.repeat(x[:1], nb, axis=0), x, np.repeat(x[-1:], na, axis=0)])

    t = np.arange(len(person.t) + nb + na) * dt
    return Person(t, {k: pad(v) for k, v in person.parts.items()}, person.scale, person.leg,
                  pad(person.com), {k: pad(v) for k, v in person.turns.items()},
                  person.mirrored, person.speed,
                  None if person.clip_t is None else pad(person.clip_t))


def _swap(role: str) -> str:
    if role.startswith("left_"):
        return "right_" + role[5:]
    if role.startswith("right_"):
        return "left_" + role[6:]
    return role


def _com(parts: dict[str, np.ndarray]) -> np.ndarray:
    total, weight = 0.0, 0.0
    for a, b, share in _SEGMENTS:
        if a in parts and b in parts:
            total = total + share * 0.5 * (parts[a] + parts[b])
            weight += share
    return total / weight
