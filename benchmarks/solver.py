"""Per-tick solve time of the consistency solver (solve only: kinematics, rows, levels, check,
correction), over ≥ 2000 ticks of the shipped reach choreographies, the choreography repeated as
often as needed, for the Python reference and the native core (`robotd.solver._native`), and
PlaCo 0.10.2 on the same OP3 scenario in the same run. Correction ticks are counted and timed
separately.

PlaCo's wheel pins an older `pin` than robotd's, so it runs in its own venv (created on first
use in ~/.cache/robotd/bench-placo-venv, `--rebuild-placo-venv` makes it anew) as a subprocess
(`benchmarks/placo_case.py`) that times its own ticks. Its scenario is written from robotd's
own op3_reach motion: the same URDF robot and start state, both soles as planar contacts, and
every track robotd solves (the right hand's trajectory, the head level, the horizontal CoM, the
base's orientation, the posture) with their weights, gains and targets sampled at every tick.
Passes of the two alternate, so both see the same load on this shared machine.

Prints one JSON line:
{"ticks", "paced", "solvers": {"python"|"native": {"op3_reach"|"human34_reach"|"human34_fast_reach":
  {"p50_ms", "p99_ms", "max_ms", "ticks", "corrected", "corrected_p50_ms", "corrected_p99_ms",
   "plain_p50_ms", "plain_p99_ms", "track_error_p50_mm", "track_error_max_mm"}}},
 "placo": {"op3_reach": {... "solver": "DynamicsSolver", the hand's tracking error, QP
   failures}}, "targets": {"native"|"python": {issue 15's targets: booleans}}}
Targets (issue 15, the native core on this 2-core machine): op3_reach p50 ≤ 0.5 × PlaCo's p50
and p99 ≤ PlaCo's p99; human34_reach p50 ≤ 0.05 ms; human34_fast_reach p99 ≤ 0.15 ms.

`--paced` runs every pass at the choreography's rate (200 Hz), sleeping between ticks as the
daemon does: on a shared machine a tick after a sleep starts with cold caches and is slower than
back to back (the default, and what the targets are stated for).

Usage: solver.py [--solver native|python|both] [--no-placo] [--rebuild-placo-venv]
                 [--ticks N] [--paced]
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import json
import os
import queue
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robotd.choreography import load_choreography
from robotd.model import load_robot
from robotd.model.robot import Robot
from robotd.motion.motion import Motion
from robotd.solver import SolverParams, State, integrate, solve
from robotd.solver.tracks import (
    ComTrack,
    FrameOrientationTrack,
    FramePoseTrack,
    FramePositionTrack,
    PostureTrack,
    Track,
)

ROOT = Path(__file__).resolve().parents[1] / "configs"
CASES = {"human34_reach": ("human34.yaml", "human34_reach.yaml"),
         "op3_reach": ("op3.yaml", "op3_reach.yaml"),
         "human34_fast_reach": ("human34.yaml", "human34_fast_reach.yaml")}
PLACO_CASE = "op3_reach"  # the case PlaCo runs too
OP3_URDF = Path(__file__).resolve().parents[1] / "robotd" / "data" / "robots" / "robotis_op3" \
    / "urdf" / "robotis_op3.urdf"
PLACO_VERSION = "0.10.2"
PLACO_VENV = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "robotd" \
    / "bench-placo-venv"
PLACO_SCRIPT = Path(__file__).resolve().parent / "placo_case.py"
# robotd's posture is a level beneath the tracks (solved in their null space); PlaCo's tasks
# are weighted in one QP, where a lower level is a weight this much smaller.
POSTURE_WEIGHT_SCALE = 1e-3
# Bounds of the benchmark's own waiting (not robotd's limits): making PlaCo's venv, PlaCo's
# set-up in its process, one pass there (≈ 500 ticks), its exit.
VENV_SECONDS = 900.0
PLACO_READY_SECONDS = 120.0
PLACO_PASS_SECONDS = 300.0
PLACO_EXIT_SECONDS = 10.0
NATIVE_MISSING = ("the native solver (robotd.solver._native) is not built in this Python: "
                  "`pip install -e .` builds it; or run with --solver python")


class BenchError(Exception):
    """A problem that ends the benchmark with one line (no traceback)."""


# --- the solvers -----------------------------------------------------------------------------
def native_available() -> bool:
    """Whether the compiled core (`robotd.solver._native`) loads here."""
    try:
        from robotd.solver import compiled
    except ImportError:  # a robotd without the native solver
        return False
    return compiled.available()


def with_solver(params: SolverParams, solver: str) -> SolverParams:
    """`params` solved by `solver` (python | native): `control.solver`, as the daemon and
    `generate` pass it to `solve`."""
    if solver not in ("python", "native"):
        raise BenchError(f"unknown solver {solver!r} (native, python)")
    if solver == "native" and not native_available():
        raise BenchError(NATIVE_MISSING)
    if not any(f.name == "solver" for f in dataclasses.fields(params)):
        if solver == "native":
            raise BenchError(NATIVE_MISSING)
        return params  # a robotd with only the Python solver
    return dataclasses.replace(params, solver=solver)


def choose_solvers(asked: str | None, available: bool) -> list[str]:
    """The solvers to run: `asked` (native | python | both), by default both when the native
    module is built here, else python."""
    if asked is None:
        return ["python", "native"] if available else ["python"]
    names = ["python", "native"] if asked == "both" else [asked]
    if "native" in names and not available:
        raise BenchError(NATIVE_MISSING)
    return names


# --- robotd's passes ------------------------------------------------------------------------
@dataclass
class Pass:
    """One run of a choreography: seconds per solve, whether it corrected, and the tracking
    error of the reported track (m) at each tick's start state."""

    times: list[float] = field(default_factory=list)
    corrected: list[bool] = field(default_factory=list)
    errors: list[float] = field(default_factory=list)

    def extend(self, other: Pass) -> None:
        self.times += other.times
        self.corrected += other.corrected
        self.errors += other.errors


def new_motion(robot: Robot, choreo: str) -> Motion:
    return Motion(robot, load_choreography(ROOT / "choreography" / choreo, robot),
                  SolverParams.from_robot(robot))


def report_track(motion: Motion) -> str | None:
    """The track whose tracking error is reported: the choreography's first frame position."""
    return next((t.name for t in motion.choreography.tracks
                 if isinstance(t, FramePositionTrack | FramePoseTrack)), None)


def run_pass(robot: Robot, choreo: str, solver: str = "python",
             around_run: tuple[Callable[[], None], Callable[[], None]] | None = None,
             paced: bool = False) -> Pass:
    """One whole run of the choreography from its start by `solver`, each `solve` timed (the
    motion's set-up is not); `around_run` is called just before and after the ticks. `paced`:
    one tick per period of the choreography's rate, sleeping between them as the daemon does
    (back to back otherwise)."""
    motion = new_motion(robot, choreo)
    ws, params = motion.ws, with_solver(motion.params, solver)
    contacts = list(motion.contacts.values())
    name = report_track(motion)
    out = Pass()
    gc.collect()
    gc.disable()
    if around_run is not None:
        around_run[0]()
    active: tuple = ()  # the warm start, as `Motion.step` carries it
    deadline = time.monotonic()
    try:
        for _ in range(int(round(motion.choreography.duration / params.dt))):
            if paced:
                deadline += params.dt
                time.sleep(max(0.0, deadline - time.monotonic()))
            state = State(motion.t, motion.q, motion.v, active)
            t0 = time.perf_counter()
            sol = solve(ws, state, motion.tracks, contacts, params)
            out.times.append(time.perf_counter() - t0)
            active = sol.active
            out.corrected.append(sol.corrected)
            if name is not None:
                out.errors.append(float(sol.track_errors.get(name, np.nan)))
            motion.q, motion.v, _ = integrate(ws, motion.q, motion.v, sol.a, params.dt, contacts)
            motion.t += params.dt
    finally:
        gc.enable()
        if around_run is not None:
            around_run[1]()
    return out


def tick_times(config: str, choreo: str, min_ticks: int = 2000,
               around_run: tuple[Callable[[], None], Callable[[], None]] | None = None,
               solver: str = "python") -> tuple[list[float], list[bool]]:
    """Seconds per solve and whether it corrected, over whole runs of the choreography until
    `min_ticks`; `around_run` is called just before and after each run's ticks."""
    robot = load_robot(ROOT / config)
    total = Pass()
    while len(total.times) < min_ticks:
        total.extend(run_pass(robot, choreo, solver, around_run))
    return total.times, total.corrected


# --- figures ---------------------------------------------------------------------------------
def _ms(x: np.ndarray, q: float) -> float:
    return round(float(np.percentile(x, q)) * 1e3, 4)


def stats(times: Sequence[float], corrected: Sequence[bool] | None = None,
          errors: Sequence[float] | None = None) -> dict:
    """p50/p99/max of the ticks (ms); the correction ticks counted and timed apart from the
    others (`plain`); the tracking error's median and maximum (mm) when given."""
    t = np.asarray(times, dtype=float)
    out = {"p50_ms": _ms(t, 50), "p99_ms": _ms(t, 99), "max_ms": round(float(t.max()) * 1e3, 4),
           "ticks": len(t)}
    if corrected is not None:
        corr = np.asarray(corrected, dtype=bool)
        out["corrected"] = int(corr.sum())
        if corr.any():
            out["corrected_p50_ms"] = _ms(t[corr], 50)
            out["corrected_p99_ms"] = _ms(t[corr], 99)
        if not corr.all():
            out["plain_p50_ms"] = _ms(t[~corr], 50)
            out["plain_p99_ms"] = _ms(t[~corr], 99)
    if errors:
        e = np.asarray(errors, dtype=float)
        out["track_error_p50_mm"] = round(float(np.nanmedian(e)) * 1e3, 3)
        out["track_error_max_mm"] = round(float(np.nanmax(e)) * 1e3, 3)
    return out


def targets(cases: dict[str, dict], placo: dict | None) -> dict[str, bool | None]:
    """Issue 15's targets for one solver's cases (None: not measured in this run)."""
    op3, h34, fast = (cases.get(k) for k in ("op3_reach", "human34_reach",
                                             "human34_fast_reach"))
    return {"op3_reach_p50_le_half_placo_p50":
            None if op3 is None or placo is None else op3["p50_ms"] <= 0.5 * placo["p50_ms"],
            "op3_reach_p99_le_placo_p99":
            None if op3 is None or placo is None else op3["p99_ms"] <= placo["p99_ms"],
            "human34_reach_p50_le_0.05ms": None if h34 is None else h34["p50_ms"] <= 0.05,
            "human34_fast_reach_p99_le_0.15ms": None if fast is None else fast["p99_ms"] <= 0.15}


# --- PlaCo -----------------------------------------------------------------------------------
def placo_python(rebuild: bool = False, venv: Path = PLACO_VENV) -> Path:
    """The Python of PlaCo's venv, made on first use (`python -m venv`, `pip install
    placo==PLACO_VERSION`) or anew when `rebuild`; a stamp file marks a finished one."""
    py = venv / "bin" / "python"
    stamp = venv / "robotd-placo-version"
    if not rebuild and py.exists() and stamp.exists() \
            and stamp.read_text().strip() == PLACO_VERSION:
        return py
    if venv.exists():
        shutil.rmtree(venv)
    print(f"solver.py: making PlaCo's venv in {venv} (placo=={PLACO_VERSION})", file=sys.stderr)
    steps = [[sys.executable, "-m", "venv", str(venv)],
             [str(py), "-m", "pip", "install", "-q", f"placo=={PLACO_VERSION}"],
             [str(py), "-c", "import placo"]]
    for cmd in steps:
        try:
            done = subprocess.run(cmd, capture_output=True, text=True, timeout=VENV_SECONDS)
        except subprocess.TimeoutExpired:
            raise BenchError(f"making PlaCo's venv: {' '.join(cmd[-2:])} took over "
                             f"{VENV_SECONDS:g} s; run with --no-placo to skip PlaCo") from None
        if done.returncode != 0:
            last = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
            raise BenchError(f"making PlaCo's venv in {venv}: {' '.join(cmd[-2:])} failed "
                             f"({last}); run with --no-placo to skip PlaCo")
    stamp.write_text(PLACO_VERSION + "\n")
    return py


def _frame_name(robot: Robot, frame_id: int) -> str:
    return robot.model.frames[frame_id].name


def _task(robot: Robot, motion: Motion, tr: Track, ticks: int) -> list[dict]:
    """PlaCo's tasks for one robotd track: its kind, frame, priority, weight, gains and its
    world-frame targets (value, velocity, acceleration) at every tick of one pass."""
    dt = motion.params.dt
    if tr.priority == "high":
        priority, weight = "hard", 1.0
    else:
        priority = "soft"
        weight = tr.weight * (POSTURE_WEIGHT_SCALE if tr.priority == "posture" else 1.0)
    base = {"name": tr.name, "priority": priority, "weight": weight, "kp": tr.gains.kp,
            "kd": tr.gains.kd}
    samples = [tr.target(k * dt) for k in range(ticks)]

    def series(kind: str, frame: str | None, axes: str, value: Callable, vel: Callable,
               acc: Callable, name: str = tr.name) -> dict:
        return {**base, "name": name, "kind": kind, "frame": frame, "axes": axes,
                "targets": [list(map(float, value(s))) for s in samples],
                "velocities": [list(map(float, vel(s))) for s in samples],
                "accelerations": [list(map(float, acc(s))) for s in samples]}

    if isinstance(tr, FramePositionTrack):
        return [series("position", _frame_name(robot, tr.frame_id), "xyz", lambda s: s.value,
                       lambda s: s.velocity, lambda s: s.acceleration)]
    if isinstance(tr, FrameOrientationTrack):
        axes = "".join("xyz"[i] for i in tr.axes.tolist())
        return [series("orientation", _frame_name(robot, tr.frame_id), axes,
                       lambda s: np.asarray(s.value).reshape(-1), lambda s: s.velocity,
                       lambda s: s.acceleration)]
    if isinstance(tr, FramePoseTrack):
        frame = _frame_name(robot, tr.frame_id)
        return [series("position", frame, "xyz", lambda s: s.value[0], lambda s: s.velocity[:3],
                       lambda s: s.acceleration[:3], tr.name + "/position"),
                series("orientation", frame, "xyz", lambda s: np.asarray(s.value[1]).reshape(-1),
                       lambda s: s.velocity[3:], lambda s: s.acceleration[3:],
                       tr.name + "/orientation")]
    if isinstance(tr, ComTrack):
        z = float(motion.ws.kin.update(motion.q, motion.v).com()[0][2])
        pad = (lambda x: [*x, z]) if tr.dim == 2 else (lambda x: x)
        pad0 = (lambda x: [*x, 0.0]) if tr.dim == 2 else (lambda x: x)
        return [series("com", None, "xy" if tr.dim == 2 else "xyz", lambda s: pad(s.value),
                       lambda s: pad0(s.velocity), lambda s: pad0(s.acceleration))]
    if isinstance(tr, PostureTrack):
        by_q = {j.idx_q: j.name for j in robot.joints}
        value = samples[0].value
        return [{**base, "kind": "posture", "frame": None, "axes": "xyz",
                 "joints": {by_q[int(i)]: float(x) for i, x in zip(tr.idx_q, value, strict=True)}}]
    raise BenchError(f"PlaCo case: robotd track {tr.name!r} ({type(tr).__name__}) has no PlaCo "
                     "counterpart here")


def placo_spec(robot: Robot, motion: Motion, urdf: Path = OP3_URDF) -> dict:
    """PlaCo's scenario for robotd's motion at its start (see `benchmarks/placo_case.py`)."""
    ticks = int(round(motion.choreography.duration / motion.params.dt))
    kin = motion.ws.kin.update(motion.q, motion.v)
    gains = robot.config.control.gains.contact
    contacts = []
    for c in motion.contacts.values():
        poly = c.contact.polygon
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        # PlaCo's planar contact is a rectangle centred on the frame: the sole's bounding box
        # about the frame's origin.
        half = np.minimum(-lo, hi)
        contacts.append({"frame": c.contact.frame, "length": float(2 * half[0]),
                         "width": float(2 * half[1]), "mu": float(c.contact.mu),
                         "kp": gains.kp, "kd": gains.kd,
                         "position": kin.data.oMf[c.contact.frame_id].translation.tolist()})
    tasks = [t for tr in motion.tracks for t in _task(robot, motion, tr, ticks)]
    named = {c["frame"] for c in contacts} | {t["frame"] for t in tasks if t["frame"]}
    frames = [{"name": n, "parent": f.parent, "xyz": list(f.xyz), "rpy": list(f.rpy)}
              for n, f in robot.config.frames.items() if n in named]
    q = motion.q
    return {"urdf": str(urdf), "frames": frames, "dt": motion.params.dt, "ticks": ticks,
            "q0": {"base": q[:7].tolist(), "joints": {j.name: float(q[j.idx_q])
                                                      for j in robot.joints}},
            "limits": {j.name: [j.lower, j.upper, j.max_velocity] for j in robot.joints},
            "brake_acceleration": motion.params.brake_acceleration,
            "contacts": contacts, "tasks": tasks, "report": report_track(motion)}


class PlacoProcess:
    """`placo_case.py` running in PlaCo's venv; `run()` is one pass there. Every wait is
    bounded; `close()` ends the process (also on errors)."""

    def __init__(self, cmd: list[str], ready_seconds: float = PLACO_READY_SECONDS):
        self._err = tempfile.TemporaryFile(mode="w+")  # noqa: SIM115 (closed by close())
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=self._err, text=True)
        self._lines: queue.Queue[str | None] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()
        try:
            self.ready = self._reply(ready_seconds, "starting")
        except BaseException:
            self.close(kill=True)
            raise

    def _read(self) -> None:
        for line in self.proc.stdout:
            self._lines.put(line)
        self._lines.put(None)

    def _reply(self, seconds: float, what: str) -> dict:
        try:
            line = self._lines.get(timeout=seconds)
        except queue.Empty:
            raise BenchError(f"PlaCo case: no answer {what} within {seconds:g} s") from None
        if line is None:
            self.proc.wait(timeout=PLACO_EXIT_SECONDS)
            self._err.seek(0)
            last = (self._err.read().strip().splitlines() or ["(nothing on stderr)"])[-1]
            raise BenchError(f"PlaCo case exited {what} (status {self.proc.returncode}): {last}")
        return json.loads(line)

    def run(self) -> dict:
        self.proc.stdin.write("run\n")
        self.proc.stdin.flush()
        return self._reply(PLACO_PASS_SECONDS, "running a pass")

    def close(self, kill: bool = False) -> None:
        """Ask the process to quit (or `kill` it: it did not answer), and wait for its end."""
        try:
            if self.proc.poll() is None:
                if kill:
                    raise OSError("not answering")
                self.proc.stdin.write("quit\n")
                self.proc.stdin.flush()
                self.proc.wait(timeout=PLACO_EXIT_SECONDS)
        except (OSError, subprocess.TimeoutExpired):
            self.proc.kill()
            self.proc.wait(timeout=PLACO_EXIT_SECONDS)
        self._err.close()

    def __enter__(self) -> PlacoProcess:
        return self

    def __exit__(self, kind: type | None, *exc: object) -> None:
        self.close(kill=kind is not None)


def placo_figures(passes: list[dict], ready: dict) -> dict:
    times = [t for p in passes for t in p["times"]]
    errors = [e for p in passes for e in p["errors"]]
    out = stats(times, errors=errors)
    last = passes[-1]
    out.update({"solver": ready["solver"], "placo": ready["placo"],
                "qp_failures": sum(p["failures"] for p in passes),
                "hand_travel_mm": round(last["travel"] * 1e3, 2),
                "hand_target_travel_mm": round(last["target_travel"] * 1e3, 2),
                "hand_final_error_mm": round(last["final_error"] * 1e3, 3),
                "sole_drift_mm": round(max(p["sole_drift"] for p in passes) * 1e3, 4),
                "sole_start_error_mm": round(ready["sole_start_error_m"] * 1e3, 6)})
    return out


# --- the run ---------------------------------------------------------------------------------
def run_case(robot: Robot, choreo: str, solvers: list[str], proc: PlacoProcess | None,
             min_ticks: int, paced: bool) -> tuple[dict[str, Pass], list[dict]]:
    """≥ `min_ticks` of the choreography for each solver and for PlaCo when `proc`, their
    passes alternating."""
    totals = {s: Pass() for s in solvers}
    placo: list[dict] = []
    while min(len(p.times) for p in totals.values()) < min_ticks or (
            proc is not None and sum(len(p["times"]) for p in placo) < min_ticks):
        for s in solvers:
            totals[s].extend(run_pass(robot, choreo, s, paced=paced))
        if proc is not None:
            placo.append(proc.run())
    return totals, placo


def benchmark(solvers: list[str], placo_py: Path | None, min_ticks: int,
              paced: bool = False) -> dict:
    """Every case for every solver (their passes alternating), PlaCo's passes alternating with
    robotd's on its case; `paced`: every pass one tick per period (`run_pass`)."""
    results: dict[str, dict[str, dict]] = {s: {} for s in solvers}
    placo = None
    for case, (config, choreo) in CASES.items():
        robot = load_robot(ROOT / config)
        if placo_py is not None and case == PLACO_CASE:
            with tempfile.TemporaryDirectory() as tmp:  # read before the process is ready
                spec_file = Path(tmp) / "placo_spec.json"
                spec = placo_spec(robot, new_motion(robot, choreo))
                spec_file.write_text(json.dumps({**spec, "paced": paced}))
                proc = PlacoProcess([str(placo_py), str(PLACO_SCRIPT), str(spec_file)])
            with proc:  # ended on the way out, killed when something failed
                totals, passes = run_case(robot, choreo, solvers, proc, min_ticks, paced)
                placo = {case: placo_figures(passes, proc.ready)}
        else:
            totals, _ = run_case(robot, choreo, solvers, None, min_ticks, paced)
        for s in solvers:
            p = totals[s]
            results[s][case] = stats(p.times, p.corrected, p.errors)
    pl = placo[PLACO_CASE] if placo else None
    return {"ticks": min_ticks, "paced": paced, "solvers": results, "placo": placo,
            "targets": {s: targets(results[s], pl) for s in solvers},
            "cpus": os.cpu_count(), "load_1min": round(os.getloadavg()[0], 2)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--solver", choices=["native", "python", "both"], default=None,
                    help="robotd's solver(s) to time (default: both when the native module is "
                         "built here, else python)")
    ap.add_argument("--placo", action=argparse.BooleanOptionalAction, default=True,
                    help="run PlaCo on the OP3 case in the same run (default: on)")
    ap.add_argument("--rebuild-placo-venv", action="store_true",
                    help=f"make PlaCo's venv ({PLACO_VENV}) anew")
    ap.add_argument("--ticks", type=int, default=2000, help="ticks per case, at least")
    ap.add_argument("--paced", action="store_true",
                    help="one tick per period (200 Hz), sleeping between ticks as the daemon "
                         "does, instead of back to back")
    args = ap.parse_args(argv)
    try:
        if args.ticks < 1:
            raise BenchError(f"--ticks {args.ticks}: allowed: 1 or more")
        available = native_available()
        solvers = choose_solvers(args.solver, available)
        if args.solver is None and not available:
            print(f"solver.py: {NATIVE_MISSING}; timing the python solver only",
                  file=sys.stderr)
        if args.placo and not OP3_URDF.is_file():
            raise BenchError(f"PlaCo's case reads the OP3 URDF at {OP3_URDF}: not there "
                             "(a broken checkout?); run with --no-placo to skip it")
        placo_py = placo_python(args.rebuild_placo_venv) if args.placo else None
        print(json.dumps(benchmark(solvers, placo_py, args.ticks, args.paced)))
    except BenchError as e:
        print(f"solver.py: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
