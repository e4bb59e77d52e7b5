"""Mutated configs end in a valid robot or a clean ConfigError — never any other exception."""

from __future__ import annotations

import copy
import re

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robotd.errors import ConfigError
from robotd.model import load_robot
from tests.conftest import CONFIGS, MINI

SUPPRESS = [HealthCheck.function_scoped_fixture]
LINE = re.compile(r"^[^:\n]+:\d+: .+: .+$")
OP3 = yaml.safe_load((CONFIGS / "op3.yaml").read_text())

values = st.one_of(
    st.none(), st.booleans(), st.integers(-300, 5000),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
    st.lists(st.floats(-3, 3), max_size=4), st.dictionaries(st.text(max_size=5), st.integers(),
                                                            max_size=2))


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


@st.composite
def mutated(draw, base):
    data = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 4))):
        paths = [p for p in _paths(data) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = data
        for key in path[:-1]:
            parent = parent[key]
        key = path[-1]
        action = draw(st.sampled_from(["delete", "replace", "rename", "add"]))
        if action == "delete":
            del parent[key]
        elif action == "replace":
            parent[key] = draw(values)
        elif action == "rename" and isinstance(parent, dict):
            parent[key + "x" if isinstance(key, str) else key] = parent.pop(key)
        elif action == "add" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=6))] = draw(values)
    return data


def _load(tmp_path, data):
    path = tmp_path / "fuzz.yaml"
    path.write_text(yaml.safe_dump(data, allow_unicode=True))
    try:
        load_robot(path)
    except ConfigError as exc:
        assert exc.lines
        for line in exc.lines:
            assert LINE.match(line) and "\n" not in line, line


@settings(max_examples=300, deadline=None, suppress_health_check=SUPPRESS)
@given(data=mutated(MINI))
def test_mutated_mini_configs(tmp_path, data):
    _load(tmp_path, data)


@settings(max_examples=60, deadline=None, suppress_health_check=SUPPRESS)
@given(data=mutated(OP3))
def test_mutated_op3_configs(tmp_path, data):
    _load(tmp_path, data)


@settings(max_examples=100, deadline=None, suppress_health_check=SUPPRESS)
@given(text=st.text(max_size=200))
def test_arbitrary_text_is_a_clean_error(tmp_path, text):
    path = tmp_path / "fuzz.yaml"
    path.write_text(text)
    try:
        load_robot(path)
    except ConfigError as exc:
        for line in exc.lines:
            assert line.startswith(str(path)), line
