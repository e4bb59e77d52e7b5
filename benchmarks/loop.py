"""The daemon's loop on OP3 against the pty mock (mock in another process), at 200 Hz and
500 Hz reading present positions every tick, at 500 Hz reading them every second tick
(`control.read_every: 2`), and at 500 Hz reading every tick on a 4 Mbit/s bus (the robot file
with `bus.baudrate: 4000000`; the XM430 goes up to 4.5), 60 s each by default: achieved rate,
tick jitter p50/p99/max, overruns, solver time, the bus's share, CPU % of the daemon. Target:
500 Hz with p99 jitter ≤ 0.3 ms and no overruns on the 2-core machine.

Prints one JSON line: {"200": {...}, "500": {...}, "500_read_every_2": {...},
"500_4mbit": {...}}.
Usage: loop.py [SECONDS]
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from robotd.robotctl import request

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "op3.yaml"
CHOREO = ROOT / "configs" / "choreography" / "op3_sway.yaml"


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run(rate: float, seconds: float, read_every: int = 1, baudrate: int | None = None) -> dict:
    tmp = Path(tempfile.mkdtemp())
    sock = tmp / "robotd.sock"
    config = CONFIG
    if read_every != 1 or baudrate:  # the same (self-contained) robot file, changed
        text = CONFIG.read_text().replace(
            "\ncontrol:\n", f"\ncontrol:\n  read_every: {read_every}\n", 1)
        if baudrate:
            text, n = re.subn(r"(?m)^  baudrate: \d+$", f"  baudrate: {baudrate}", text)
            assert n == 1, "op3.yaml: bus.baudrate not found"
        config = tmp / "op3.yaml"
        config.write_text(text)
    mock = subprocess.Popen([sys.executable, "-m", "robotd", "mockbus", "--config", str(config)],
                            stdout=subprocess.PIPE, text=True)
    pty = mock.stdout.readline().strip()
    daemon = subprocess.Popen([sys.executable, "-m", "robotd", "run", "--config", str(config),
                               "--port", pty, "--socket", str(sock), "--choreography",
                               str(CHOREO), "--rate", str(rate)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        while True:
            try:
                if request(str(sock), {"cmd": "status"})["state"] == "running":
                    break
            except (FileNotFoundError, ConnectionRefusedError):
                pass
            if daemon.poll() is not None:
                raise RuntimeError("robotd exited during start-up")
            time.sleep(0.1)
        before = request(str(sock), {"cmd": "status"})
        cpu0, t0 = cpu_seconds(daemon.pid), time.monotonic()
        time.sleep(seconds)
        after = request(str(sock), {"cmd": "status"})
        cpu = (cpu_seconds(daemon.pid) - cpu0) / (time.monotonic() - t0)
    finally:
        daemon.send_signal(signal.SIGTERM)
        daemon.wait(timeout=60)
        mock.terminate()
        mock.wait(timeout=10)
    ticks = after["ticks"] - before["ticks"]
    return {"achieved_hz": round(ticks / seconds, 2), "status_rate_hz": after["rate_hz"],
            "jitter_p50_ms": after["jitter_p50_ms"], "jitter_p99_ms": after["jitter_p99_ms"],
            "jitter_max_ms": after["jitter_max_ms"],
            "overruns": after["overruns"] - before["overruns"],
            "solver_p50_ms": after["solver_p50_ms"], "solver_p99_ms": after["solver_p99_ms"],
            "tick_work_p99_ms": after["tick_work_p99_ms"],
            **{k: after[k] for k in ("write_p50_ms", "write_p99_ms", "collect_p50_ms",
                                     "collect_p99_ms", "request_p50_ms", "request_p99_ms")},
            "cpu_percent": round(100 * cpu, 1),
            "read_every": read_every,
            "baudrate": int(re.search(r"(?m)^  baudrate: (\d+)$", config.read_text())[1]),
            "seconds": seconds}


if __name__ == "__main__":
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 60.0
    print(json.dumps({"200": run(200.0, seconds), "500": run(500.0, seconds),
                      "500_read_every_2": run(500.0, seconds, read_every=2),
                      "500_4mbit": run(500.0, seconds, baudrate=4_000_000)}))
