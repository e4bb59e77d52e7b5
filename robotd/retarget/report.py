"""The retarget report: what the robot does of the person's motion, and what it gave up where.

Built from the plan and from the consistency solver's run of the written choreography (the
`robotd generate` recording): per-track error over time, every tick's validity and ZMP margin,
the contact schedule as the person did it and as the robot does it, the steps (where each foot
lands against where the scaled person's did) and every change (flight, slide, steps shortened,
feet kept apart, pelvis height held)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robotd.recording.npz import Recording
from robotd.retarget.feet import SIDES
from robotd.retarget.plan import Plan


@dataclass(frozen=True)
class Step:
    side: str
    lift: float  # s
    land: float
    person_xy: tuple[float, float]  # where the scaled person's foot landed
    robot_xy: tuple[float, float]  # where the robot's foot is held

    @property
    def error(self) -> float:
        return float(np.hypot(self.person_xy[0] - self.robot_xy[0],
                              self.person_xy[1] - self.robot_xy[1]))


def steps(plan: Plan) -> list[Step]:
    """Every swing of the robot's schedule: lift-off, landing, and the landing place."""
    out = []
    for side in SIDES:
        d = plan.down[side]
        edges = np.flatnonzero(d[1:] != d[:-1]) + 1
        for k in edges:
            if d[k]:  # a landing
                prev = edges[edges < k]
                lift = float(plan.t[prev[-1]]) if len(prev) else float(plan.t[0])
                out.append(Step(side, lift, float(plan.t[k]),
                                tuple(float(x) for x in plan.person_feet[side][k]),
                                tuple(float(x) for x in plan.feet[side].xyz[k, :2])))
    return sorted(out, key=lambda s: s.land)


@dataclass(frozen=True)
class Touchdown:
    """Where the solver's sole was when a planned contact was made."""

    side: str
    t: float  # s, the contact event
    height: float  # m, the solver's sole above the floor (negative: below)
    miss: float  # m, its horizontal distance from the planned landing place


def touchdowns(plan: Plan, rec: Recording) -> list[Touchdown]:
    """At every contact the plan makes, the solver's sole (its foot track's position in the
    solver's run `rec`) against the planned landing: a contact made in the air holds the sole
    there, and the robot in physics stands on a foot that is not down."""
    t = np.asarray(rec["t"])
    names = [str(n) for n in rec["track_names"]]
    where = np.asarray(rec["track_position"])
    out = []
    for te, side, down in plan.events:
        name = f"{side}_foot"
        if not down or name not in names or not len(t):
            continue
        k = min(int(np.searchsorted(t, te - 1e-9)), len(t) - 1)
        j = min(int(np.searchsorted(plan.t, te - 1e-9)), len(plan.t) - 1)
        sole = where[k, names.index(name)]
        out.append(Touchdown(side, float(te), float(sole[2]), float(np.linalg.norm(
            sole[:2] - plan.feet[side].xyz[j, :2]))))
    return out


def _events(t: np.ndarray, down: dict[str, np.ndarray]) -> list[dict]:
    out = []
    for side in SIDES:
        d = down[side]
        for k in np.flatnonzero(d[1:] != d[:-1]) + 1:
            out.append({"t": round(float(t[k]), 3), "foot": side,
                        "down": bool(d[k])})
    return sorted(out, key=lambda e: e["t"])


def build(plan: Plan, rec: Recording | None, *, kinematic: bool) -> dict:
    """The report as one JSON-able object."""
    st = steps(plan)
    report: dict = {
        "kinematic": kinematic,
        "duration_s": round(float(plan.t[-1]), 3),
        "scale": round(plan.scale, 6),
        "travel": round(plan.travel, 4),
        "changes": [{"t0": round(c.t0, 3), "t1": round(c.t1, 3), "what": c.what,
                     "detail": c.detail} for c in plan.changes],
        "contacts_person": _events(plan.t, plan.person_down),
        "contacts_robot": _events(plan.t, plan.down),
        "steps": [{"foot": s.side, "lift": round(s.lift, 3), "land": round(s.land, 3),
                   "person_xy": [round(x, 4) for x in s.person_xy],
                   "robot_xy": [round(x, 4) for x in s.robot_xy],
                   "error_mm": round(1e3 * s.error, 1)} for s in st],
        "plan_zmp_margin_min_mm": round(1e3 * float(np.min(plan.zmp_margin)), 1),
        "plan_capture_margin_min_mm": round(1e3 * float(np.min(plan.capture_margin)), 1),
        "plan_com_from_person_max_mm": round(1e3 * float(np.max(np.linalg.norm(
            plan.com[:, :2] - plan.person_com, axis=1))), 1),
    }
    both_down = all(bool(plan.down[s].all()) for s in SIDES)
    report["both_feet_down_throughout"] = both_down
    if rec is not None:
        t = np.asarray(rec["t"])
        names = [str(n) for n in rec["track_names"]]
        err = np.asarray(rec["track_error"])
        every = max(1, int(round(len(t) / max(len(plan.t), 1))))
        report["ticks"] = int(len(t))
        report["valid_ticks"] = int(np.sum(rec["valid"]))
        report["corrected_ticks"] = int(np.sum(rec["corrected"]))
        zm = np.asarray(rec["zmp_margin"], dtype=float)
        report["zmp_margin_min_mm"] = round(1e3 * float(np.nanmin(zm)), 2)
        td = touchdowns(plan, rec)
        report["touchdowns"] = [{"foot": d.side, "t": round(d.t, 3),
                                 "height_mm": round(1e3 * d.height, 2),
                                 "miss_mm": round(1e3 * d.miss, 2)} for d in td]
        report["touchdown_height_max_mm"] = round(1e3 * max((abs(d.height) for d in td),
                                                            default=0.0), 2)
        report["track_error_max_mm"] = {n: round(1e3 * float(np.nanmax(err[:, i])), 1)
                                        for i, n in enumerate(names)}
        report["track_error_rms_mm"] = {n: round(1e3 * float(np.sqrt(np.nanmean(
            err[:, i] ** 2))), 1) for i, n in enumerate(names)}
        report["series"] = {"t": [round(float(x), 3) for x in t[::every]],
                            "zmp_margin_mm": [round(1e3 * float(x), 2) for x in zm[::every]],
                            "track_error_mm": {n: [round(1e3 * float(x), 2)
                                                   for x in err[::every, i]]
                                               for i, n in enumerate(names)}}
    return report


def lines(report: dict) -> list[str]:
    """The report's summary, a line each."""
    out = [f"  {report['duration_s']:g} s, person scaled by {report['scale']:.4g} m per clip "
           f"unit" + (f", horizontal travel × {report['travel']:.2f}"
                      if report["travel"] < 1 else "")]
    if "ticks" in report:
        out.append(f"  valid {report['valid_ticks']}/{report['ticks']} ticks, corrected "
                   f"{report['corrected_ticks']}, min ZMP margin "
                   f"{report['zmp_margin_min_mm']:.1f} mm (planned "
                   f"{report['plan_zmp_margin_min_mm']:.1f} mm)"
                   + (f"; contacts made with the sole at most "
                      f"{report['touchdown_height_max_mm']:.1f} mm off the floor"
                      if report["touchdowns"] else ""))
    lifts = sum(1 for e in report["contacts_robot"] if not e["down"])
    plifts = sum(1 for e in report["contacts_person"] if not e["down"])
    out.append(f"  steps: {lifts} lift-offs (the person: {plifts})"
               + (f", landing error max {max(s['error_mm'] for s in report['steps']):.1f} mm"
                  if report["steps"] else "")
               + ("; both feet down throughout" if report["both_feet_down_throughout"]
                  else ""))
    for c in report["changes"]:
        out.append(f"  given up {c['t0']:6.2f}–{c['t1']:6.2f} s  {c['what']}: {c['detail']}")
    if "track_error_rms_mm" in report:
        errs = ", ".join(f"{n} {v:.0f}" for n, v in report["track_error_rms_mm"].items())
        out.append(f"  track error rms (mm/mrad): {errs}")
    return out


def write(path: str | Path, report: dict) -> None:
    Path(path).write_text(json.dumps(report) + "\n", encoding="utf-8")
