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
import pinocchio as pin

from robotd.bus.base import BusError, Present
from robotd.bus.goals import JointTicks
from robotd.choreography import Choreography
from robotd.daemon.parts.leader import ToolFollower
from robotd.model import load_robot
from robotd.model.servo_map import servo_joint
from robotd.motion.motion import Motion, Tick
from robotd.motion.teleop import follow_track
from robotd.solver import SolverParams
from tests.support.clocks import SetClock
from tests.support.daemon import fast_config

ROOT = Path(__file__).resolve().parents[2]
# The dissimilar pair: the shipped OP3 config's leader section (its right hand follows the arm's
# tool at half size).
OP3_LEADER = "leader: {track: r_hand, scale: 0.5}\n"


def op3_follower(tmp: Path, leader: str = OP3_LEADER) -> Path:
    """The fast OP3 config (tests/support/daemon.py) in `tmp`, its `leader:` line replaced by
    `leader` (a line of YAML)."""
    path = fast_config(tmp)
    text = path.read_text()
    assert OP3_LEADER in text
    path.write_text(text.replace(OP3_LEADER, leader))
    return path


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
               timeout: float = 180, run_args: tuple[str, ...] = ()) -> Session:
    """Both mocks, the follower daemon for `duration` s of its motion; `kill_leader_after`: the
    leader mock is stopped (its pty gone: the leader silent) that long after the run began;
    `run_args`: more arguments of `robotd run` (`--record FILE`: into `tmp`)."""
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
             "--duration", str(duration), *run_args],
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


class LeaderTool:
    """The leader's tool position from its mock's traced ticks, computed apart from robotd's
    own code path: its servos' ticks to joint angles through its config, then
    `pin.forwardKinematics` on the leader's URDF read by Pinocchio directly (its mimic joint
    as a joint of its own, left at 0: it moves no tool), the tool frame's parent link."""

    def __init__(self, leader: Path, tool_link: str = "end_effector_link"):
        robot = load_robot(leader)
        self.joints = [j for j in robot.joints if j.servo is not None]
        self.ticks = JointTicks([servo_joint(j) for j in self.joints])
        servo = self.joints[0].servo
        self.present = servo.item("present_position").address
        urdf = robot.path.parent / robot.config.model.urdf
        self.model = pin.buildModelFromUrdf(str(urdf))
        self.data = self.model.createData()
        self.frame = self.model.getFrameId(tool_link)

    def position(self, values: dict[int, int]) -> np.ndarray:
        """The tool's position [m, base frame] at a leader answer's ticks (id → ticks)."""
        angles = self.ticks.angles(np.array([values[j.id] for j in self.joints], dtype=float))
        q = pin.neutral(self.model)
        for j, a in zip(self.joints, angles, strict=True):
            q[self.model.joints[self.model.getJointId(j.name)].idx_q] = a
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        return self.data.oMf[self.frame].translation.copy()

    def path(self, events: list[dict]) -> list[tuple[float, np.ndarray]]:
        """(time, tool position) of every complete answer of the leader's present positions."""
        return [(t, self.position(v)) for t, v in answers(events, self.present)
                if len(v) == len(self.joints)]


def onsets(s: Session, present: int, goal: int, followers: list[int], rest: float = 0.3
           ) -> list[int]:
    """For each leader answer that moved a servo after `rest` s of answers that did not (a
    person starts moving the arm): how many follower goal writes after that answer came before
    the first that moved one of the servos `followers` (the hand's arm) by a tick or more (0:
    the write of the tick that read it)."""
    reads = [(t, v) for t, v in answers(s.leader, present)]
    writes = goal_writes(s.follower, goal)
    times = np.array([t for t, _ in writes])
    out = []
    still_since = reads[0][0] if reads else 0.0
    for (_, before), (t, now) in zip(reads, reads[1:], strict=False):
        if now == before:
            continue
        if t - still_since >= rest:
            first = int(np.searchsorted(times, t))
            if 0 < first < len(writes):
                base = writes[first - 1][1]
                for k in range(first, min(first + 200, len(writes))):
                    if any(abs(writes[k][1].get(i, 0) - base.get(i, 0)) >= 1
                           for i in followers):
                        out.append(k - first)
                        break
        still_since = t
    return out


class ScriptedLeader:
    """A leader arm's bus without a wire: every read returns `positions` (its joints in config
    order, rad or m), or fails while `positions` is None (a silent leader)."""

    def __init__(self, robot_path: Path, clock: SetClock):
        robot = load_robot(robot_path)
        self.joints = [servo_joint(j) for j in robot.joints if j.servo is not None]
        start = robot.q0[[j.idx_q for j in robot.joints if j.servo is not None]]
        self.positions: np.ndarray | None = np.array(start, dtype=float)
        self.clock = clock
        self.port_name = "scripted"
        self.torqued: bool | None = None
        self.reads = 0

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def ping_all(self) -> None:
        pass

    def torque(self, on: bool) -> None:
        self.torqued = on

    def read_budget(self, seconds: float | None) -> None:
        pass

    def read_present(self) -> Present:
        self.reads += 1
        if self.positions is None:
            raise BusError("the scripted leader is silent")
        return Present(self.clock(), self.positions.copy(), {}, [])


class ToolRig:
    """Tool following in one process, no bus nor loop: the follower's Motion (standing, the
    leader's track added on `track`) stepped tick by tick, the ToolFollower part's `before_step`
    before each step as the daemon calls it, the leader a `ScriptedLeader`. The part sees this
    rig as its kernel (state, motion, clock, period)."""

    def __init__(self, follower: Path, leader: Path, track: str = "r_hand"):
        self.robot = load_robot(follower)
        leader_robot = load_robot(leader)
        choreo = follow_track(self.robot, Choreography("stand", 600.0, []), track, "test")
        self.params = SolverParams.from_robot(self.robot)
        self.period = self.params.dt
        self.motion = Motion(self.robot, choreo, self.params)
        self.choreography = choreo
        self.state = "running"
        self.t = SetClock()
        self.clock = self
        self.leader = ScriptedLeader(leader, self.t)
        self.part = ToolFollower(self, leader_robot, self.leader, track,
                                 self.robot.config.leader)
        self.part.open()
        self.track = self.motion.track(track)
        self._data = self.robot.model.createData()

    def now(self) -> float:
        return self.t()

    def tick(self) -> Tick:
        """One tick: the part's hook, the solve and integration."""
        self.part.before_step(self.period)
        tick = self.motion.step(self.period)
        self.t.t += self.period
        return tick

    def target(self) -> np.ndarray:
        """Where the track's target goes (the end of its trajectory), its own coordinates."""
        return np.array(self.track.trajectory.values[-1], dtype=float)

    def hand(self) -> np.ndarray:
        """Where the track's frame is now [m, world]."""
        pin.framesForwardKinematics(self.robot.model, self._data, self.motion.q)
        return self._data.oMf[self.track.frame_id].translation.copy()
