"""Time to load, validate and build each shipped robot (`robotd check` start-up cost).

Prints one JSON line: {"op3": {"p50_ms", "p99_ms", "runs"}, "human34": {...}}.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from robotd.model import load_robot

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def measure(path: Path, runs: int = 100) -> dict:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        load_robot(path)
        times.append(time.perf_counter() - t0)
    ms = np.array(times) * 1e3
    return {"p50_ms": round(float(np.median(ms)), 3),
            "p99_ms": round(float(np.percentile(ms, 99)), 3), "runs": runs}


if __name__ == "__main__":
    print(json.dumps({name: measure(CONFIGS / f"{name}.yaml") for name in ("op3", "human34")}))
