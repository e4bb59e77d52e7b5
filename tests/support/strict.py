"""Running a motion tick by tick and measuring what it kept of its strict constraints (the
tests of the strict solver share these)."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from robotd.choreography import Choreography, load_choreography
from robotd.model.robot import Robot
from robotd.motion.audit import StrictAudit
from robotd.motion.motion import Motion
from robotd.solver import SolverParams

DRIFT = 5e-4  # m: every active contact frame within this of where it was placed


@dataclass(frozen=True)
class LiveTarget:
    """A target sent while the motion runs, as the socket's `target` does."""

    t: float  # s of choreography time
    track: str
    value: Sequence[float]
    duration: float


def write_choreography(path: Path, tracks: dict, hold: float = 0.3, **extra) -> Path:
    """A choreography file of these tracks (TrackSpec fields by name)."""
    path.write_text(yaml.safe_dump({"name": path.stem, "hold": hold, "tracks": tracks, **extra},
                                   sort_keys=False))
    return path


def run(robot: Robot, choreography: Choreography, params: SolverParams,
        duration: float | None = None, live: Sequence[LiveTarget] = (),
        late: Sequence[float] = ()) -> StrictAudit:
    """The motion planned as `robotd generate` and the daemon do, live targets sent on the way,
    every tick audited. `late`: each tick's step in periods, in turn (a loop held up by a busy
    machine steps over the time that passed: 2 after a skipped period); 1 throughout when empty."""
    motion = Motion(robot, choreography, params)
    audit = StrictAudit()
    pending = sorted(live, key=lambda x: x.t)
    end = duration if duration is not None else choreography.duration
    k = 0
    while motion.t < end - 0.5 * params.dt:
        while pending and pending[0].t <= motion.t + 1e-12:
            x = pending.pop(0)
            motion.set_target(x.track, x.value, x.duration)
        step = late[k % len(late)] * params.dt if late else None
        audit.add(motion, motion.step(step))
        k += 1
    return audit


def assert_strict(audit: StrictAudit, where: str) -> None:
    """Every integrated tick valid, the clamp never on a contact chain, contacts within DRIFT."""
    assert audit.invalid_integrated == 0, f"{where}: {audit.lines()}"
    assert audit.chain_clamps == 0, f"{where}: {audit.lines()}"
    assert audit.max_drift <= DRIFT, f"{where}: {audit.lines()}"


def load(path: Path, robot: Robot) -> Choreography:
    return load_choreography(path, robot)


def straight_poppy(shipped: Path, out: Path, bend: float, rate_hz: int) -> Path:
    """configs/poppy_humanoid.yaml standing with its legs nearly straight (hip −bend, knee
    2·bend, ankle −bend in the sagittal plane; its knee ranges end at straight legs, so they
    reach their range as the body moves), ticking at `rate_hz`: a Poppy as pypot runs it."""
    text = shipped.read_text()
    for name, value in dict(l_hip_y=-bend, l_knee_y=2 * bend, l_ankle_y=-bend, r_hip_y=bend,
                            r_knee_y=-2 * bend, r_ankle_y=bend).items():
        text, n = re.subn(rf"(\n    {name}: )[-0-9.]+", rf"\g<1>{value:g}", text)
        assert n == 1, name
    text, n = re.subn(r"\n  rate_hz: \d+", f"\n  rate_hz: {rate_hz}", text)
    assert n == 1
    out.write_text(text)
    return out
