"""The control socket: newline-delimited JSON on a Unix socket, served outside the tick.

Requests: {"cmd": "status"} · {"cmd": "target", "track": T, "value": [...], "duration": s}
· {"cmd": "load", "file": F} · pause · hold · resume · {"cmd": "reboot", "id": N}
· {"cmd": "torque", "on": false} · {"cmd": "record", "action": "start", "file": F}
· {"cmd": "record", "action": "stop"} · shutdown. Every reply: {"ok": true, …} or
{"ok": false, "error": "…"}. Malformed, unknown or oversized requests get an error reply; a client
never blocks the loop (status is a snapshot; commands wait at most a few ticks).
"""

from __future__ import annotations

import json
import logging
import math
import os
import socket
import threading
from pathlib import Path

from robotd.daemon.loop import Daemon
from robotd.errors import UserError

log = logging.getLogger("robotd.socket")

MAX_REQUEST = 64 * 1024  # bytes per line
COMMANDS = {
    "status": {}, "pause": {}, "hold": {}, "resume": {}, "shutdown": {},
    "target": {"track": str, "value": list, "duration": (int, float)},
    "load": {"file": str}, "reboot": {"id": int}, "torque": {"on": bool},
    "record": {"action": str, "file": str},
}
REQUIRED = {"target": {"track", "value"}, "load": {"file"}, "reboot": {"id"}, "torque": {"on"},
            "record": {"action"}}


def validate(request: object) -> tuple[str, dict] | str:
    """(command, arguments) or an error message."""
    if not isinstance(request, dict):
        return "a request is a JSON object like {\"cmd\": \"status\"}"
    cmd = request.get("cmd")
    if not isinstance(cmd, str) or cmd not in COMMANDS:
        return f"unknown cmd {cmd!r} (expected one of {', '.join(COMMANDS)})"
    spec = COMMANDS[cmd]
    args = {k: v for k, v in request.items() if k != "cmd"}
    unknown = set(args) - set(spec)
    if unknown:
        return f"{cmd}: unknown key(s) {', '.join(sorted(unknown))} (expected {', '.join(spec)})"
    missing = REQUIRED.get(cmd, set()) - set(args)
    if missing:
        return f"{cmd}: missing {', '.join(sorted(missing))}"
    for key, value in args.items():
        want = spec[key]
        if isinstance(value, bool) and want is not bool:
            return f"{cmd}.{key}: wrong type (got {value!r})"
        if not isinstance(value, want):
            return f"{cmd}.{key}: wrong type (got {value!r})"
        if isinstance(value, float) and not math.isfinite(value):
            return f"{cmd}.{key}: must be finite (got {value!r})"
    if cmd == "target":
        vals = args["value"]
        if not vals or len(vals) > 64 or not all(
                isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
                for x in vals):
            return f"target.value: a list of finite numbers (got {vals!r})"
    return cmd, args


class ControlServer:
    def __init__(self, daemon: Daemon, path: str | Path, mode: int = 0o660):
        self.daemon = daemon
        self.path = Path(path)
        self.mode = mode
        self.sock: socket.socket | None = None
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    def start(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.path.exists() or self.path.is_symlink():
            probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            try:
                probe.connect(str(self.path))
                probe.close()
                raise UserError(f"{self.path}: another robotd answers on this socket")
            except (ConnectionRefusedError, FileNotFoundError):
                self.path.unlink(missing_ok=True)
            finally:
                probe.close()
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        sock.bind(str(self.path))
        os.chmod(self.path, self.mode)
        sock.listen(8)
        sock.settimeout(0.2)
        self.sock = sock
        t = threading.Thread(target=self._accept, name="robotd-socket", daemon=True)
        t.start()
        self._threads.append(t)

    def stop(self) -> None:
        self._stop.set()
        if self.sock is not None:
            self.sock.close()
        self.path.unlink(missing_ok=True)

    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self.sock.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            t = threading.Thread(target=self._serve, args=(conn,), daemon=True,
                                 name="robotd-client")
            t.start()

    def _serve(self, conn: socket.socket) -> None:
        conn.settimeout(30)
        buf = b""
        try:
            while not self._stop.is_set():
                try:
                    chunk = conn.recv(65536)
                except TimeoutError:
                    return
                if not chunk:
                    return
                buf += chunk
                while b"\n" in buf:
                    line, buf = buf.split(b"\n", 1)
                    conn.sendall(self._answer(line) + b"\n")  # every line gets a reply
                if len(buf) > MAX_REQUEST:
                    conn.sendall(json.dumps({"ok": False, "error": f"request longer than "
                                             f"{MAX_REQUEST} bytes"}).encode() + b"\n")
                    return
        except OSError:
            return
        finally:
            conn.close()

    def _answer(self, line: bytes) -> bytes:
        try:
            return json.dumps(self._reply(line), allow_nan=False).encode()
        except ValueError:
            return json.dumps({"ok": False, "error": "reply not representable"}).encode()
        except Exception as exc:  # noqa: BLE001 - no request may take the server down
            log.exception("socket request failed")
            return json.dumps({"ok": False, "error": f"internal error: {exc}"}).encode()

    def _reply(self, line: bytes) -> dict:
        if len(line) > MAX_REQUEST:
            return {"ok": False, "error": f"request longer than {MAX_REQUEST} bytes"}
        try:
            request = json.loads(line)
        except (ValueError, UnicodeDecodeError) as exc:
            return {"ok": False, "error": f"not JSON: {exc}"}
        checked = validate(request)
        if isinstance(checked, str):
            return {"ok": False, "error": checked}
        if checked[0] == "status":
            return {"ok": True, **self.daemon.status()}
        return self.daemon.submit(*checked)
