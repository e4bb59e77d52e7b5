"""The socket's pure parts: the command registry against the loop's handlers and robotctl, request
decoding (depth, duplicates, encodings), the status object's age."""

from __future__ import annotations

import inspect
import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robotd.apps import robotctl
from robotd.core.bounds import LIMITS
from robotd.daemon.loop import command_handlers
from robotd.daemon.stats import LoopStats
from robotd.protocol.commands import BY_NAME, COMMANDS, RequestError, reference_table, validate
from robotd.protocol.framing import decode, json_depth, parse
from robotd.protocol.records import format_status

_MISSING = inspect.Parameter.empty


def test_registry_and_the_loops_handlers_match_both_ways():
    handlers = command_handlers()  # every part's `cmd_<name>`, by command name
    registered = {c.name for c in COMMANDS if c.method is not None}
    assert registered == set(handlers)
    assert [c.name for c in COMMANDS if c.method is None] == ["status", "subscribe"]  # the server's
    for c in COMMANDS:
        if c.method is None:
            continue
        params = list(inspect.signature(handlers[c.name]).parameters.values())[1:]
        assert [p.name for p in params] == [a.name for a in c.args], c.name
        for p, a in zip(params, c.args, strict=True):
            assert (p.default is _MISSING) == a.required, (c.name, a.name)
            if not a.required and a.default is not None:
                assert p.default == a.default, (c.name, a.name)


def test_robotctl_is_built_from_the_registry(capsys):
    parser = robotctl.build_parser()
    with pytest.raises(SystemExit):
        parser.parse_args(["--help"])
    top = " ".join(capsys.readouterr().out.split())
    for c in COMMANDS:
        assert f"{c.name} {' '.join(c.help.split())}"[:40] in top, c.name
        with pytest.raises(SystemExit):
            parser.parse_args([c.name, "--help"])
        sub = " ".join(capsys.readouterr().out.split())
        for a in c.args:
            assert " ".join(a.help.split())[:50] in sub, (c.name, a.name)
    assert "robotd.protocol.commands" not in top  # help, not internals
    assert "| `{\"cmd\": \"target\"}` |" in reference_table()


@pytest.mark.parametrize("argv, payload", [
    (["status"], {"cmd": "status"}),
    (["target", "right_hand", "0.1", "0", "0.2", "--duration", "2"],
     {"cmd": "target", "track": "right_hand", "value": [0.1, 0.0, 0.2], "duration": 2.0}),
    (["target", "sway", "0.01", "0"], {"cmd": "target", "track": "sway", "value": [0.01, 0.0]}),
    (["load", "../x.yaml"], {"cmd": "load", "file": "../x.yaml"}),
    (["reboot", "12"], {"cmd": "reboot", "id": 12}),
    (["torque", "off"], {"cmd": "torque", "on": False}),
    (["record", "start", "a.npz"], {"cmd": "record", "action": "start", "file": "a.npz"}),
    (["record", "stop"], {"cmd": "record", "action": "stop"}),
    (["shutdown", "--json"], {"cmd": "shutdown"}),
])
def test_robotctl_payloads_are_valid_requests(argv, payload):
    sent = robotctl.payload_of(robotctl.build_parser().parse_args(argv))
    assert sent == payload
    assert validate(sent).args == {k: v for k, v in payload.items() if k != "cmd"}


@pytest.mark.parametrize("request_, message", [
    ({"cmd": "target", "track": "t", "value": [1, True]}, "target.value: a list of"),
    ({"cmd": "target", "track": "t", "value": [1], "duration": 0}, "target.duration: a finite "
                                                                   "number > 0 (got 0)"),
    ({"cmd": "target", "track": "t", "value": [10 ** 400]}, "target.value"),
    ({"cmd": "target", "value": [1]}, "target.track: missing"),
    ({"cmd": "reboot", "id": 1.0}, "reboot.id: an integer in 0..252 (got 1.0)"),
    ({"cmd": "reboot", "id": True}, "reboot.id"),
    ({"cmd": "load", "file": "a\x00b"}, "load.file: a string"),
    ({"cmd": "record", "action": "stop", "file": "x"}, "record stop takes no file"),
    ({"cmd": "hold", "now": 1}, 'hold: unknown key "now" (it takes no arguments)'),
    ({"cmd": "pause", "now": 1}, 'pause: unknown key "now" (it takes at)'),
    ({"track": "t"}, "missing cmd"),
    ({"cmd": 3}, "unknown cmd 3"),
])
def test_invalid_requests_name_the_key_the_value_and_what_is_allowed(request_, message):
    with pytest.raises(RequestError) as exc:
        validate(request_)
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_decode_rejects_duplicates_at_any_depth_and_strings_hide_brackets():
    with pytest.raises(RequestError, match='duplicate key "a"'):
        decode(b'{"cmd": "x", "v": {"a": 1, "a": 2}}')
    name = "[" * 1000 + '\\"{' * 100 + "{"
    deep_in_string = json.dumps({"cmd": "load", "file": name}).encode()
    assert parse(deep_in_string).args["file"].startswith("[[[")
    with pytest.raises(RequestError, match="not JSON"):
        decode(b'{"cmd": "status"')


def _depth(value) -> int:
    if isinstance(value, list):
        return 1 + max((_depth(v) for v in value), default=0)
    if isinstance(value, dict):
        return 1 + max((_depth(v) for v in value.values()), default=0)
    return 0


_json = st.recursive(st.none() | st.booleans() | st.integers() | st.text(alphabet='[]{}"\\ab'),
                     lambda inner: st.lists(inner, max_size=3) |
                     st.dictionaries(st.text(alphabet='[]{}"\\ab', max_size=4), inner,
                                     max_size=3), max_leaves=30)


@settings(max_examples=200, deadline=None)
@given(_json)
def test_json_depth_counts_nesting_outside_strings(value):
    line = json.dumps(value).encode()
    assert json_depth(line) == _depth(value)


def test_status_age_and_stalled():
    snap = {"state": "running", "reason": "", "now": 10.0, "stats": LoopStats(0.005),
            "solution": None, "present": None, "goals": [], "torques": [], "planned": [],
            "last_seen": {}, "t": 1.0, "corrected": 0, "invalid": 0, "torque": True,
            "recording": None, "choreography": "c"}
    fresh = format_status(snap, [], now=10.2)
    assert fresh["age_ms"] == 200.0 and fresh["stalled"] is False and fresh["state"] == "running"
    stuck = format_status(snap, [], now=10.0 + LIMITS.status_stale_seconds + 0.5)
    assert stuck["stalled"] is True and stuck["state"] == "running"
    assert format_status({**snap, "state": "stopped"}, [], now=100.0)["stalled"] is False
    first = format_status({"state": "starting"}, [], now=5.0)
    assert first == {"state": "starting", "reason": "", "age_ms": None, "stalled": False}
    json.dumps(fresh, allow_nan=False)
    shown = format_status({**snap, "loading": "wave.yaml", "goals_array": [1.0]}, [], now=10.0)
    assert shown["loading"] == "wave.yaml" and "goals_array" not in shown and "now" not in shown


def test_every_command_has_help_and_each_argument_a_json_type():
    for c in COMMANDS:
        assert c.help and BY_NAME[c.name] is c
        for a in c.args:
            assert a.help and a.allowed()


def test_target_lines_are_per_sender_whatever_its_connections(caplog):
    """A node streaming poses (each target on a new connection or all on one) logs the first
    target and then one line a while with the count held back; another sender is not held back
    by it; a count still held when its sender goes quiet is logged by the flush."""
    import logging

    from robotd.daemon.socket_log import TargetLines

    now = [0.0]
    lines = TargetLines(1.0, lambda: now[0])
    taken = []
    for k in range(100):  # 50 a second for 2 s from the bridge
        now[0] = 0.02 * k
        taken.append(lines.take("ros2 (pid 7, uid 0)"))
    assert [x for x in taken if x is not None] == [0, 49]  # at 0 s and at 1 s
    assert lines.take("robotctl (pid 9, uid 0)") == 0  # another sender: logged at once
    assert lines.due() == pytest.approx(2.0)
    with caplog.at_level(logging.INFO, logger="robotd.socket"):
        lines.flush(1.99)
        assert not caplog.records
        lines.flush(2.0)
    assert [r.getMessage() for r in caplog.records] == [
        "command target: 49 more from ros2 (pid 7, uid 0)"]
    assert lines.due() is None


def test_target_lines_remember_a_bounded_number_of_senders():
    from robotd.daemon.socket_log import TargetLines

    now = [0.0]
    lines = TargetLines(1.0, lambda: now[0], senders=8)
    for k in range(1000):
        now[0] = 1e-4 * k
        assert lines.take(f"pid {k}") == 0
        assert len(lines._next) <= 9
