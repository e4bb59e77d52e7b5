"""Leader–follower teleoperation end to end, as a user runs it: two `robotd mockbus` pty mocks
(the leader's servos moved by the mock's `--hand` player, the follower's driven) and
`robotd run --config FOLLOWER --leader LEADER`, then what the two mocks' traces say: what the
leader answered and when, which goals the follower was sent and when."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robotd.bus.goals import JointTicks
from robotd.model import load_robot
from robotd.model.servo_map import servo_joint

ROOT = Path(__file__).resolve().parents[2]


@dataclass
class Session:
    code: int
    log: str
    leader: list[dict]  # the leader mock's trace events
    follower: list[dict]  # the follower mock's
    leader_killed_at: float | None = None  # monotonic time the leader mock was stopped
    notes: list[str] = field(default_factory=list)


def _mock(config: Path, link: Path, trace: Path, args: list[str]) -> subprocess.Popen:
    p = subprocess.Popen([sys.executable, "-m", "robotd", "mockbus", "--config", str(config),
                          "--link", str(link), "--trace", str(trace), *args],
                         stdout=subprocess.PIPE, text=True, cwd=ROOT)
    assert p.stdout.readline().strip() == str(link)
    return p


def _events(path: Path) -> list[dict]:
    return [json.loads(x) for x in path.read_text().splitlines() if x.strip()]


def run_teleop(tmp: Path, follower: Path, leader: Path, duration: float,
               hand: tuple[str, ...] = (), kill_leader_after: float | None = None,
               timeout: float = 180) -> Session:
    """Both mocks, the follower daemon for `duration` s of its motion; `kill_leader_after`: the
    leader mock is stopped (its pty gone: the leader silent) that long after the run began."""
    lead_link, fol_link = tmp / "ttyLEADER", tmp / "ttyFOLLOWER"
    lead_trace, fol_trace = tmp / "leader.jsonl", tmp / "follower.jsonl"
    lead = _mock(leader, lead_link, lead_trace, list(hand))
    fol = _mock(follower, fol_link, fol_trace, [])
    lines: list[str] = []
    running = threading.Event()
    killed = None
    try:
        run = subprocess.Popen(
            [sys.executable, "-m", "robotd", "run", "--config", str(follower), "--port",
             str(fol_link), "--leader", str(leader), "--leader-port", str(lead_link),
             "--socket", str(tmp / "robotd.sock"), "--recording-dir", str(tmp),
             "--duration", str(duration)],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)

        def reader() -> None:
            for line in run.stdout:
                lines.append(line)
                if "running " in line:
                    running.set()

        thread = threading.Thread(target=reader, daemon=True)
        thread.start()
        if kill_leader_after is not None:
            assert running.wait(timeout), "".join(lines)
            time.sleep(kill_leader_after)
            killed = time.monotonic()
            lead.terminate()
            lead.wait(timeout=30)
        code = run.wait(timeout=timeout)
        thread.join(timeout=10)
    finally:
        for p in (lead, fol):
            if p.poll() is None:
                p.terminate()
                p.wait(timeout=30)
    return Session(code, "".join(lines), _events(lead_trace), _events(fol_trace), killed)


def answers(events: list[dict], address: int) -> list[tuple[float, dict[int, int]]]:
    """(time, id → value) of every group read of `address` a mock answered."""
    return [(e["t"], {int(k): v for k, v in e["values"].items()}) for e in events
            if e.get("event") == "answer" and e.get("addr") == address]


def goal_writes(events: list[dict], address: int) -> list[tuple[float, dict[int, int]]]:
    """(time, id → goal ticks) of every Sync Write of goals a mock received."""
    return [(e["t"], {int(k): v for k, v in e["values"].items()}) for e in events
            if e.get("inst") == "sync_write" and e.get("addr") == address]


class Twin:
    """How a leader servo's ticks become a follower servo's goal ticks, joint for joint (the
    same names), through each arm's own config."""

    def __init__(self, follower: Path, leader: Path):
        f, ld = load_robot(follower), load_robot(leader)
        lj = {j.name: j for j in ld.joints if j.servo is not None}
        self.pairs = [(lj[j.name], j) for j in f.joints if j.servo is not None and j.name in lj]
        self.lead = JointTicks([servo_joint(a) for a, _ in self.pairs])
        self.follow = JointTicks([servo_joint(b) for _, b in self.pairs])
        self.lower = np.array([b.lower for _, b in self.pairs])
        self.upper = np.array([b.upper for _, b in self.pairs])
        self.speed = np.array([b.max_velocity for _, b in self.pairs])  # rad/s, the follower's
        servo = self.pairs[0][1].servo
        self.present = servo.item("present_position").address
        self.goal = servo.item("goal_position").address

    def angles(self, values: dict[int, int], lead: bool = True) -> np.ndarray:
        conv, side = (self.lead, 0) if lead else (self.follow, 1)
        ticks = np.array([values.get(p[side].id, np.nan) for p in self.pairs], dtype=float)
        return conv.angles(ticks)

    def goal_ticks(self, values: dict[int, int]) -> dict[int, int]:
        want = np.clip(self.angles(values), self.lower, self.upper)
        return {b.id: int(t) for (_, b), t in zip(self.pairs, self.follow.ticks(want),
                                                  strict=True)}


@dataclass(frozen=True)
class Latency:
    """One leader reading that moved a joint, as the follower took it."""

    ticks: int  # follower goal writes after the read until the one carrying it (0: that tick's)
    paced: int  # periods the follower's speed limit needs for that step (≤ 1: followed at once)


def latencies(s: Session, twin: Twin, period: float) -> list[Latency]:
    """For each leader reading that moved a joint: how many follower goal writes after the
    read the one carrying it came, and how many periods the follower's speed limits need to get
    there from the goal it had (a person who moved the leader faster than the follower's joints
    can go, or a leader mock held up by the machine and then stepped at once, is followed at
    the speed limit: those ticks are pacing, not latency)."""
    reads = answers(s.leader, twin.present)
    writes = goal_writes(s.follower, twin.goal)
    times = np.array([t for t, _ in writes])
    out = []
    for (_, before), (t, now) in zip(reads, reads[1:], strict=False):
        moved = [i for i in now if now[i] != before.get(i)]
        if not moved or len(now) < len(twin.pairs):
            continue
        want = twin.goal_ticks(now)
        followers = [b.id for a, b in twin.pairs if a.id in moved]
        first = int(np.searchsorted(times, t))
        if first == 0:
            continue
        step = np.abs(twin.angles(want, lead=False) - twin.angles(writes[first - 1][1], lead=False))
        mask = np.array([b.id in followers for _, b in twin.pairs])
        paced = int(np.ceil((step / (twin.speed * period))[mask].max() - 1e-9))
        for k in range(first, min(first + 50, len(writes))):
            if all(writes[k][1].get(i) == want[i] for i in followers):
                out.append(Latency(k - first, paced))
                break
    return out
