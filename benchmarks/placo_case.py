"""The PlaCo side of `benchmarks/solver.py`: run inside PlaCo's own venv (PlaCo 0.10.2 pins an
older `pin` than robotd's), never imported by robotd. Standard library, numpy and placo only.

Usage: placo_case.py SPEC.json

SPEC (written by `benchmarks/solver.py` from robotd's own motion, so both solve the same
scenario): the URDF, the frames robotd adds to it (soles, hands), the start state, the joint
ranges and speed limits, the contacts (rectangular soles) and the tasks with their targets
sampled at every tick of one pass of the choreography (world frame: positions, rotation
matrices, the CoM, joint angles, with their velocities and accelerations).

The solver is PlaCo's DynamicsSolver: an acceleration-level QP over (q̈, contact wrenches) with
the equation of motion, each planar contact's CoP inside its rectangle and friction as
constraints, the contacts' frame tasks hard and the other tasks weighted. That is the problem
robotd's solver solves (θ̈ with the contacts held, the wrench the motion needs checked against
friction and the support, corrected when it fails), unlike KinematicsSolver (velocity-level
IK, no dynamics, no contact forces).

Protocol on stdin/stdout (one JSON line each): after start-up it prints {"ready": ...} with the
checks of the set-up (the soles where robotd has them); each line "run" runs one pass from the
start state and prints its per-tick solve times and tracking errors; "quit" (or EOF) exits.
"""

from __future__ import annotations

import gc
import importlib.metadata
import json
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

try:
    import placo
except ImportError:  # imported for `augmented_urdf` alone (robotd's tests): no PlaCo there
    placo = None


def augmented_urdf(urdf: str, frames: list[dict], out_dir: Path) -> Path:
    """The URDF with each extra frame as a massless link on a fixed joint (PlaCo names frames
    by their links)."""
    tree = ET.parse(urdf)
    root = tree.getroot()
    links = {link.get("name") for link in root.iter("link")}
    for f in frames:
        if f["name"] in links:
            continue
        ET.SubElement(root, "link", name=f["name"])
        joint = ET.SubElement(root, "joint", name=f["name"] + "_fixed", type="fixed")
        ET.SubElement(joint, "parent", link=f["parent"])
        ET.SubElement(joint, "child", link=f["name"])
        ET.SubElement(joint, "origin", xyz=" ".join(map(repr, f["xyz"])),
                      rpy=" ".join(map(repr, f["rpy"])))
    path = out_dir / "robot.urdf"
    tree.write(path)
    return path


class Case:
    """The scenario set up once; `run()` is one pass from the start state."""

    def __init__(self, spec: dict, tmp: Path):
        self.spec = spec
        urdf = augmented_urdf(spec["urdf"], spec["frames"], tmp)
        self.robot = robot = placo.RobotWrapper(str(urdf), placo.Flags.ignore_collisions)
        self.solver = solver = placo.DynamicsSolver(robot)
        solver.dt = spec["dt"]
        for name, (lo, hi, vmax) in spec["limits"].items():
            robot.set_joint_limits(name, lo, hi)
            robot.set_velocity_limit(name, vmax)
            solver.set_qdd_safe(name, spec["brake_acceleration"])
        solver.enable_joint_limits(True)
        solver.enable_velocity_limits(True)
        self.reset()
        self.contacts = []
        for c in spec["contacts"]:
            task = solver.add_frame_task(c["frame"], robot.get_T_world_frame(c["frame"]))
            task.configure(c["frame"], "hard", 1.0, 1.0)
            for sub in (task.position(), task.orientation()):
                sub.kp, sub.kd = c["kp"], c["kd"]
            contact = solver.add_planar_contact(task)
            contact.length, contact.width, contact.mu = c["length"], c["width"], c["mu"]
            self.contacts.append((c, task))
        self.tasks = [(t, self._task(t)) for t in spec["tasks"]]
        report = next(t for t in spec["tasks"] if t["name"] == spec["report"])
        self.report_frame = report["frame"]  # the tracking error reported: this frame's
        self.report_targets = np.array(report["targets"])

    def _task(self, t: dict):
        s = self.solver
        kind = t["kind"]
        if kind == "position":
            task = s.add_position_task(t["frame"], np.array(t["targets"][0]))
        elif kind == "orientation":
            task = s.add_orientation_task(t["frame"], np.array(t["targets"][0]).reshape(3, 3))
        elif kind == "com":
            task = s.add_com_task(np.array(t["targets"][0]))
        elif kind == "posture":
            task = s.add_joints_task()
            task.set_joints(t["joints"])
        else:
            raise ValueError(f"unknown task kind {kind!r}")
        if t.get("axes", "xyz") != "xyz":
            task.mask.set_axises(t["axes"], "world")
        task.configure(t["name"], t["priority"], t["weight"])
        task.kp, task.kd = t["kp"], t["kd"]
        return task

    def reset(self) -> None:
        q0 = self.spec["q0"]
        robot = self.robot
        robot.state.q = np.array(q0["q"])  # PlaCo's order, written by `start_state` below
        robot.state.qd = np.zeros(robot.model.nv)
        robot.state.qdd = np.zeros(robot.model.nv)
        robot.update_kinematics()

    def _set_targets(self, k: int) -> None:
        for t, task in self.tasks:
            kind = t["kind"]
            if kind == "posture":
                continue  # constant joint targets
            if kind == "orientation":
                task.R_world_frame = np.array(t["targets"][k]).reshape(3, 3)
                task.omega_world = np.array(t["velocities"][k])
                task.domega_world = np.array(t["accelerations"][k])
            else:
                task.target_world = np.array(t["targets"][k])
                task.dtarget_world = np.array(t["velocities"][k])
                task.ddtarget_world = np.array(t["accelerations"][k])

    def run(self) -> dict:
        self.reset()
        robot, solver = self.robot, self.solver
        ticks = self.spec["ticks"]
        targets = self.report_targets
        start = robot.get_T_world_frame(self.report_frame)[:3, 3].copy()
        soles = {c["frame"]: robot.get_T_world_frame(c["frame"]).copy() for c, _ in self.contacts}
        times, errors, failures = [], [], 0
        paced, dt = bool(self.spec.get("paced")), self.spec["dt"]
        deadline = time.monotonic()
        gc.collect()
        gc.disable()
        try:
            for k in range(ticks):
                if paced:  # one tick per period, sleeping between them (as robotd's passes)
                    deadline += dt
                    time.sleep(max(0.0, deadline - time.monotonic()))
                self._set_targets(k)
                t0 = time.perf_counter()
                robot.update_kinematics()
                result = solver.solve(True)
                times.append(time.perf_counter() - t0)
                failures += not result.success
                # The kinematics are still those of the state this tick started from.
                hand = robot.get_T_world_frame(self.report_frame)[:3, 3]
                errors.append(float(np.linalg.norm(targets[k] - hand)))
        finally:
            gc.enable()
        robot.update_kinematics()
        hand = robot.get_T_world_frame(self.report_frame)[:3, 3]
        drift = max(float(np.linalg.norm(robot.get_T_world_frame(f)[:3, 3] - T[:3, 3]))
                    for f, T in soles.items())
        return {"times": times, "errors": errors, "failures": failures,
                "travel": float(np.linalg.norm(hand - start)),
                "target_travel": float(np.linalg.norm(targets[-1] - targets[0])),
                "final_error": float(np.linalg.norm(targets[-1] - hand)),
                "sole_drift": drift, "finite": bool(np.all(np.isfinite(robot.state.q)))}


def start_state(robot, q0: dict) -> list[float]:
    """robotd's start state (base pose, joints by name) in PlaCo's order."""
    base = np.array(q0["base"])  # x y z qx qy qz qw, Pinocchio's free-flyer convention
    q = np.array(robot.state.q)
    q[:7] = base
    robot.state.q = q
    for name, value in q0["joints"].items():
        robot.set_joint(name, value)
    return list(map(float, robot.state.q))


def main() -> None:
    spec = json.loads(Path(sys.argv[1]).read_text())
    with tempfile.TemporaryDirectory() as tmp:
        probe = placo.RobotWrapper(str(augmented_urdf(spec["urdf"], spec["frames"], Path(tmp))),
                                   placo.Flags.ignore_collisions)
        spec["q0"]["q"] = start_state(probe, spec["q0"])
        case = Case(spec, Path(tmp))
    robot = case.robot
    # The soles must start where robotd has them: the same robot, the same state.
    sole_error = max(float(np.linalg.norm(robot.get_T_world_frame(c["frame"])[:3, 3]
                                          - np.array(c["position"])))
                     for c, _ in case.contacts)
    print(json.dumps({"ready": True, "placo": importlib.metadata.version("placo"),
                      "solver": "DynamicsSolver", "nv": robot.model.nv,
                      "sole_start_error_m": sole_error}), flush=True)
    for line in sys.stdin:
        cmd = line.strip()
        if cmd == "quit":
            break
        if cmd == "run":
            print(json.dumps(case.run()), flush=True)
        else:
            print(json.dumps({"error": f"unknown command {cmd!r}"}), flush=True)


if __name__ == "__main__":
    main()
