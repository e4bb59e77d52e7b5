"""`robotd check` end to end, as a separate process."""

from __future__ import annotations

import json
import re

import pytest

from tests.conftest import CONFIGS, run_robotd


@pytest.mark.slow
def test_check_op3_json():
    out = run_robotd("check", CONFIGS / "op3.yaml", "--json")
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert s["name"] == "robotis_op3" and s["nq"] == 27 and s["nv"] == 26
    assert round(s["mass"], 3) == 3.147
    assert len(s["com"]) == 3 and 0.2 < s["com"][2] < 0.3
    assert len(s["joints"]) == 20
    assert {j["id"] for j in s["joints"]} == set(range(1, 21))
    assert all(set(j) >= {"name", "id", "servo", "range"} for j in s["joints"])
    assert {c["name"] for c in s["contacts"]} == {"l_foot", "r_foot"}
    assert all(len(c["polygon"]) == 8 and c["frame"] for c in s["contacts"])
    assert s["bus"]["baudrate"] == 2_000_000 and s["bus"]["protocol"] == 2.0
    assert s["support_area"] > 2 * 0.0097  # both soles plus the gap between them


@pytest.mark.slow
def test_check_human34_text():
    out = run_robotd("check", CONFIGS / "human34.yaml")
    assert out.returncode == 0, out.stderr
    assert "human34" in out.stdout and "nq 35  nv 34" in out.stdout
    assert "73.000 kg" in out.stdout and "support polygon" in out.stdout
    servo_rows = [line for line in out.stdout.splitlines()
                  if re.match(r"^\s+\d+\s+\S+\s+XM430-W350\s", line)]
    assert len(servo_rows) == 28


@pytest.mark.slow
def test_check_human34_json_nv():
    s = json.loads(run_robotd("check", CONFIGS / "human34.yaml", "--json").stdout)
    assert s["nv"] == 34 and len(s["joints"]) == 28


def _broken(tmp_path, old: str, new: str, name="robot.yaml"):
    text = (CONFIGS / "op3.yaml").read_text()
    assert old in text
    text = text.replace(old, new, 1)
    path = tmp_path / name
    path.write_text(text)
    line = 1 + next(i for i, t in enumerate(text.splitlines()) if new.splitlines()[0] in t)
    return path, line


@pytest.mark.parametrize("old,new,keypath", [
    ("  l_knee: {id: 14, servo: XM430-W350, range: [0.0, 2.3]}",
     "  l_knee: {id: 14, servo: XM430-W350, rnage: [0.0, 2.3]}", "joints.l_knee.rnage"),
    ("  head_tilt: {id: 20,", "  head_tilt: {id: 19,", "joints.head_tilt.id"),
    ("  r_el: {id: 5, servo: XM430-W350, range: [-0.6, 1.6]}",
     "  r_el: {id: 5, servo: XM430-W350, range: [1.6, -0.6]}", "joints.r_el.range"),
    ("  rate_hz: 200", "  rate_hz: 5000", "control.rate_hz"),
])
@pytest.mark.slow
def test_user_errors_are_one_line_with_file_line_and_key(tmp_path, old, new, keypath):
    path, line = _broken(tmp_path, old, new)
    out = run_robotd("check", path)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith(f"{path}:{line}: {keypath}: "), lines[0]
    assert "Traceback" not in out.stderr and out.stdout == ""


@pytest.mark.slow
def test_missing_urdf_is_one_line(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text("name: lost\nmodel:\n  urdf: meshes/lost.urdf\n")
    out = run_robotd("check", path)
    assert out.returncode == 2
    assert out.stderr.strip() == (
        f"{path}:3: model.urdf: file not found (got 'meshes/lost.urdf', "
        f"expected a URDF file relative to {tmp_path})")


def test_missing_config_file():
    out = run_robotd("check", "no/such/robot.yaml")
    assert out.returncode == 2 and out.stderr.strip() == "no/such/robot.yaml: file not found"


def test_config_reference_lists_every_key():
    out = run_robotd("config-reference")
    assert out.returncode == 0
    for key in ("joints.<name>.range", "contacts.<name>.mu", "control.rate_hz",
                "model.links[].joint.axis", "bus.return_delay", "control.stop.torque"):
        assert re.search(rf"\| `{re.escape(key)}` \|", out.stdout), key
    defaults = {row.split("|")[1].strip(" `"): row.split("|")[4].strip()
                for row in out.stdout.splitlines()[2:]}
    # A section's default is its keys' rows, not a dump of the whole section in one cell.
    assert defaults["control"] == defaults["control.gains"] == "the defaults of its keys"
    # Where a section sets its keys otherwise than they default, it says how.
    assert defaults["control.gains.contact"] == "{kp: 25.0, kd: 10.0}"
    assert defaults["control.gains.contact.kp"] == "required"
    assert not any("Spec(" in d for d in defaults.values()), \
        [k for k, d in defaults.items() if "Spec(" in d]


@pytest.mark.slow
def test_limits_table_lists_every_limit_with_what_it_bounds():
    """`robotd limits` (the table of docs/reference/limits.md): one row per limit, each with its
    value and the comment beside it in robotd/core/bounds.py."""
    from dataclasses import fields

    from robotd.core.bounds import LIMITS, Limits

    out = run_robotd("limits")
    assert out.returncode == 0, out.stderr
    rows = {line.split("|")[1].strip(" `"): line.split("|")[2:4]
            for line in out.stdout.splitlines()[2:]}
    assert set(rows) == {f.name for f in fields(Limits)}
    for name in ("yaml_nodes", "urdf_links", "choreography_seconds", "keyframes_total"):
        value, meaning = rows[name]
        assert float(value.replace("_", "")) == getattr(LIMITS, name) and meaning.strip(), name
