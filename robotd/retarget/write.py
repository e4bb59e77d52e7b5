"""A plan written as an ordinary choreography file (generate, simulate, studio, the daemon and
the fleet play it as any other)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robotd.core.bounds import LIMITS
from robotd.retarget.feet import SIDES
from robotd.retarget.plan import Plan
from robotd.retarget.robot_parts import Parts

# Row weights (the solver's low level): the feet and the CoM carry the motion's balance and
# its steps; pelvis, head and hands its character, given way first.
WEIGHTS = {"foot": 3.0, "com": 3.0, "pelvis": 0.1, "head": 0.1, "hand": 0.1}
# The feet's gains (K_p 1/s², K_d 1/s: critically damped at 50 rad/s): five times as fast as
# the config's default track gains, so the whole-body balance the solver adds (its corrections,
# its CoM and tilt bounds) moves the swing foot off its path by a millimetre at most, and the
# foot is on the floor when its contact is made. (The contact anchors the sole where it is
# then: a foot that lags its track by 10 mm is held 10 mm in the air. At 30 rad/s some of an
# OP3's contacts were made 2–12 mm up and tilted; at 50, within 0.7 mm where no tick before
# held its pose.)
FOOT_GAINS = (2500.0, 100.0)


def _rows(t: np.ndarray, values: np.ndarray, digits: int = 5) -> list[str]:
    return [f"      - [{ti:.3f}, [{', '.join(f'{v:.{digits}f}' for v in row)}]]"
            for ti, row in zip(t, values, strict=True)]


def key_times(plan: Plan, rate: float, tracks: int) -> np.ndarray:
    """Keyframe times at `rate` Hz (fewer when the tracks together would pass
    limits.keyframes_total), always with the last sample."""
    duration = float(plan.t[-1])
    rate = min(rate, (LIMITS.keyframes_total - 2 * tracks) / max(tracks * duration, 1e-9))
    n = max(2, int(np.floor(duration * rate)) + 1)
    times = np.linspace(0.0, duration, n)
    return times


def choreography_text(plan: Plan, parts: Parts, name: str, source: str, key_rate: float,
                      kinematic: bool, hold: float = 2.0) -> str:
    n_tracks = 3 + len(plan.hands) + (plan.head_rpy is not None) + 1
    tk = key_times(plan, key_rate, n_tracks)
    idx = np.clip(np.searchsorted(plan.t, tk - 1e-9), 0, len(plan.t) - 1)
    head = [f"# Retargeted by robotd from {source}" + (" (kinematic only: the person's own CoM,"
                                                        " no preview; play it with "
                                                        "--no-consistency)" if kinematic
                                                        else ""),
            f"name: {name}", f"hold: {hold:g}", "tracks:"]
    out = head
    for side in SIDES:
        f = plan.feet[side]
        vals = np.column_stack([f.xyz[idx], np.zeros((len(idx), 2)), f.yaw[idx]])
        out += [f"  {side}_foot:", f"    target: {parts.feet[side].frame}", "    kind: pose",
                "    values: absolute", "    interpolation: spline",
                f"    weight: {WEIGHTS['foot']:g}",
                f"    gains: {{kp: {FOOT_GAINS[0]:g}, kd: {FOOT_GAINS[1]:g}}}",
                "    keyframes:"] + _rows(tk, vals)
    out += ["  com:", "    kind: com", "    values: absolute", "    interpolation: spline",
            f"    weight: {WEIGHTS['com']:g}", "    keyframes:"] + _rows(tk, plan.com[idx])
    out += ["  pelvis:", f"    target: {parts.pelvis}", "    kind: orientation",
            "    values: relative", "    interpolation: spline",
            f"    weight: {WEIGHTS['pelvis']:g}", "    keyframes:"]
    out += _rows(tk, plan.pelvis_rpy[idx])
    if plan.head_rpy is not None:
        out += ["  head:", f"    target: {parts.head}", "    kind: orientation",
                "    values: relative", "    interpolation: spline",
                f"    weight: {WEIGHTS['head']:g}", "    keyframes:"]
        out += _rows(tk, plan.head_rpy[idx])
    for side, rel in plan.hands.items():
        # the hand's offset from the pelvis, carried along with the CoM's travel
        carried = rel[idx] + (plan.com[idx] - plan.com[0])
        out += [f"  {side}_hand:", f"    target: {parts.hands[side]}", "    kind: position",
                "    values: relative", "    interpolation: spline",
                f"    weight: {WEIGHTS['hand']:g}", "    keyframes:"] + _rows(tk, carried)
    out.append("contacts:")
    for t, side, down in plan.events:
        out.append(f"  - {{t: {t:.3f}, contact: {parts.feet[side].name}, "
                   f"active: {'true' if down else 'false'}}}")
    if not plan.events:
        out[-1] = "contacts: []"
    return "\n".join(out) + "\n"


def write_choreography(path: str | Path, text: str) -> None:
    Path(path).write_text(text, encoding="utf-8")
