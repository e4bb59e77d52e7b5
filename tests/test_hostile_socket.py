"""The control socket against hostile and careless clients: many connections, idle and slow ones,
pipelining, clients that never read, out of file descriptors, malformed requests. Each test is
bounded in time (socket timeouts everywhere; the server's own timers run on an injected clock, no
long sleeps) and never asserts a wall-clock rate.

Most tests run an in-process ControlServer over a small fake daemon (it answers commands from its
own "loop" thread through `post`, and publishes snapshots like the loop); where the real loop
matters (does a status storm disturb it?) a real `robotd run` on the mock bus.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import resource
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import replace

import pytest

from robotd.apps import robotctl
from robotd.core.bounds import LIMITS
from robotd.core.errors import UserError
from robotd.daemon.server import ControlServer
from robotd.protocol.client import connect, request_raw
from tests.conftest import ROOT
from tests.support.clocks import SetClock
from tests.support.fake_daemon import FakeDaemon

TIMEOUT = 10.0  # s: any single socket wait of these tests


@pytest.fixture
def serve():
    """serve(**limits, daemon=…, clock=…) → (server, daemon, path); all stopped afterwards."""
    started: list[tuple[ControlServer, FakeDaemon, str]] = []
    tmp = tempfile.mkdtemp(prefix="rs", dir="/tmp")  # AF_UNIX paths are short

    def make(daemon: FakeDaemon | None = None, clock=None, **limits):
        daemon = daemon or FakeDaemon()
        path = os.path.join(tmp, f"s{len(started)}.sock")
        kw = {"clock": clock} if clock is not None else {}
        server = ControlServer(daemon, path, limits=replace(LIMITS, **limits), **kw)
        server.start()
        started.append((server, daemon, path))
        return server, daemon, path

    yield make
    for server, daemon, _ in started:
        server.stop()
        daemon.close()
    shutil.rmtree(tmp, ignore_errors=True)


class Client:
    """A line-oriented client with a timeout on every wait."""

    def __init__(self, path: str, timeout: float = TIMEOUT):
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.sock.settimeout(timeout)
        connect(self.sock, path, timeout)
        self.buf = b""

    def send(self, payload) -> None:
        data = payload if isinstance(payload, bytes) else json.dumps(payload).encode() + b"\n"
        self.sock.sendall(data)

    def line(self) -> bytes:
        """The next line; b"" at end of file."""
        while b"\n" not in self.buf:
            chunk = self.sock.recv(65536)
            if not chunk:
                rest, self.buf = self.buf, b""
                return rest
            self.buf += chunk
        line, self.buf = self.buf.split(b"\n", 1)
        return line

    def reply(self) -> dict:
        line = self.line()
        assert line, "the server closed the connection without a reply"
        return json.loads(line)

    def ask(self, payload) -> dict:
        self.send(payload)
        return self.reply()

    def closed(self) -> bool:
        """Whether the server has closed its end (after the lines it sent)."""
        return self.line() == b"" and self.sock.recv(1) == b""

    def close(self) -> None:
        self.sock.close()


def wait_for(predicate, what: str, timeout: float = TIMEOUT) -> None:
    t0 = time.monotonic()
    while not predicate():
        assert time.monotonic() - t0 < timeout, f"not within {timeout} s: {what}"
        time.sleep(0.01)


# --- many connections -------------------------------------------------------------------------
@contextlib.contextmanager
def open_files(n: int):
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if hard != resource.RLIM_INFINITY and hard < n:
        pytest.skip(f"needs {n} file descriptors (hard limit {hard})")
    resource.setrlimit(resource.RLIMIT_NOFILE, (max(soft, n), hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))


def test_2000_idle_connections_no_thread_each_limit_then_serving(serve):
    limit = LIMITS.connections
    with open_files(2000 + limit + 200):
        server, _, path = serve()
        threads = threading.active_count()
        clients = [Client(path) for _ in range(2000)]
        wait_for(lambda: server.open_connections == limit, f"{limit} connections held")
        assert threading.active_count() == threads  # no thread per connection
        for c in clients[limit:]:  # the kernel queues connections in order: these came last
            reply = c.reply()
            assert not reply["ok"] and "too many connections" in reply["error"]
            assert c.closed()
        for c in clients[:limit]:  # the first ones are served, all from the same thread
            assert c.ask({"cmd": "status"})["state"] == "running"
        assert threading.active_count() == threads
        for c in clients:
            c.close()
        wait_for(lambda: server.open_connections == 0, "every connection closed")
        fresh = Client(path)
        assert fresh.ask({"cmd": "status"})["ok"]
        fresh.close()


SERVE_LOW_FDS = """
import resource, sys, time
from tests.support.fake_daemon import FakeDaemon
from robotd.daemon.logs import setup
from robotd.daemon.server import ControlServer
setup()
server = ControlServer(FakeDaemon(), sys.argv[1])
server.start()
print("ready", resource.getrlimit(resource.RLIMIT_NOFILE)[0], flush=True)
time.sleep(120)
"""


@pytest.mark.slow
def test_out_of_file_descriptors_is_survived(tmp_path):
    """1 000 connections opened and closed under a 64-descriptor limit: the server is out of
    descriptors for a while (clients waiting get an error line), then answers again."""
    path = str(tmp_path / "s.sock")
    nofile = 64
    proc = subprocess.Popen(
        [sys.executable, "-c", SERVE_LOW_FDS, path], cwd=ROOT, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_NOFILE,
                                              (nofile, resource.getrlimit(
                                                  resource.RLIMIT_NOFILE)[1])))
    try:
        assert proc.stdout.readline().split() == ["ready", str(nofile)], proc.stderr.read()
        started = time.monotonic()
        refused = 0
        for round_ in range(10):  # 10 rounds of 100 at once: more than the process can hold
            clients = [Client(path) for _ in range(100)]
            if round_ == 0:  # beyond 64: accepted and refused through the reserve descriptor
                deadline = time.monotonic() + TIMEOUT
                for c in clients[-20:]:
                    c.sock.settimeout(max(0.01, deadline - time.monotonic()))
                    with contextlib.suppress(OSError):
                        refused += b"out of file descriptors" in c.line()
            for c in clients:
                c.close()
        assert refused > 0
        t0 = time.monotonic()
        while True:  # accepting resumes by itself after the back-off
            c = Client(path)
            try:
                reply = c.ask({"cmd": "status"})
            except (BrokenPipeError, ConnectionResetError):
                # refused before the request was written: the server sent its error line and
                # closed (a loaded machine lets it get there first); the line is still readable
                text = b""
                with contextlib.suppress(OSError):
                    text = c.line()
                assert not text or b"out of file descriptors" in text, text
                reply = {"ok": False, "error": "out of file descriptors"}
            finally:
                c.close()
            if reply["ok"]:
                break
            assert "out of file descriptors" in reply["error"]
            assert time.monotonic() - t0 < TIMEOUT, "the socket never answered again"
            time.sleep(0.05)
        assert reply["state"] == "running"
        assert proc.poll() is None
    finally:
        proc.kill()
        _, err = proc.communicate(timeout=TIMEOUT)
    lines = [x for x in err.splitlines() if "out of file descriptors" in x]
    elapsed = time.monotonic() - started  # logged, at most once per client_error_log_seconds
    assert 1 <= len(lines) <= 1 + elapsed / LIMITS.client_error_log_seconds, err
    assert "Traceback" not in err


# --- slow, idle, pipelining and non-reading clients --------------------------------------------
def test_slow_and_idle_clients_are_closed_after_their_timeouts(serve):
    clock = SetClock(1000.0)
    server, _, path = serve(clock=clock, idle_seconds=30.0, partial_line_seconds=5.0)
    idle, slow, good = Client(path), Client(path), Client(path)
    slow.send(b'{"cmd": "sta')
    assert good.ask({"cmd": "status"})["ok"]  # the server has read the slow client's bytes
    clock.t += 6.0
    assert good.ask({"cmd": "status"})["ok"]
    line = slow.line()
    assert b"not finished within 5 s" in line and slow.closed()
    clock.t += 25.0  # 31 s since idle's connect, 25 s since good's last request
    line = idle.line()
    assert b"idle for 30 s" in line and idle.closed()
    assert good.ask({"cmd": "status"})["ok"]
    assert server.open_connections == 1
    for c in (idle, slow, good):
        c.close()


def test_pipelined_requests_are_answered_in_order_one_in_flight(serve):
    daemon = FakeDaemon(publish_every=0.02)
    server, _, path = serve(daemon=daemon, requests_per_second=1e6, request_burst=1000)
    c = Client(path)
    lines = []
    for i in range(300):
        lines.append(json.dumps({"cmd": "target", "track": "t", "value": [i]}) if i % 2 else
                     '{"cmd": "status"}')
    c.send(("\n".join(lines) + "\n").encode())
    for i in range(300):
        reply = c.reply()
        assert reply["ok"], reply
        if i % 2:
            assert reply["value"] == [i]
        else:
            assert reply["state"] == "running"
    # The loop never saw more than one of this client's commands at a time, in order...
    assert [a["value"][0] for _, a in daemon.posted] == list(range(1, 300, 2))
    # ...and each snapshot was formatted at most once, whatever the number of status requests.
    assert 1 <= server.formatted <= daemon.published
    c.close()


def test_status_is_formatted_once_per_snapshot(serve):
    daemon = FakeDaemon()
    server, _, path = serve(daemon=daemon, requests_per_second=1e6, request_burst=1000)
    clients = [Client(path) for _ in range(20)]
    for _ in range(10):
        for c in clients:
            c.send({"cmd": "status"})
        for c in clients:
            assert c.reply()["state"] == "running"
    assert server.formatted == 1
    daemon.publish("paused")
    assert clients[0].ask({"cmd": "status"})["state"] == "paused"
    assert server.formatted == 2
    for c in clients:
        c.close()


def test_request_rate_is_paced_never_dropped(serve):
    clock = SetClock(1000.0)
    server, daemon, path = serve(clock=clock, requests_per_second=5.0, request_burst=5)
    c = Client(path)
    c.send(b"".join(json.dumps({"cmd": "target", "track": "t", "value": [i]}).encode() + b"\n"
                    for i in range(12)))
    got = [c.reply()["value"][0] for _ in range(5)]  # the burst
    c.sock.settimeout(0.3)
    with pytest.raises(TimeoutError):
        c.line()  # the clock stands still: the budget is spent, the rest waits unread
    c.sock.settimeout(TIMEOUT)
    clock.t += 1.0  # five more
    got += [c.reply()["value"][0] for _ in range(5)]
    clock.t += 1.0
    got += [c.reply()["value"][0] for _ in range(2)]
    assert got == list(range(12))
    assert len(daemon.posted) == 12
    c.close()


def test_a_client_that_never_reads_is_closed_and_others_are_served(serve):
    server, _, path = serve(requests_per_second=1e6, request_burst=10 ** 6,
                            reply_backlog_bytes=64 * 1024)
    hog = Client(path)
    errors: list[BaseException] = []

    def flood():
        try:
            hog.send(b'{"cmd": "status"}\n' * 50_000)  # ~50 MB of replies, never read
        except OSError as exc:  # the server closed it
            errors.append(exc)

    t = threading.Thread(target=flood, daemon=True)
    t.start()
    good = Client(path)
    wait_for(lambda: server.open_connections == 1, "the non-reading client closed")
    for _ in range(5):
        assert good.ask({"cmd": "status"})["ok"]
    t.join(timeout=TIMEOUT)
    assert not t.is_alive()
    hog.close()
    good.close()


def test_a_loop_that_does_not_answer_gets_an_error_reply(serve):
    clock = SetClock(1000.0)
    server, daemon, path = serve(daemon=FakeDaemon(answer=False), clock=clock)
    c = Client(path)
    c.send({"cmd": "pause"})
    c.send({"cmd": "status"})
    wait_for(lambda: daemon.posted, "the command posted")
    clock.t += LIMITS.reply_seconds + 1
    reply = c.reply()
    assert not reply["ok"] and "has not answered in time" in reply["error"]
    assert c.reply()["ok"]  # the next request is served
    c.close()


# --- malformed requests -----------------------------------------------------------------------
HOSTILE = [
    (b'{"cmd":"status","cmd":"shutdown"}', "duplicate key"),
    (b'{"cmd":"target","track":"t","value":[1],"track":"u"}', "duplicate key"),
    (b"[" * 60_000, "JSON nested 60000 deep (at most 16)"),
    (b"[" * 100_000, "longer than"),
    (b'{"cmd": "target", "value": ' + b"[" * 17 + b"]" * 17 + b"}", "nested"),
    (b'{"cmd": "status"' + b"x" * (LIMITS.request_bytes + 10) + b"}", "longer than"),
    (b"\xff\xfe\x00garbage\x80", "not UTF-8"),
    (bytes(range(1, 10)) + bytes(range(11, 128)), "not JSON"),
    (b'{"cmd": "target", "track": "t", "value": [NaN]}', "NaN is not JSON"),
    (b'{"cmd": "target", "track": "t", "value": [1e400]}', "finite"),
    (b'"status"', "a request is a JSON object"),
    (b'{"cmd": "status", "verbose": true}', "unknown key"),
    (b'{"cmd": "fly"}', "unknown cmd"),
    (b'{"cmd": "reboot", "id": 300}', "reboot.id: an integer in 0..252"),
    (b'{"cmd": "torque", "on": true}', "torque.on"),
    (b'{"cmd": "record", "action": "begin", "file": "x"}', "record.action: one of"),
    (b'{"cmd": "record", "action": "start"}', "record start needs a file"),
    (b'{"cmd": "target", "track": "t", "value": ' + json.dumps([0.0] * 65).encode() + b"}",
     "a list of 1 to 64"),
    (b"", "empty request"),
]


def test_hostile_requests_get_one_line_errors_and_the_server_keeps_serving(serve, caplog):
    clock = SetClock(1000.0)  # stands still: one log line of client errors per interval
    server, daemon, path = serve(clock=clock, requests_per_second=1e6, request_burst=1000)
    c = Client(path)
    with caplog.at_level(logging.INFO, logger="robotd.socket"):
        for line, expected in HOSTILE:
            reply = c.ask(line + b"\n")
            assert reply["ok"] is False and expected in reply["error"], (line[:60], reply)
            assert "internal" not in reply["error"]
        assert c.ask({"cmd": "status"})["ok"]  # the same connection, still in step
        huge = Client(path)  # a line that never ends: one error, the rest dropped
        huge.send(b"{" * (3 * LIMITS.request_bytes))
        assert "longer than" in huge.reply()["error"]
        huge.send(b"}\n")
        assert huge.ask({"cmd": "status"})["ok"]
    assert daemon.posted == []  # none of it reached the loop; nothing shut down
    records = [r for r in caplog.records if r.name == "robotd.socket"]
    assert len(records) == 1 and "refused a request" in records[0].getMessage()
    assert not any(r.exc_info for r in records)
    c.close()
    huge.close()


def test_internal_errors_are_logged_once_with_their_traceback(serve, caplog):
    daemon = FakeDaemon()
    server, _, path = serve(daemon=daemon, clock=SetClock(1000.0))
    with daemon._status_lock:
        daemon._snapshot = {**daemon._snapshot, "stats": None}  # formatting it raises
    c = Client(path)
    with caplog.at_level(logging.INFO, logger="robotd.socket"):
        for _ in range(5):
            reply = c.ask({"cmd": "status"})
            assert not reply["ok"] and "internal error" in reply["error"]
    daemon.publish()
    assert c.ask({"cmd": "status"})["ok"]
    records = [r for r in caplog.records if r.name == "robotd.socket"]
    assert sum(r.exc_info is not None for r in records) == 1 and len(records) <= 2
    c.close()


def test_a_path_that_is_not_a_socket_is_never_replaced(tmp_path):
    victim = tmp_path / "precious.txt"
    victim.write_text("keep me")
    daemon = FakeDaemon()
    try:
        with pytest.raises(UserError) as err:
            ControlServer(daemon, victim).start()
    finally:
        daemon.close()
    assert "not a socket" in str(err.value)
    assert victim.read_text() == "keep me"


# --- robotctl -----------------------------------------------------------------------------------
def test_robotctl_json_before_or_after_the_subcommand_and_exit_status(serve, capsys, tmp_path):
    _, daemon, path = serve()
    for argv in (["--socket", path, "status", "--json"], ["--json", "--socket", path, "status"],
                 ["status", "--socket", path, "--json"]):
        assert robotctl.main(argv) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["ok"] and out["state"] == "running" and out["stalled"] is False
    assert robotctl.main(["--socket", path, "status"]) == 0
    assert capsys.readouterr().out.startswith("state      running")
    # Paths as typed: the daemon resolves relative ones, not robotctl's working directory.
    assert robotctl.main(["--socket", path, "load", "moves/wave.yaml"]) == 0
    assert robotctl.main(["record", "start", "rec.npz", "--socket", path]) == 0
    assert daemon.posted[-2:] == [("load", {"file": "moves/wave.yaml"}),
                                  ("record", {"action": "start", "file": "rec.npz"})]
    assert robotctl.main(["--socket", path, "torque", "off"]) == 0
    assert daemon.posted[-1] == ("torque", {"on": False})
    capsys.readouterr()
    assert robotctl.main(["--socket", path, "pause", "--json"]) == 1  # refused
    assert json.loads(capsys.readouterr().out)["ok"] is False
    assert robotctl.main(["--socket", str(tmp_path / "none.sock"), "status"]) == 2
    with pytest.raises(SystemExit) as exc:
        robotctl.main(["--socket", path, "record", "start"])  # usage: no daemon asked
    assert exc.value.code == 2


# --- a real daemon ------------------------------------------------------------------------------
@pytest.mark.slow
def test_status_storm_and_hostile_lines_leave_the_real_loop_undisturbed(rig_factory):
    rig = rig_factory()
    rig.wait_ready()
    before = rig.wait_state("running")
    path = str(rig.sock)
    for line, expected in HOSTILE[:4]:
        reply = request_raw(path, line + b"\n")
        assert reply["ok"] is False and expected in reply["error"], reply
    failures: list[str] = []

    def client():
        try:
            c = Client(path, timeout=30.0)
            for _ in range(10):
                reply = c.ask({"cmd": "status"})
                if not reply.get("ok") or reply.get("state") != "running":
                    failures.append(str(reply)[:200])
            c.close()
        except Exception as exc:  # noqa: BLE001 - reported below
            failures.append(repr(exc))

    threads = [threading.Thread(target=client, daemon=True) for _ in range(200)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert not any(t.is_alive() for t in threads)
    assert failures == []
    after = rig.ctl(cmd="status")
    assert after["state"] == "running" and after["reason"] == "" and not after["stalled"], after
    # Status costs the daemon one formatting per snapshot (published at most every 50 ms of
    # the loop's time), however many clients ask: the loop's time is its ticks and skipped ticks.
    loop_seconds = ((after["ticks"] - before["ticks"]) + (after["overruns"] - before["overruns"])
                    ) / after["target_rate_hz"]
    requests = after["socket"]["requests"] - before["socket"]["requests"]
    formatted = after["socket"]["status_formatted"] - before["socket"]["status_formatted"]
    assert requests >= 2001 and formatted <= loop_seconds / 0.05 + 2, (requests, formatted,
                                                                       loop_seconds)
    print(f"2000 status requests: {formatted} formatted; overruns {before['overruns']} → "
          f"{after['overruns']} (the machine's load included)")
    assert rig.stop() == 0
    out = rig.output()
    assert "Traceback" not in out and "internal error" not in out
    assert len([x for x in out.splitlines() if "refused a request" in x]) <= 1


def test_a_last_line_without_newline_is_answered_before_the_close(serve):
    _, _, path = serve()
    c = Client(path)
    c.send({"cmd": "hold"})
    c.send(b'{"cmd": "status"}')  # no newline, then end of file (`printf … | nc -U`)
    c.sock.shutdown(socket.SHUT_WR)
    assert c.reply()["cmd"] == "hold"
    assert c.reply()["state"] == "running"
    assert c.closed()
    c.close()
