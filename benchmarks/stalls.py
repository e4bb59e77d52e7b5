"""How long this machine takes the CPU away from a process that never sleeps: one busy loop
reading the monotonic clock for SECONDS (default 60), counting the gaps between consecutive
readings above 0.3, 1, 2 and 5 ms. No code of robotd runs; this is the floor under every loop
figure of `loop.py`: a gap longer than the tick period is an overrun for any loop on this
machine, however little work it does per tick.

Prints one JSON line: {"seconds", "readings", "gaps_over_0.3ms", "gaps_over_1ms",
"gaps_over_2ms", "gaps_over_5ms", "per_minute_over_2ms", "max_ms", "longest_ms": [...]}.
Usage: stalls.py [SECONDS]
"""

from __future__ import annotations

import json
import sys
import time


def measure(seconds: float) -> dict:
    clock = time.perf_counter
    gaps: list[float] = []
    readings = 0
    last = start = clock()
    end = start + seconds
    while last < end:
        now = clock()
        readings += 1
        if now - last > 3e-4:
            gaps.append(now - last)
        last = now
    gaps.sort()
    over = {ms: sum(g > ms * 1e-3 for g in gaps) for ms in (0.3, 1, 2, 5)}
    return {"seconds": seconds, "readings": readings,
            **{f"gaps_over_{ms}ms": n for ms, n in over.items()},
            "per_minute_over_2ms": round(over[2] * 60.0 / seconds, 1),
            "max_ms": round(gaps[-1] * 1e3, 3) if gaps else 0.0,
            "longest_ms": [round(g * 1e3, 2) for g in gaps[-5:]]}


if __name__ == "__main__":
    print(json.dumps(measure(float(sys.argv[1]) if len(sys.argv) > 1 else 60.0)))
