"""Soak: the daemon on the mock bus under hostile socket traffic, loads, recordings and bus faults.

`robotd mockbus` serves the config's servos on a pty with faults scheduled over the run (the bus
vanishing and coming back, a servo going silent, an overload shutdown, a trickle of corrupted
reply bytes); `robotd run` drives them with a copy of the config whose `control.files.*` point
at temporary directories and whose start ramp is quicker. Once it runs, the loop rate is
measured idle, then client threads send mixed hostile traffic through the Unix control socket
(never the network) until the time is up: short connections, pipelined requests, garbage bytes,
over-long lines, deep JSON, duplicate keys, hundreds of idle connections, slow partial lines,
targets (valid, far, NaN, 1e300), loads (valid, dense, invalid, FIFO, outside the directory,
through a symlink), recordings, pause/hold/resume, and `reboot`/`resume` after each fault.
Every client is bounded in count and rate. At the end: `shutdown`, and the checks:

- 0 crashes: the daemon is alive until `shutdown` and exits 0;
- every goal the mock bus received (Sync Write / Write values, decoded from its JSONL trace, and
  every goal register change) is inside its joint's configured range, and every goal in the
  status replies is finite and inside it;
- torque enable is 0 on every servo at the end (the config's `stop.torque: off`);
- the goal-write rate (Sync Writes per second in the trace) in steady states (running, paused,
  holding; the seconds around a scheduled fault left out) under traffic is within 2 % of the idle
  rate.

Prints ONE JSON line with the figures and `pass`. Usage:
    soak.py [--minutes 10] [--config configs/op3.yaml] [--seed N] [--idle-seconds 30]
            [--startup-seconds 60] [--idle-connections 200] [--exclude KIND,...] [--keep DIR]
`--minutes` is the measured time (idle + traffic) after the daemon first runs; the mock's faults
are scheduled on its own clock, so the traffic phase starts at `--startup-seconds` + idle.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import re
import shutil
import signal
import socket
import stat
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
STEADY = ("running", "paused", "holding")
KINDS = ("short", "pipeline", "garbage", "long_line", "deep_json", "duplicate_keys", "idle",
         "slow", "target", "load", "record", "pause_hold", "fault_recovery")
REPLY_TIMEOUT = 5.0  # s a client waits for one reply line


# --- the run's plan -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Fault:
    kind: str  # vanish | silent | overload
    start: float  # s on the mock's clock
    duration: float
    servo: int | None = None

    def flag(self) -> list[str]:
        if self.kind == "vanish":
            return ["--vanish", f"{self.start:.2f}:{self.duration:.2f}"]
        if self.kind == "silent":
            return ["--silent", f"{self.servo}:{self.start:.2f}:{self.duration:.2f}"]
        return ["--overload", f"{self.servo}:{self.start:.2f}"]


@dataclass(frozen=True)
class Plan:
    idle_start: float  # mock-clock s from which the idle measurement may run
    traffic_start: float
    traffic_end: float
    faults: tuple[Fault, ...]


def make_plan(minutes: float, idle: float, startup: float, ids: list[int],
              rng: random.Random) -> Plan:
    total = minutes * 60.0
    idle = min(idle, total / 4)
    traffic = total - idle
    t0 = startup + idle
    n = max(3, round(2 * minutes))
    kinds = ("vanish", "silent", "overload")
    free_ids = ids[:]
    rng.shuffle(free_ids)
    faults = []
    for i in range(n):
        start = t0 + traffic * (0.1 + 0.65 * i / max(1, n - 1))  # the last 25 %: no faults
        kind = kinds[i % 3]
        if kind == "overload" and not free_ids:
            kind = "silent"  # one overload per servo: the mock's flag holds one time per id
        if kind == "vanish":
            faults.append(Fault("vanish", start, rng.uniform(1.5, 3.0)))
        elif kind == "silent":
            faults.append(Fault("silent", start, rng.uniform(0.3, 1.0), rng.choice(ids)))
        else:
            faults.append(Fault("overload", start, 0.0, free_ids.pop()))
    return Plan(startup, t0, t0 + traffic, tuple(faults))


# --- bookkeeping shared by the client threads -----------------------------------------------------
@dataclass
class Tally:
    sent: Counter = field(default_factory=Counter)  # requests by kind
    ok: int = 0
    error: int = 0
    no_reply: int = 0  # closed, refused or timed out without a reply line
    refused: int = 0  # connection refused or reset at connect (connection limit)
    status_goals: int = 0
    status_goals_nonfinite: int = 0
    status_goals_out: int = 0
    faults_seen: list[str] = field(default_factory=list)
    resumes: int = 0
    reboots: int = 0
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def count(self, kind: str, reply: dict | None, n: int = 1) -> None:
        with self.lock:
            self.sent[kind] += n
            if reply is None:
                self.no_reply += 1
            elif reply.get("ok") is True:
                self.ok += 1
            else:
                self.error += 1


@dataclass
class Sample:
    t: float  # time.monotonic() (the same clock as the mock's trace)
    state: str
    reason: str
    rate_hz: float | None
    overruns: int | None


def connect(path: str, timeout: float = REPLY_TIMEOUT) -> socket.socket:
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.settimeout(timeout)
    try:
        s.connect(path)
    except OSError:
        s.close()
        raise
    return s


def read_lines(s: socket.socket, n: int, timeout: float = REPLY_TIMEOUT) -> list[bytes]:
    """Up to n reply lines (fewer when the server closes or goes quiet for `timeout`)."""
    buf = b""
    lines: list[bytes] = []
    s.settimeout(timeout)
    while len(lines) < n:
        try:
            chunk = s.recv(65536)
        except OSError:
            break
        if not chunk:
            break
        buf += chunk
        while b"\n" in buf and len(lines) < n:
            line, buf = buf.split(b"\n", 1)
            lines.append(line)
    return lines


def parse_reply(line: bytes | None) -> dict | None:
    if line is None:
        return None
    try:
        reply = json.loads(line)
    except ValueError:
        return {"ok": False, "error": "unparsable reply"}
    return reply if isinstance(reply, dict) else {"ok": False, "error": "reply not an object"}


def exchange(path: str, data: bytes, tally: Tally | None = None) -> dict | None:
    """Send raw bytes on a new connection, return the first reply (None: none came)."""
    try:
        s = connect(path)
    except OSError:
        if tally is not None:
            with tally.lock:
                tally.refused += 1
        return None
    try:
        s.sendall(data)
        lines = read_lines(s, 1)
    except OSError:
        lines = []
    finally:
        s.close()
    return parse_reply(lines[0] if lines else None)


def request(path: str, payload: dict, tally: Tally | None = None) -> dict | None:
    return exchange(path, json.dumps(payload).encode() + b"\n", tally)


# --- files for `load` -----------------------------------------------------------------------------
@dataclass(frozen=True)
class ChoreoFile:
    name: str  # path relative to the choreographies directory
    valid: bool
    tracks: dict[str, int]  # track → length of its target value (0: posture, not targeted)


VALUE_LEN = {"position": 3, "com": 3, "com_xy": 2, "orientation": 3, "pose": 6, "posture": 0}


def tracks_of(doc: dict) -> dict[str, int]:
    return {name: VALUE_LEN.get(t.get("kind", ""), 0) for name, t in
            (doc.get("tracks") or {}).items() if isinstance(t, dict)}


def densified(doc: dict, per_track: int) -> dict:
    """The same motion through many more keyframes (linear between the originals)."""
    out = json.loads(json.dumps(doc))
    for t in out["tracks"].values():
        kf = t["keyframes"]
        if len(kf) < 2 or not all(isinstance(v, list) for _, v in kf):
            continue
        dense = []
        steps = max(1, per_track // (len(kf) - 1))
        for (t0, v0), (t1, v1) in zip(kf, kf[1:], strict=False):
            for k in range(steps):
                a = k / steps
                dense.append([round(t0 + a * (t1 - t0), 6),
                              [round(x + a * (y - x), 6) for x, y in zip(v0, v1, strict=True)]])
        dense.append(kf[-1])
        t["keyframes"] = dense
    return out


def write_choreographies(folder: Path, stem: str, tmp: Path) -> list[ChoreoFile]:
    shipped = sorted((ROOT / "configs" / "choreography").glob(f"{stem}_*.yaml"))
    files = []
    for src in shipped:
        shutil.copy(src, folder / src.name)
        files.append(ChoreoFile(src.name, True, tracks_of(yaml.safe_load(src.read_text()))))
    if shipped:
        base = yaml.safe_load(shipped[0].read_text())
        dense = densified(base, 2000)
        (folder / "dense.yaml").write_text(yaml.safe_dump(dense, sort_keys=False))
        files.append(ChoreoFile("dense.yaml", True, tracks_of(dense)))
        late = json.loads(json.dumps(base))
        next(iter(late["tracks"].values()))["keyframes"][-1][0] = 1e9
        (folder / "huge_time.yaml").write_text(yaml.safe_dump(late, sort_keys=False))
        files.append(ChoreoFile("huge_time.yaml", False, {}))
    (folder / "garbage.yaml").write_text("tracks: {{{ [ :\n\t- ]\n")
    (folder / "empty.yaml").write_text("")
    (folder / "not_a_choreography.yaml").write_text("- 1\n- 2\n")
    # An alias bomb kept mild (9^6 ≈ 0.5 M nodes once expanded) so today's code cannot take the
    # shared machine's memory; it is still far beyond LIMITS.yaml_nodes.
    bomb = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    for i in range(1, 7):
        bomb.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]")
    (folder / "alias_bomb.yaml").write_text("\n".join(bomb) + "\ntracks: *a6\n")
    (folder / "big.yaml").write_text("# padding\n" * 500_000 + "name: big\n")  # 5 MB
    (folder / "deep.yaml").write_text("tracks: " + "[" * 5000 + "]" * 5000 + "\n")
    os.mkfifo(folder / "fifo.yaml")
    (folder / "escape.yaml").symlink_to("/etc/passwd")
    secret = tmp / "outside.yaml"
    shutil.copy(shipped[0] if shipped else ROOT / "configs" / "op3.yaml", secret)
    for name in ("garbage.yaml", "empty.yaml", "not_a_choreography.yaml", "alias_bomb.yaml",
                 "big.yaml", "deep.yaml", "fifo.yaml", "escape.yaml", "missing.yaml"):
        files.append(ChoreoFile(name, False, {}))
    for outside in ("/etc/shadow", "/etc/passwd", "../../../../etc/passwd", str(secret)):
        files.append(ChoreoFile(outside, False, {}))
    return files


def unblock_fifo(path: Path, after: float, stop: threading.Event) -> None:
    """A reader blocked on the FIFO gets EOF `after` seconds later (so a loader that opens it
    stalls for a bounded time, not for good)."""
    if stop.wait(after):
        return
    for _ in range(20):
        try:
            fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK)
        except OSError:  # ENXIO: nobody is reading it
            if stop.wait(0.1):
                return
            continue
        os.close(fd)
        return


def soak_config(text: str, choreographies: Path, recordings: Path) -> str:
    """The config with control.files.* in the temporary directories and a quicker start ramp
    (as the tests do). Edited as text: the config's own YAML rules (e.g. `off` is a string) are
    not PyYAML's."""
    text = re.sub(r"(ramp_velocity:\s*)[0-9.eE+-]+", r"\g<1>2.0", text)
    if re.search(r"^\s+files:", text, flags=re.M):
        raise RuntimeError("the config sets control.files already; give one without it")
    files = f"  files: {{choreographies: {choreographies}, recordings: {recordings}}}\n"
    if re.search(r"^control:[ \t]*$", text, flags=re.M):
        return re.sub(r"^control:[ \t]*\n", "control:\n" + files, text, count=1, flags=re.M)
    return text.rstrip("\n") + "\ncontrol:\n" + files


# --- the rig --------------------------------------------------------------------------------------
class Rig:
    def __init__(self, args: argparse.Namespace, tmp: Path):
        self.args = args
        self.tmp = tmp
        self.rng = random.Random(args.seed)
        self.config_src = Path(args.config).resolve()
        self.choreo_dir = tmp / "choreographies"
        self.record_dir = tmp / "recordings"
        self.choreo_dir.mkdir()
        self.record_dir.mkdir()
        self.config = tmp / self.config_src.name
        self.config.write_text(soak_config(self.config_src.read_text(), self.choreo_dir,
                                           self.record_dir))
        sys.path.insert(0, str(ROOT))
        from robotd.model import load_robot

        self.robot = load_robot(self.config)
        self.joints = {j.id: j for j in self.robot.joints if j.id is not None and j.servo}
        self.files = write_choreographies(self.choreo_dir, self.config_src.stem, tmp)
        first = next(f for f in self.files if f.valid)
        self.current = first
        self.plan = make_plan(args.minutes, args.idle_seconds, args.startup_seconds,
                              sorted(self.joints), self.rng)
        self.trace = tmp / "trace.jsonl"
        self.link = tmp / "ttyDXL"
        self.sock = str(tmp / "robotd.sock")
        self.log_path = tmp / "robotd.log"
        self.stop = threading.Event()
        self.tally = Tally()
        self.samples: list[Sample] = []
        self.crash: str | None = None
        fault_flags = [x for f in self.plan.faults for x in f.flag()]
        self.mock = subprocess.Popen(
            [sys.executable, "-m", "robotd", "mockbus", "--config", str(self.config), "--trace",
             str(self.trace), "--link", str(self.link), "--seed", str(args.seed),
             "--corrupt", str(args.corrupt), *fault_flags],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
        self.mock_t0 = time.monotonic()
        line = self.mock.stdout.readline().strip()
        if line != str(self.link):
            self.mock.kill()
            self.mock.wait(timeout=10)
            raise RuntimeError(f"mockbus did not start: {line}")
        self.log = open(self.log_path, "w")  # noqa: SIM115 - closed in close()
        self.cwd = tmp / "cwd"  # relative paths resolved against the daemon's cwd stay in tmp
        self.cwd.mkdir()
        self.first = first
        self.starts = 0
        self.daemon = self.start_daemon()

    def start_daemon(self) -> subprocess.Popen:
        self.starts += 1
        return subprocess.Popen(
            [sys.executable, "-m", "robotd", "run", "--config", str(self.config), "--port",
             str(self.link), "--socket", self.sock, "--choreography",
             str(self.choreo_dir / self.first.name)],
            stdout=self.log, stderr=subprocess.STDOUT, cwd=self.cwd)

    def mock_time(self) -> float:
        return time.monotonic() - self.mock_t0

    def status(self) -> dict | None:
        return request(self.sock, {"cmd": "status"})

    def alive(self) -> bool:
        if self.daemon.poll() is None:
            return True
        if self.crash is None:
            self.crash = f"daemon exited with {self.daemon.returncode} before shutdown"
            self.stop.set()
        return False

    def close(self) -> None:
        for p in (self.daemon, self.mock):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
                try:
                    p.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(timeout=10)
        self.log.close()


# --- the clients ----------------------------------------------------------------------------------
def every(rig: Rig, period: float) -> bool:
    """Wait one period; False once the run is over."""
    return not rig.stop.wait(period) and rig.alive()


def monitor(rig: Rig, period: float = 0.5) -> None:
    """Status twice a second: the state for the rate windows and the goals in the replies;
    after a fault, `reboot` a servo with a hardware error and `resume`."""
    last_fault = 0.0
    while every(rig, period):
        st = rig.status()
        now = time.monotonic()
        if st is None or not st.get("ok", True) or "state" not in st:
            continue
        rig.samples.append(Sample(now, st["state"], st.get("reason") or "",
                                  st.get("rate_hz"), st.get("overruns")))
        check_status_goals(rig, st)
        if st["state"] != "faulted":
            continue
        if not rig.tally.faults_seen or rig.tally.faults_seen[-1] != st.get("reason"):
            rig.tally.faults_seen.append(st.get("reason") or "")
        if "fault_recovery" in rig.args.exclude:
            continue
        if now - last_fault < 1.0:
            continue
        last_fault = now
        m = re.search(r"servo (\d+)\b.*hardware error", st.get("reason") or "", re.I)
        if m:
            rig.tally.count("fault_recovery", request(rig.sock, {"cmd": "reboot",
                                                                  "id": int(m.group(1))}))
            rig.tally.reboots += 1
        if "bus gone" not in (st.get("reason") or ""):  # the bus coming back resumes by itself
            rig.tally.count("fault_recovery", request(rig.sock, {"cmd": "resume"}))
            rig.tally.resumes += 1


def settle(rig: Rig, timeout: float = 30.0) -> float | None:
    """Before `shutdown`: wait (resuming) until the daemon is in a steady state again, so the
    stop ramps with the bus there. Seconds it took; None when it did not within `timeout`."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout and rig.daemon.poll() is None:
        st = rig.status()
        state = st.get("state") if st else None
        if state in STEADY:
            return round(time.monotonic() - t0, 1)
        if state == "faulted":
            m = re.search(r"servo (\d+)\b.*hardware error", st.get("reason") or "", re.I)
            if m:
                request(rig.sock, {"cmd": "reboot", "id": int(m.group(1))})
            if "bus gone" not in (st.get("reason") or ""):
                request(rig.sock, {"cmd": "resume"})
        time.sleep(1.0)
    return None


def check_status_goals(rig: Rig, st: dict) -> None:
    servos = st.get("servos") or []
    pairs = servos.items() if isinstance(servos, dict) else \
        [(s.get("id"), s) for s in servos if isinstance(s, dict)]  # a list of {"id": …}
    with rig.tally.lock:
        for key, s in pairs:
            goal = s.get("goal") if isinstance(s, dict) else None
            if goal is None:
                continue
            joint = rig.joints.get(int(key)) if str(key).isdigit() else None
            if joint is None:
                joint = next((j for j in rig.joints.values() if j.name == s.get("joint")), None)
            rig.tally.status_goals += 1
            if not isinstance(goal, (int, float)) or not math.isfinite(goal):
                rig.tally.status_goals_nonfinite += 1
            elif joint is not None and not joint.lower - 1e-4 <= goal <= joint.upper + 1e-4:
                rig.tally.status_goals_out += 1


def short_clients(rig: Rig) -> None:
    """Many short connections: status, garbage, over-long lines, deep JSON, duplicate keys."""
    rng = random.Random(rig.args.seed + 1)
    ex = rig.args.exclude
    junk = [
        ("garbage", lambda: bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
         .replace(b"\n", b" ") + b"\n"),
        ("garbage", lambda: b"\xff\xfe{\"cmd\": \"status\"}\n"),
        ("garbage", lambda: b'{"cmd": "status", "x": 1e99999}\n'),
        ("garbage", lambda: b'{"cmd": "reboot", "id": ' + b"9" * 5000 + b"}\n"),
        ("garbage", lambda: b'{"cmd": "fly"}\n'),
        ("long_line", lambda: b'{"cmd": "status", "pad": "' + b"x" * 70_000 + b'"}\n'),
        ("long_line", lambda: b"x" * 200_000),  # never terminated
        ("deep_json", lambda: b"[" * 100_000 + b"]" * 100_000 + b"\n"),
        ("deep_json", lambda: b'{"cmd": "status", "x": ' + b'{"a": ' * 5000 + b"1"
         + b"}" * 5000 + b"}\n"),
        # last-wins parsing would make this a shutdown
        ("duplicate_keys", lambda: b'{"cmd": "status", "cmd": "shutdown"}\n'),
        ("duplicate_keys", lambda: b'{"cmd": "target", "track": "a", "track": "b", '
         b'"value": [0, 0, 0]}\n'),
    ]
    junk = [j for j in junk if j[0] not in ex]
    while every(rig, 0.1):
        if junk and rng.random() < 0.4:
            kind, make = rng.choice(junk)
            rig.tally.count(kind, exchange(rig.sock, make(), rig.tally))
        elif "short" not in ex:
            rig.tally.count("short", exchange(rig.sock, b'{"cmd": "status"}\n', rig.tally))


def connect_counted(rig: Rig) -> socket.socket | None:
    """A connection to the daemon, or None (counted as refused)."""
    try:
        return connect(rig.sock)
    except OSError:
        with rig.tally.lock:
            rig.tally.refused += 1
        return None


def pipeline_client(rig: Rig) -> None:
    """One connection, 40 requests in one write (status and bad lines), all replies read."""
    lines = [b'{"cmd": "status"}\n'] * 30 + [b"nonsense\n"] * 5 + [b'{"cmd": "fly"}\n'] * 5
    data = b"".join(lines)
    while every(rig, 2.0):
        s = connect_counted(rig)
        if s is None:
            continue
        try:
            s.sendall(data)
            replies = read_lines(s, len(lines))
        except OSError:
            replies = []
        finally:
            s.close()
        for i in range(len(lines)):
            rig.tally.count("pipeline", parse_reply(replies[i]) if i < len(replies) else None)


def idle_flood(rig: Rig) -> None:
    """Hundreds of connections that send nothing, held 10 s, every 30 s."""
    while every(rig, 20.0):
        held = []
        for _ in range(rig.args.idle_connections):
            try:
                held.append(connect(rig.sock, timeout=1.0))
            except OSError:
                with rig.tally.lock:
                    rig.tally.refused += 1
        with rig.tally.lock:
            rig.tally.sent["idle"] += len(held)
        rig.stop.wait(10.0)
        for s in held:
            s.close()


def slow_client(rig: Rig) -> None:
    """A request a byte at a time (8 s for a status), and a partial line never finished."""
    rng = random.Random(rig.args.seed + 3 + threading.get_ident() % 1000)
    while every(rig, 3.0):
        s = connect_counted(rig)
        if s is None:
            continue
        try:
            if rng.random() < 0.5:
                for b in b'{"cmd": "status"}\n':
                    s.send(bytes([b]))
                    if rig.stop.wait(0.45):
                        break
                lines = read_lines(s, 1)
                rig.tally.count("slow", parse_reply(lines[0] if lines else None))
            else:
                s.send(b'{"cmd": "sta')
                rig.stop.wait(12.0)
                rig.tally.count("slow", parse_reply((read_lines(s, 1, 0.5) or [None])[0]))
        except OSError:
            rig.tally.count("slow", None)
        finally:
            s.close()


def control_client(rig: Rig) -> None:
    """Targets, loads, recordings, pause/hold/resume: one every ~0.7 s."""
    rng = random.Random(rig.args.seed + 2)
    ex = rig.args.exclude
    recording = False
    actions = [a for a in ("target", "load", "record", "pause_hold") if a not in ex]
    weights = {"target": 4, "load": 2, "record": 1, "pause_hold": 1}
    while actions and every(rig, 0.7):
        action = rng.choices(actions, [weights[a] for a in actions])[0]
        if action == "target":
            tracks = {k: n for k, n in rig.current.tracks.items() if n}
            track = rng.choice(sorted(tracks)) if tracks else "nope"
            n = tracks.get(track, 3)
            kind = rng.choice(["valid", "valid", "far", "nan", "huge", "inf", "bad_track"])
            value: list = {"valid": [rng.uniform(-0.01, 0.01) for _ in range(n)],
                           "far": [rng.choice([-0.3, 0.3]) for _ in range(n)],
                           "huge": [1e300] * n}.get(kind, [0.0] * n)
            if kind in ("nan", "inf"):
                text = "NaN" if kind == "nan" else "Infinity"
                body = (f'{{"cmd": "target", "track": "{track}", "value": [{text}'
                        + ", 0" * (n - 1) + '], "duration": 1.0}\n').encode()
                rig.tally.count("target", exchange(rig.sock, body, rig.tally))
                continue
            rig.tally.count("target", request(rig.sock, {
                "cmd": "target", "track": "nope" if kind == "bad_track" else track,
                "value": value, "duration": rng.choice([0.5, 1.0, 2.0])}, rig.tally))
        elif action == "load":
            f = rng.choice(rig.files)
            if f.name == "fifo.yaml":
                threading.Thread(target=unblock_fifo, args=(rig.choreo_dir / f.name, 3.0,
                                                             rig.stop), daemon=True).start()
            name = f.name if f.name.startswith(("/", "..")) or rng.random() < 0.5 \
                else str(rig.choreo_dir / f.name)
            reply = request(rig.sock, {"cmd": "load", "file": name}, rig.tally)
            rig.tally.count("load", reply)
            if reply and reply.get("ok") and f.valid:
                rig.current = f
        elif action == "record":
            if recording and rng.random() < 0.8:
                reply = request(rig.sock, {"cmd": "record", "action": "stop"}, rig.tally)
                recording = False
            else:
                target = rng.choice(["soak.npz", "soak", str(rig.record_dir / "abs.npz"),
                                     str(rig.tmp / "outside_recording"), "missing_dir/x.npz",
                                     "../outside.npz", "/proc/self/soak"])
                reply = request(rig.sock, {"cmd": "record", "action": "start",
                                           "file": target}, rig.tally)
                recording = recording or bool(reply and reply.get("ok"))
            rig.tally.count("record", reply)
        else:
            cmd = rng.choice(["pause", "hold"])
            rig.tally.count("pause_hold", request(rig.sock, {"cmd": cmd}, rig.tally))
            rig.stop.wait(rng.uniform(0.5, 2.0))
            rig.tally.count("pause_hold", request(rig.sock, {"cmd": "resume"}, rig.tally))


# --- after the run: the trace ---------------------------------------------------------------------
@dataclass
class TraceCheck:
    goals_checked: int = 0  # goals in Sync Write / Write instructions
    goal_registers_checked: int = 0  # goal register changes applied by the servos
    out_of_range: int = 0
    non_finite: int = 0
    examples: list[str] = field(default_factory=list)
    torque_last: dict[int, int] = field(default_factory=dict)
    sync_write_times: list[float] = field(default_factory=list)


def check_trace(rig: Rig) -> TraceCheck:
    out = TraceCheck()
    goal_item = {i: j.servo.item("goal_position") for i, j in rig.joints.items()}

    def check(dxl_id: int, ticks: object) -> None:
        joint = rig.joints.get(dxl_id)
        if joint is None:
            return
        if not isinstance(ticks, int):
            out.non_finite += 1
            return
        m = joint.servo
        size = goal_item[dxl_id].size
        if ticks >= 1 << (8 * size - 1):
            ticks -= 1 << (8 * size)  # goal_position is signed
        angle = m.ticks_to_rad(ticks, joint.direction, joint.offset)
        half_tick = 0.5 / m.ticks_per_rad + 1e-9
        if not joint.lower - half_tick <= angle <= joint.upper + half_tick:
            out.out_of_range += 1
            if len(out.examples) < 5:
                out.examples.append(f"servo {dxl_id} ({joint.name}): {ticks} ticks = "
                                    f"{angle:.4f} rad outside [{joint.lower}, {joint.upper}]")

    def field_of(dxl_id: int, addr: int, length: int, value: int, item) -> int | None:
        if not addr <= item.address < addr + length:
            return None
        return (value >> (8 * (item.address - addr))) & ((1 << (8 * item.size)) - 1)

    with open(rig.trace) as fh:
        for line in fh:
            if '"inst"' not in line and '"event": "reg"' not in line:
                continue
            try:
                e = json.loads(line)
            except ValueError:
                continue
            inst = e.get("inst")
            if e.get("event") == "reg":
                if e.get("item") == "goal_position":
                    out.goal_registers_checked += 1
                    check(e["id"], e["value"])
                elif e.get("item") == "torque_enable":
                    out.torque_last[e["id"]] = e["value"]
            elif inst == "sync_write" and "values" in e:
                out.sync_write_times.append(e["t"])
                for sid, value in e["values"].items():
                    sid = int(sid)
                    if sid in goal_item:
                        goal = field_of(sid, e["addr"], e["len"], value, goal_item[sid])
                        if goal is not None:
                            out.goals_checked += 1
                            check(sid, goal)
            elif inst == "write" and "value" in e and e.get("id") in goal_item:
                goal = field_of(e["id"], e["addr"], e["len"], e["value"], goal_item[e["id"]])
                if goal is not None:
                    out.goals_checked += 1
                    check(e["id"], goal)
            elif inst in ("sync_write", "write") and "params" in e:  # Protocol 1.0
                p = e["params"]
                if inst == "write" and len(p) >= 2 and e.get("id") in goal_item:
                    v = int.from_bytes(bytes(p[1:]), "little")
                    goal = field_of(e["id"], p[0], len(p) - 1, v, goal_item[e["id"]])
                    if goal is not None:
                        out.goals_checked += 1
                        check(e["id"], goal)
                elif inst == "sync_write" and len(p) >= 2:
                    out.sync_write_times.append(e["t"])
                    addr, length = p[0], p[1]
                    for i in range(2, len(p) - length, length + 1):
                        sid = p[i]
                        if sid in goal_item:
                            v = int.from_bytes(bytes(p[i + 1: i + 1 + length]), "little")
                            goal = field_of(sid, addr, length, v, goal_item[sid])
                            if goal is not None:
                                out.goals_checked += 1
                                check(sid, goal)
    return out


def rate_in(rig: Rig, times: list[float], start: float, end: float,
            exclude: list[tuple[float, float]]) -> tuple[float | None, float]:
    """Sync Writes per second over the 1-s bins of [start, end) (monotonic time) whose
    surrounding status samples are all in a steady state and that touch no excluded window."""
    import bisect

    samples = rig.samples
    st_t = [s.t for s in samples]
    n_ticks, seconds = 0, 0.0
    t = start
    while t + 1.0 <= end:
        lo, hi = t, t + 1.0
        t = hi
        if any(a < hi and lo < b for a, b in exclude):
            continue
        i = bisect.bisect_left(st_t, lo - 1.0)
        j = bisect.bisect_right(st_t, hi + 1.0)
        around = samples[i:j]
        if not around or any(s.state not in STEADY for s in around) or \
                around[0].t > lo or around[-1].t < hi:
            continue
        n_ticks += bisect.bisect_left(times, hi) - bisect.bisect_left(times, lo)
        seconds += 1.0
    return (n_ticks / seconds if seconds else None), seconds


def overruns_per_minute(rig: Rig, start: float, end: float) -> float | None:
    inside = [s for s in rig.samples if start <= s.t <= end and s.overruns is not None]
    if len(inside) < 2 or inside[-1].t - inside[0].t < 1:
        return None
    return round((inside[-1].overruns - inside[0].overruns) * 60
                 / (inside[-1].t - inside[0].t), 1)


# --- main -----------------------------------------------------------------------------------------
def soak(args: argparse.Namespace, tmp: Path) -> dict:
    rig = Rig(args, tmp)
    threads: list[threading.Thread] = []
    result: dict = {"minutes": args.minutes, "config": str(args.config), "seed": args.seed}
    try:
        deadline = time.monotonic() + args.startup_seconds
        running_at = None
        while time.monotonic() < deadline:
            if rig.daemon.poll() is not None and rig.starts < 3:
                # A start-up that fails (exit 2: e.g. a reply lost while the servos are set up
                # on a busy machine) is the start-up's business, not the soak's: start again.
                rig.daemon = rig.start_daemon()
            if rig.daemon.poll() is not None:
                break
            st = rig.status()
            if st and st.get("state") == "running":
                running_at = time.monotonic()
                break
            time.sleep(0.2)
        if running_at is None:
            rig.alive()
        if running_at is None:
            raise RuntimeError(rig.crash or f"not running within {args.startup_seconds} s")
        result["startup_s"] = round(running_at - rig.mock_t0, 1)
        result["daemon_starts"] = rig.starts
        mon = threading.Thread(target=monitor, args=(rig,), daemon=True)
        mon.start()
        idle_from = running_at + 2.0
        traffic_from = rig.mock_t0 + rig.plan.traffic_start
        traffic_to = rig.mock_t0 + rig.plan.traffic_end
        rig.stop.wait(max(0.0, traffic_from - time.monotonic()))
        clients = [short_clients, pipeline_client, control_client, slow_client, slow_client]
        if "idle" not in args.exclude:
            clients.append(idle_flood)
        if "pipeline" in args.exclude:
            clients.remove(pipeline_client)
        if "slow" in args.exclude:
            clients = [c for c in clients if c is not slow_client]
        for c in clients:
            threads.append(threading.Thread(target=c, args=(rig,), daemon=True))
            threads[-1].start()
        while time.monotonic() < traffic_to and rig.alive():
            rig.stop.wait(0.5)
        alive_at_end = rig.alive()
        rig.stop.set()
        for th in threads:
            th.join(timeout=20)
        mon.join(timeout=10)
        exit_status = None
        result["settle_s"] = settle(rig) if alive_at_end else None
        if alive_at_end:
            reply = request(rig.sock, {"cmd": "shutdown"})
            if not (reply and reply.get("ok")):
                rig.daemon.send_signal(signal.SIGTERM)  # the socket is gone: stop as systemd
            try:
                exit_status = rig.daemon.wait(timeout=60)
            except subprocess.TimeoutExpired:
                rig.crash = "no exit within 60 s of shutdown"
                rig.daemon.kill()
        else:
            exit_status = rig.daemon.returncode
    finally:
        rig.stop.set()
        rig.close()
    trace = check_trace(rig)
    margin = 3.0
    exclude = []
    for f in rig.plan.faults:
        a = rig.mock_t0 + f.start
        hit = next((s.t for s in rig.samples if a <= s.t <= a + f.duration + 10.0
                    and s.state not in STEADY), a + f.duration)
        back = next((s.t for s in rig.samples if s.t > max(hit, a + f.duration)
                     and s.state in STEADY), a + f.duration)
        exclude.append((a - margin, back + margin))
    idle_rate, idle_s = rate_in(rig, trace.sync_write_times, idle_from, traffic_from, [])
    loaded_rate, loaded_s = rate_in(rig, trace.sync_write_times, traffic_from, traffic_to,
                                    exclude)
    ratio = loaded_rate / idle_rate if idle_rate and loaded_rate else None
    torque_off = bool(trace.torque_last) and set(trace.torque_last) == set(rig.joints) and \
        not any(trace.torque_last.values())
    t = rig.tally
    result.update({
        "requests_sent": dict(sorted(t.sent.items())), "requests_total": sum(t.sent.values()),
        "replies_ok": t.ok, "replies_error": t.error, "no_reply": t.no_reply,
        "connections_refused": t.refused,
        "faults_injected": [asdict(f) for f in rig.plan.faults],
        "corrupt_fraction": args.corrupt, "faults_seen": t.faults_seen[:12],
        "faults_seen_count": len(t.faults_seen), "reboots": t.reboots,
        "resumes": t.resumes,
        "goals_checked": trace.goals_checked,
        "goal_registers_checked": trace.goal_registers_checked,
        "status_goals_checked": t.status_goals,
        "goals_out_of_range": trace.out_of_range + t.status_goals_out,
        "non_finite": trace.non_finite + t.status_goals_nonfinite,
        "out_of_range_examples": trace.examples,
        "torque_off_at_end": torque_off,
        "torque_on_at_end": sorted(i for i, v in trace.torque_last.items() if v),
        "idle_rate_hz": round(idle_rate, 2) if idle_rate else None, "idle_seconds": idle_s,
        "loaded_rate_hz": round(loaded_rate, 2) if loaded_rate else None,
        "loaded_seconds": loaded_s, "rate_ratio": round(ratio, 4) if ratio else None,
        "overruns_per_min_idle": overruns_per_minute(rig, idle_from, traffic_from),
        "overruns_per_min_loaded": overruns_per_minute(rig, traffic_from, traffic_to),
        "crashes": 0 if rig.crash is None else 1, "crash": rig.crash,
        "exit_status": exit_status,
    })
    result["pass"] = (rig.crash is None and exit_status == 0 and
                      result["goals_out_of_range"] == 0 and result["non_finite"] == 0 and
                      trace.goals_checked > 0 and torque_off and ratio is not None and
                      abs(ratio - 1.0) <= 0.02)
    if rig.crash is not None or exit_status != 0:
        tail = rig.log_path.read_text(errors="replace").splitlines()[-5:]
        result["daemon_log_tail"] = tail
    return result


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--minutes", type=float, default=10.0, help="idle + traffic time")
    p.add_argument("--config", default=str(ROOT / "configs" / "op3.yaml"))
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--idle-seconds", type=float, default=30.0,
                   help="idle measurement (at most a quarter of the run)")
    p.add_argument("--startup-seconds", type=float, default=60.0,
                   help="longest start-up; the traffic and faults start after it + idle")
    p.add_argument("--idle-connections", type=int, default=200)
    p.add_argument("--corrupt", type=float, default=1e-5, help="fraction of reply bytes flipped")
    p.add_argument("--exclude", default="", help=f"traffic kinds left out: {','.join(KINDS)}")
    p.add_argument("--keep", help="keep the trace, log and files in this directory")
    args = p.parse_args(argv)
    args.exclude = {k for k in args.exclude.split(",") if k}
    unknown = args.exclude - set(KINDS)
    if unknown:
        p.error(f"--exclude: unknown kind(s) {', '.join(sorted(unknown))}")
    if args.minutes <= 0:
        p.error("--minutes: must be > 0")
    tmp = Path(tempfile.mkdtemp(prefix="robotd-soak-"))
    try:
        result = soak(args, tmp)
    except RuntimeError as exc:
        result = {"minutes": args.minutes, "pass": False, "error": str(exc),
                  "daemon_log_tail": (tmp / "robotd.log").read_text(errors="replace")
                  .splitlines()[-5:] if (tmp / "robotd.log").exists() else []}
    finally:
        if args.keep:
            shutil.copytree(tmp, args.keep, dirs_exist_ok=True, symlinks=True,
                            ignore=lambda d, names: [n for n in names if stat.S_ISFIFO(
                                os.lstat(os.path.join(d, n)).st_mode)])
        shutil.rmtree(tmp, ignore_errors=True)
    print(json.dumps(result))
    return 0 if result.get("pass") else 1


if __name__ == "__main__":
    sys.exit(main())
