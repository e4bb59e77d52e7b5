"""`robotctl`: talk to a running robotd over its control socket."""

from __future__ import annotations

import argparse
import json
import socket
import sys

DEFAULT_SOCKET = "/run/robotd/robotd.sock"


def request(path: str, payload: dict, timeout: float = 10.0) -> dict:
    """Send one request object, return the reply object."""
    return request_raw(path, json.dumps(payload).encode() + b"\n", timeout)


def request_raw(path: str, line: bytes, timeout: float = 10.0) -> dict:
    """Send raw bytes (one line), return the reply object."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.settimeout(timeout)
        s.connect(path)
        s.sendall(line)
        buf = b""
        while not buf.endswith(b"\n"):
            chunk = s.recv(65536)
            if not chunk:
                break
            buf += chunk
    return json.loads(buf)


def _human_status(st: dict) -> str:
    lines = [f"state      {st['state']}" + (f"  ({st['reason']})" if st.get("reason") else ""),
             f"loop       {st.get('rate_hz')} Hz of {st.get('target_rate_hz')}  jitter p50 "
             f"{st.get('jitter_p50_ms')} ms p99 {st.get('jitter_p99_ms')} ms  overruns "
             f"{st.get('overruns')}",
             f"solver     p50 {st.get('solver_p50_ms')} ms  p99 {st.get('solver_p99_ms')} ms  "
             f"corrected {st.get('corrected_ticks')}  invalid {st.get('invalid_ticks')}",
             f"motion     {st.get('choreography')}  t {st.get('t')} s  ZMP {st.get('zmp')} "
             f"(margin {st.get('zmp_margin')} m, valid {st.get('valid')})"]
    if st.get("tracks"):
        lines.append("tracks     " + "  ".join(f"{k} {1e3 * v:.1f}" for k, v in
                                               st["tracks"].items()) + "  (mm / mrad)")
    lines.append("  id  joint              present  planned     goal  torque   temp  err")
    for s in st.get("servos", []):
        pres = "   -   " if s["present"] is None else f"{s['present']:+.4f}"
        plan = "   -   " if s.get("planned") is None else f"{s['planned']:+.4f}"
        tau = s.get("planned_torque")
        tau = "   -  " if tau is None else f"{tau:+.3f}"
        lines.append(f"  {s['id']:>2}  {s['joint']:<16} {pres:>8} {plan:>8} {s['goal']:+.4f} "
                     f"{tau:>7} "
                     f"{s['temperature'] if s['temperature'] is not None else '-':>5}  "
                     f"{s['error']}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="robotctl", description=__doc__)
    p.add_argument("--socket", default=DEFAULT_SOCKET, help=f"default {DEFAULT_SOCKET}")
    p.add_argument("--json", action="store_true", help="print the JSON reply")
    sub = p.add_subparsers(dest="cmd", required=True)
    sub.add_parser("status")
    t = sub.add_parser("target", help="move a track's target live")
    t.add_argument("track")
    t.add_argument("values", nargs="+", type=float)
    t.add_argument("--duration", type=float, default=1.0, help="s to get there (default 1)")
    ld = sub.add_parser("load")
    ld.add_argument("file")
    for name in ("pause", "hold", "resume", "shutdown"):
        sub.add_parser(name)
    rb = sub.add_parser("reboot")
    rb.add_argument("id", type=int)
    tq = sub.add_parser("torque")
    tq.add_argument("onoff", choices=["off"])
    rc = sub.add_parser("record")
    rc.add_argument("action", choices=["start", "stop"])
    rc.add_argument("file", nargs="?")
    args = p.parse_args(argv)
    payload: dict = {"cmd": args.cmd}
    if args.cmd == "target":
        payload.update(track=args.track, value=args.values, duration=args.duration)
    elif args.cmd == "load":
        import os

        payload["file"] = os.path.abspath(args.file)
    elif args.cmd == "reboot":
        payload["id"] = args.id
    elif args.cmd == "torque":
        payload["on"] = False
    elif args.cmd == "record":
        if args.action == "start" and not args.file:
            print("robotctl: record start needs a FILE", file=sys.stderr)
            return 2
        payload["action"] = args.action
        if args.file:
            import os

            payload["file"] = os.path.abspath(args.file)
    try:
        reply = request(args.socket, payload)
    except FileNotFoundError:
        print(f"robotctl: {args.socket}: no such socket (is robotd running?)", file=sys.stderr)
        return 2
    except ConnectionRefusedError:
        print(f"robotctl: {args.socket}: nobody listening (robotd stopped?)", file=sys.stderr)
        return 2
    except PermissionError:
        print(f"robotctl: {args.socket}: permission denied (join the robotd group)",
              file=sys.stderr)
        return 2
    except (OSError, ValueError) as exc:
        print(f"robotctl: {args.socket}: {exc}", file=sys.stderr)
        return 2
    if args.json:
        try:
            print(json.dumps(reply))
        except BrokenPipeError:
            return 0
    elif not reply.get("ok"):
        print(f"robotctl: {reply.get('error')}", file=sys.stderr)
    elif args.cmd == "status":
        print(_human_status(reply))
    else:
        print(" ".join(f"{k}={v}" for k, v in reply.items() if k != "ok") or "ok")
    return 0 if reply.get("ok") else 1


if __name__ == "__main__":
    raise SystemExit(main())
