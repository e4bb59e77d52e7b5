"""The control socket: newline-delimited JSON on a Unix socket, served by one selector thread.

Every request line gets exactly one reply line, in order: `{"ok": true, …}` or
`{"ok": false, "error": "…"}`. The commands and their arguments are `robotd.protocol.commands`,
the framing `robotd.protocol.framing`. `status` is answered here from the loop's last snapshot
(formatted once per snapshot, the same bytes for every client until the next one); every other
command is posted to the loop, which applies it at a tick boundary and hands the reply back
without ever waiting for a client.

One thread, non-blocking sockets, no thread per connection. What a client can cost is bounded
(`LIMITS`, "control socket"): connections, line length, JSON depth, one request in flight per
connection (the next line is parsed when the previous reply is queued), requests per second
(excess lines are read later, never dropped), unread replies (a client that does not read is
closed), idle connections and unfinished lines (closed after their timeouts). Running out of file
descriptors pauses accepting for a moment (a reserve descriptor answers the waiting clients with
an error line) and accepting resumes by itself. Client errors are logged at most once per
`client_error_log_seconds` with a count; internal errors once per place, with their traceback.

Every command posted to the loop and every state-stream subscription is logged with its sender:
the process and user on the other end of the connection (the kernel's SO_PEERCRED) and the
`client` the request names itself (robotd studio: its address and the browser's). A stream of
`target` lines from one connection (a drag) is logged at most once per
`client_error_log_seconds`, with the count of those held back.

The parts: `Listener` (binding, accepting, out of descriptors), `Connection` (one client's
buffers and budget), `StatusReply` (the status line), `StreamFanout` (the state stream),
`SocketLog` (throttled error lines), `peer` (SO_PEERCRED); this module does the I/O and the
order of things.
"""

from __future__ import annotations

import contextlib
import logging
import selectors
import socket
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

from robotd.core.bounds import LIMITS, Limits
from robotd.daemon.connection import Connection
from robotd.daemon.fanout import StreamFanout
from robotd.daemon.listener import Listener
from robotd.daemon.peer import peer_of, sender
from robotd.daemon.socket_log import SocketLog, TargetLines
from robotd.daemon.status_reply import StatusReply
from robotd.protocol import commands
from robotd.protocol.commands import RequestError
from robotd.protocol.framing import error_line, parse, reply_line

log = logging.getLogger("robotd.socket")


class ControlServer:
    """The control socket of one Daemon (`post`, `joints`, `clock`, `_snapshot` under
    `_status_lock`). `limits` and `clock` (the server's own timers) can be injected for tests."""

    def __init__(self, daemon, path: str | Path, mode: int = 0o660, limits: Limits = LIMITS,
                 clock: Callable[[], float] = time.monotonic):
        self.daemon = daemon
        self.path = Path(path)
        self.limits = limits
        self.clock = clock
        self._sel: selectors.BaseSelector | None = None
        self._conns: dict[int, Connection] = {}
        self._next_key = 1
        self._done: deque[tuple[int, int, dict]] = deque()
        self._wake_r, self._wake_w = socket.socketpair()
        for s in (self._wake_r, self._wake_w):
            s.setblocking(False)
        self._stopping = False
        self._thread: threading.Thread | None = None
        self._next_sweep = 0.0
        self.log = SocketLog(limits.client_error_log_seconds, clock)
        self.target_lines = TargetLines(limits.client_error_log_seconds, clock)
        self.listener = Listener(self.path, mode, limits, clock, self.log.client, self.log.fds)
        self.status = StatusReply(daemon, self.log.internal)
        self.stream = StreamFanout(daemon, limits, clock, self._conns.values, self._queue,
                                   self.log.client_error, self.log.internal)
        self.requests = 0  # request lines answered or posted

    # --- life cycle -------------------------------------------------------------------------
    def start(self) -> None:
        self.listener.bind()
        self._sel = selectors.DefaultSelector()
        self._sel.register(self._wake_r, selectors.EVENT_READ, "wake")
        self.listener.register(self._sel)
        self._thread = threading.Thread(target=self._serve, name="robotd-socket", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stopping = True
        self.wake()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        if self._thread is None or not self._thread.is_alive():
            self._close_all()
        self.listener.unlink()

    def wake(self) -> None:
        """Wake the selector (any thread; never blocks)."""
        with contextlib.suppress(BlockingIOError, OSError):
            self._wake_w.send(b"\0")

    @property
    def open_connections(self) -> int:
        return len(self._conns)

    @property
    def formatted(self) -> int:
        """Status snapshots formatted (at most one per snapshot)."""
        return self.status.formatted

    @property
    def stream_formatted(self) -> int:
        """Stream frames encoded (at most one per snapshot)."""
        return self.stream.formatted

    @property
    def frames(self) -> int:
        """Stream frames queued to subscribers."""
        return self.stream.frames

    def _close_all(self) -> None:
        for conn in list(self._conns.values()):
            self._close(conn)
        self.listener.close()
        for s in (self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                s.close()
        if self._sel is not None:
            with contextlib.suppress(OSError):
                self._sel.close()

    # --- the thread -------------------------------------------------------------------------
    def _serve(self) -> None:
        while not self._stopping:
            try:
                self._once()
            except Exception:  # noqa: BLE001 - the server never ends silently
                self.log.internal("the socket server")
                time.sleep(self.limits.socket_tick_seconds)
        self._close_all()

    def _timeout(self, now: float) -> float | None:
        """How long the selector may wait: forever with nobody connected."""
        timeout = None
        if self._conns:
            timeout = self.limits.socket_tick_seconds
        if self.stream.subscribers:  # new snapshots are looked for at twice the fastest stream rate
            timeout = min(timeout or 1.0, 0.5 / self.limits.stream_rate_hz)
        due = self.target_lines.due()
        if due is not None:  # a held count to log once its sender is quiet
            timeout = min(timeout or 1.0, max(0.0, due - now))
        if not self.listener.listening:
            timeout = min(timeout or self.limits.socket_tick_seconds,
                          max(0.0, self.listener.accept_at - now))
        return timeout

    def _once(self) -> None:
        assert self._sel is not None
        for key, mask in self._sel.select(self._timeout(self.clock())):
            what = key.data
            if what == "wake":
                with contextlib.suppress(BlockingIOError, OSError):
                    while self._wake_r.recv(4096):
                        pass
            elif what == "listen":
                self.listener.accept(self._sel, lambda: len(self._conns), self._opened)
            elif not what.closed:
                try:
                    if mask & selectors.EVENT_WRITE:
                        self._flush(what)
                    if mask & selectors.EVENT_READ and not what.closed:
                        self._read(what)
                except Exception:  # noqa: BLE001 - one connection never takes the rest down
                    self.log.internal("a connection")
                    self._close(what)
        self._replies()
        now = self.clock()
        self.stream.publish(now)
        if now >= self._next_sweep:
            self._next_sweep = now + self.limits.socket_tick_seconds
            self._sweep(now)
        due = self.target_lines.due()
        if due is not None and now >= due:
            self.target_lines.flush(now)

    def _opened(self, sock: socket.socket) -> None:
        """A connection accepted: its state, watched for its first line."""
        now = self.clock()
        conn = Connection(self._next_key, sock, now, float(self.limits.request_burst), now,
                          peer=peer_of(sock))
        self._next_key += 1
        self._conns[conn.key] = conn
        self._set_events(conn)

    # --- reading and parsing ----------------------------------------------------------------
    def _read(self, conn: Connection) -> None:
        try:
            data = conn.sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._close(conn)
            return
        conn.received(data, self.clock())
        self._advance(conn)

    def _advance(self, conn: Connection) -> None:
        """Parse and answer lines while no reply is awaited and the rate budget allows (lines
        held back are read later: the sweep refills the budget)."""
        lim = self.limits
        while not conn.closed and not conn.in_flight:
            line = conn.take_line()
            if line is None:
                if not conn.line_pending() and conn.overlong(lim.request_bytes):
                    message = f"request longer than {lim.request_bytes} bytes"
                    self.log.client_error(message)
                    self._queue(conn, error_line(message))  # the rest of it is dropped
                break
            self._request(conn, line)
        if conn.closed:
            return
        conn.note_partial(self.clock())
        self._finish_if_done(conn)
        if not conn.closed:
            self._set_events(conn)

    def _request(self, conn: Connection, line: bytes) -> None:
        self.requests += 1
        try:
            req = parse(line, self.limits)
        except RequestError as exc:
            message = " ".join(exc.lines)
            self.log.client_error(message)
            self._queue(conn, error_line(message))
            return
        if req.command.handler is None:  # answered here: status, subscribe
            if req.name == "subscribe":
                log.info("socket: state stream subscribed by %s", sender(req, conn.peer))
                self._queue(conn, self.stream.subscribe(conn, req.args))
            else:
                self._queue(conn, self.status.line(len(self._conns), self.requests))
            return
        self._log_command(conn, req)
        conn.seq += 1
        conn.in_flight = conn.seq
        conn.reply_due = self.clock() + req.command.reply_seconds
        key, seq = conn.key, conn.seq

        def on_done(reply: dict) -> None:  # loop thread: queue and wake, nothing else
            self._done.append((key, seq, reply))
            self.wake()

        self.daemon.post(req.name, req.args, on_done)

    def _log_command(self, conn: Connection, req: commands.Request) -> None:
        """The command and who sent it, in the log (a drag's target lines: once a while)."""
        held = ""
        who = sender(req, conn.peer)
        if req.name == "target":
            count = self.target_lines.take(who)
            if count is None:
                return
            if count:
                held = f" ({count} more target commands from it since the last such line)"
        args = " ".join(f"{k}={commands.show(v, 240)}" for k, v in req.args.items())
        log.info("command %s%s from %s%s", req.name, f" {args}" if args else "", who, held)

    def _replies(self) -> None:
        while self._done:
            key, seq, reply = self._done.popleft()
            conn = self._conns.get(key)
            if conn is None or conn.in_flight != seq:
                continue  # gone, or answered already (the loop was too late)
            conn.in_flight = 0
            try:
                data = reply_line(reply)
            except (TypeError, ValueError):
                self.log.internal("encoding a reply")
                data = error_line("internal error: the reply is not representable in JSON")
            self._queue(conn, data)
            self._advance(conn)

    # --- writing ----------------------------------------------------------------------------
    def _queue(self, conn: Connection, data: bytes) -> None:
        conn.outbuf += data
        if len(conn.outbuf) > self.limits.reply_backlog_bytes:
            self.log.client_error(f"a client does not read its replies (over "
                                  f"{self.limits.reply_backlog_bytes} bytes unread): closed")
            self._close(conn)
            return
        self._flush(conn)

    def _flush(self, conn: Connection) -> None:
        while conn.outbuf:
            try:
                n = conn.sock.send(conn.outbuf)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self._close(conn)
                return
            del conn.outbuf[:n]
            conn.last_active = self.clock()
        self._finish_if_done(conn)
        if not conn.closed:
            self._set_events(conn)

    def _finish_if_done(self, conn: Connection) -> None:
        """After the client's end of file: close once every line is answered and sent."""
        if conn.done():
            self._close(conn)

    def _set_events(self, conn: Connection) -> None:
        assert self._sel is not None
        want = 0
        if not conn.eof and not conn.line_pending():
            want |= selectors.EVENT_READ
        if conn.outbuf:
            want |= selectors.EVENT_WRITE
        if want == conn.events:
            return
        if conn.events == 0:
            self._sel.register(conn.sock, want, conn)
        elif want == 0:
            self._sel.unregister(conn.sock)
        else:
            self._sel.modify(conn.sock, want, conn)
        conn.events = want

    def _close(self, conn: Connection) -> None:
        if conn.closed:
            return
        conn.closed = True
        self._conns.pop(conn.key, None)
        if conn.events and self._sel is not None:
            with contextlib.suppress(KeyError, ValueError, OSError):
                self._sel.unregister(conn.sock)
        conn.events = 0
        with contextlib.suppress(OSError):
            conn.sock.close()

    def _close_with(self, conn: Connection, message: str) -> None:
        self.log.client_error(message)
        with contextlib.suppress(OSError):
            conn.sock.send(error_line(message))
        self._close(conn)

    # --- timers -----------------------------------------------------------------------------
    def _sweep(self, now: float) -> None:
        """Late replies, unfinished lines, idle clients, request budgets."""
        lim = self.limits
        assert self._sel is not None
        self.listener.resume_if_due(self._sel, now)
        for conn in list(self._conns.values()):
            if conn.in_flight and now > conn.reply_due:
                conn.in_flight = 0
                self._queue(conn, error_line("the loop has not answered in time (it is "
                                             "stalled; the command may still be applied "
                                             "later)"))
                self._advance(conn)
                if conn.closed:
                    continue
            if conn.partial_since is not None and now - conn.partial_since > \
                    lim.partial_line_seconds:
                self._close_with(conn, f"request line not finished within "
                                       f"{lim.partial_line_seconds:g} s: closed")
                continue
            if now - conn.last_active > lim.idle_seconds and not conn.in_flight:
                self._close_with(conn, f"idle for {lim.idle_seconds:g} s: closed")
                continue
            if conn.refill(now, lim.requests_per_second, float(lim.request_burst)):
                self._advance(conn)
