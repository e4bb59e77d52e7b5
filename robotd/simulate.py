"""`robotd simulate`: the choreography through the daemon loop against the MuJoCo robot, faster
than real time (a virtual clock), recorded in the `robotd generate` format plus what the physics
did: the base pose, uprightness, the simulated ZMP (centre of pressure of the floor contact
forces), foot slip and whether the robot fell."""

from __future__ import annotations

import numpy as np

from robotd.bus.sim import SimBus, SimSample, SimWorld
from robotd.choreography import Choreography
from robotd.daemon import Daemon
from robotd.daemon.clock import VirtualClock
from robotd.errors import UserError
from robotd.generate import Recorder, Recording
from robotd.geometry import convex_hull
from robotd.model.robot import Robot
from robotd.solver.consistency import signed_margin
from robotd.solver.kinematics import Kinematics

FALL_UPRIGHT = 0.5  # fell: the base tilted more than 60° …
FALL_HEIGHT = 0.5  # … or it sank below half its starting height
EDGE = 0.002  # m: a centre of pressure closer than this to the sole edge means tipping over it
SETTLE = 1.0  # s simulated after the choreography ends, holding its last targets


class SimProbe:
    """Observes the daemon's motion ticks: the generate arrays, and the simulation's state right
    after each tick's goals were written."""

    def __init__(self, daemon: Daemon, world: SimWorld):
        self.daemon, self.world = daemon, world
        self.recorder: Recorder | None = None
        self.samples: list[SimSample] = []
        self.present: list[np.ndarray] = []
        self.active: list[list[bool]] = []
        self._idx_q = np.array([j.idx_q for j in world.joints], dtype=int)

    def __call__(self, tick, q: np.ndarray, v: np.ndarray) -> None:
        motion = self.daemon.motion
        if self.recorder is None:
            self.recorder = Recorder(motion)
        self.recorder.add(tick.t, q, v, tick)
        sample = self.world.sample()
        self.samples.append(sample)
        q_sim = self.daemon.robot.q0.copy()
        if not self.daemon.robot.fixed_base:
            q_sim[:7] = sample.base_pose
        q_sim[self._idx_q] = self.world.positions()
        self.present.append(q_sim)
        self.active.append([c.name in motion.contacts for c in self.world.robot.contacts])

    def recording(self) -> Recording:
        if self.recorder is None or not self.samples:
            raise UserError("the simulation ended before the choreography started")
        rec = self.recorder.recording()
        s = self.samples
        base = np.array([x.base_pose for x in s])
        upright = np.array([x.upright for x in s])
        zmp = np.array([x.zmp for x in s])
        soles = np.array([x.soles for x in s])
        slip = np.linalg.norm(soles[:, :, :2] - soles[0, :, :2], axis=2)
        margin = np.array([_margin(x, act) for x, act in zip(s, self.active, strict=True)])
        fell = bool((upright < FALL_UPRIGHT).any() or (base[:, 2] < FALL_HEIGHT * base[0, 2]).any())
        rec.arrays.update(
            base_pose=base, upright=upright, sim_zmp=zmp, sim_zmp_margin=margin,
            sim_normal_force=np.array([x.normal_force for x in s]), foot_slip=slip,
            sim_q=np.array(self.present), sim_track_error=self._track_errors(rec),
            fell=np.array(fell),
            contact_names=np.array([c.name for c in self.world.robot.contacts]),
            sim_model=np.array(self.world.source), sim_timestep=np.array(
                self.world.model.opt.timestep))
        return rec

    def _track_errors(self, rec: Recording) -> np.ndarray:
        """|r_d − r| of every choreography track measured on the simulated robot (its base pose
        and joint angles through the same kinematics); NaN for contacts (see foot_slip)."""
        motion = self.daemon.motion
        kin = Kinematics(motion.robot.model)
        by_name = {t.name: t for t in motion.tracks}
        names = list(rec["track_names"])
        out = np.full((len(self.present), len(names)), np.nan)
        zero = np.zeros(motion.robot.model.nv)
        for i, (t, q) in enumerate(zip(rec["t"], self.present, strict=True)):
            kin.update(q, zero)
            for k, name in enumerate(names):
                track = by_name.get(name)
                if track is not None:
                    out[i, k] = float(np.linalg.norm(track.compute_error(kin, track.target(t))))
        return out


def _margin(sample: SimSample, active: list[bool]) -> float:
    """Distance of the simulated ZMP inside the hull of the active soles' simulated corners."""
    pts = [c for c, a in zip(sample.corners, active, strict=True) if a]
    if not pts or not np.all(np.isfinite(sample.zmp)):
        return float("nan")
    return signed_margin(convex_hull(np.vstack(pts)[:, :2]), sample.zmp)


def simulate(robot: Robot, choreography: Choreography, *, consistency: bool = True,
             rate_hz: float | None = None, duration: float | None = None,
             mjcf: str | None = None) -> Recording:
    """Run `choreography` on the simulated `robot` through the daemon loop; the recording covers
    the motion (from the first solver tick to `duration`, default the choreography plus
    SETTLE s)."""
    clock = VirtualClock()
    world = SimWorld(robot, mjcf)
    bus = SimBus(robot, clock, world)
    total = duration if duration is not None else choreography.duration + SETTLE
    daemon = Daemon(robot, bus, choreography, rate_hz, total, clock=clock,
                    consistency=consistency)
    probe = SimProbe(daemon, world)
    daemon.tick_observers.append(probe)
    if daemon.run() != 0:
        raise UserError(f"the daemon could not run on the simulated {robot.name}")
    return probe.recording()


def summary(rec: Recording) -> dict:
    """The figures of the README's proof table."""
    margin = rec["sim_zmp_margin"]
    ok = np.isfinite(margin)
    names = list(rec["track_names"])
    contacts = set(rec["contact_names"].tolist())
    tracks = [i for i, n in enumerate(names) if n not in contacts and n != "posture"]
    return {
        "upright_min": round(float(rec["upright"].min()), 4),
        "slip_max_mm": round(1e3 * float(rec["foot_slip"].max()), 2),
        "sim_zmp_inside": round(float((margin[ok] >= EDGE).mean()) if ok.any() else 0.0, 4),
        "planned_zmp_inside": round(float((rec["zmp_margin"] >= 0).mean()), 4),
        "final_error_mm": {names[i]: round(1e3 * float(rec["sim_track_error"][-1, i]), 1)
                           for i in tracks},
        "planned_final_error_mm": {names[i]: round(1e3 * float(rec["track_error"][-1, i]), 1)
                                   for i in tracks},
        "fell": bool(rec["fell"]),
        "corrected": int(rec["corrected"].sum()),
        "ticks": int(len(rec["t"])),
    }
