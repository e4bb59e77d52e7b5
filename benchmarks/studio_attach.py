"""The daemon's loop with a studio attached vs without: overruns per tick over the same stretch.

Runs `robotd mockbus` + `robotd run` (OP3, its reach) twice for SECONDS each: once alone, once
with `robotd studio --attach` subscribed to the state stream (the studio's page served, drawing
the stream). Prints one JSON line: ticks and overruns of each run and their overrun shares.

    .venv/bin/python benchmarks/studio_attach.py [SECONDS]
"""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robotd.robotctl import request  # noqa: E402


def _wait_running(sock: Path, daemon: subprocess.Popen, timeout: float = 120.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if daemon.poll() is not None:
            raise SystemExit(f"robotd exited with {daemon.returncode}")
        try:
            if request(str(sock), {"cmd": "status"}).get("state") == "running":
                return
        except (FileNotFoundError, ConnectionRefusedError):
            pass
        time.sleep(0.1)
    raise SystemExit("robotd did not start")


def run(seconds: float, attach: bool) -> dict:
    py = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        link, sock = t / "tty", t / "robotd.sock"
        config = ROOT / "configs" / "op3.yaml"
        mock = subprocess.Popen([py, "-m", "robotd", "mockbus", "--config", str(config),
                                 "--link", str(link)], stdout=subprocess.PIPE, text=True)
        mock.stdout.readline()
        daemon = subprocess.Popen([py, "-m", "robotd", "run", "--config", str(config), "--port",
                                   str(link), "--socket", str(sock), "--choreography",
                                   str(ROOT / "configs" / "choreography" / "op3_sway.yaml"),
                                   "--recording-dir", tmp],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        studio = None
        try:
            _wait_running(sock, daemon)
            if attach:
                with socket.socket() as s:
                    s.bind(("127.0.0.1", 0))
                    port = s.getsockname()[1]
                studio = subprocess.Popen([py, "-m", "robotd", "studio", "--attach", str(sock),
                                           "--port", str(port)], stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL)
                time.sleep(3.0)  # subscribed and drawing
                if studio.poll() is not None:
                    raise SystemExit(f"robotd studio --attach exited with {studio.returncode}")
            a = request(str(sock), {"cmd": "status"})
            time.sleep(seconds)
            b = request(str(sock), {"cmd": "status"})
        finally:
            if studio is not None:
                studio.send_signal(signal.SIGINT)
                try:
                    studio.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    studio.kill()
            daemon.send_signal(signal.SIGTERM)
            try:
                daemon.wait(timeout=60)
            except subprocess.TimeoutExpired:
                daemon.kill()
            mock.terminate()
            mock.wait(timeout=30)
    ticks = (b.get("ticks") or 0) - (a.get("ticks") or 0)
    over = (b.get("overruns") or 0) - (a.get("overruns") or 0)
    return {"ticks": ticks, "overruns": over,
            "overrun_share": round(over / ticks, 5) if ticks else None,
            "rate_hz": b.get("rate_hz")}


def main() -> None:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 20.0
    without = run(seconds, attach=False)
    with_studio = run(seconds, attach=True)
    print(json.dumps({"seconds": seconds, "without": without, "with_studio": with_studio}))


if __name__ == "__main__":
    main()
