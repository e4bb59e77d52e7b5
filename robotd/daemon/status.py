"""The status object: a pure function of the loop's last snapshot (published every 50 ms) and the
joints, formatted outside the loop thread. The socket server formats each snapshot at most once
and answers every status request until the next one from the same encoded bytes; only the
snapshot's age is added per request, so a loop that stopped publishing (stuck in a tick) shows as
`"stalled": true`, never as a "running" frozen in time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import NamedTuple

from robotd.limits import LIMITS


class Age(NamedTuple):
    ms: float | None  # the snapshot's age (None: the loop has not published one yet)
    stalled: bool  # older than LIMITS.status_stale_seconds while the daemon is not stopped


def _round(x: object, digits: int) -> float | None:
    """A float rounded, or None when it is missing or not finite (JSON has no NaN)."""
    if x is None:
        return None
    x = float(x)
    return round(x, digits) if math.isfinite(x) else None


# Snapshot keys formatted explicitly; any other key holding a plain JSON scalar (the loop's own
# additions, e.g. what is loading) is shown as it is.
_FORMATTED = {"state", "reason", "now", "stats", "solution", "present", "goals", "torques",
              "planned", "last_seen", "t", "corrected", "invalid", "torque", "recording",
              "choreography"}


def format_body(snapshot: dict, joints: Sequence) -> dict:
    """Everything of the status object but the age: state, loop and solver figures, ZMP, tracks,
    servos (one per joint with a servo, in `joints` order)."""
    if "stats" not in snapshot:  # nothing published yet (before the first tick)
        return {"state": snapshot.get("state", "starting"), "reason": snapshot.get("reason", "")}
    sol, present, now = snapshot["solution"], snapshot["present"], snapshot["now"]
    servos = []
    for k, j in enumerate(joints):
        st = present.servos.get(j.id) if present else None
        seen = snapshot["last_seen"].get(j.id)
        servos.append({
            "id": j.id, "joint": j.name,
            "present": None if st is None or st.position is None else _round(st.position, 5),
            "goal": _round(snapshot["goals"][k], 5),
            "planned": _round(snapshot["planned"][k], 5),
            "planned_torque": _round(snapshot["torques"][k], 4),
            "temperature": None if st is None else st.temperature,
            "error": 0 if st is None else st.error,
            "missing_ms": _round(1e3 * (now - seen), 1) if seen else None})
    summary = {k: (_round(v, 6) if isinstance(v, float) else v)
               for k, v in snapshot["stats"].summary().items()}
    extra = {k: v for k, v in snapshot.items() if k not in _FORMATTED and
             (v is None or isinstance(v, bool | int | str) or
              (isinstance(v, float) and math.isfinite(v)))}
    return {"state": snapshot["state"], "reason": snapshot["reason"], **summary,
            "choreography": snapshot["choreography"],
            "t": _round(snapshot["t"], 4),
            "zmp": None if sol is None else [_round(x, 5) for x in sol.zmp],
            "zmp_margin": None if sol is None else _round(sol.zmp_margin, 5),
            "valid": None if sol is None else bool(sol.valid),
            "corrected_ticks": snapshot["corrected"], "invalid_ticks": snapshot["invalid"],
            "tracks": None if sol is None else {k: _round(v, 6) for k, v in
                                                sol.track_errors.items()},
            # tracks that gave way this tick to keep the motion physically valid (an
            # unreachable target, or a throw the feet cannot carry), and the share they kept
            "gave_way": None if sol is None else list(getattr(sol, "gave_way", ())),
            "track_scale": None if sol is None else _round(getattr(sol, "track_scale", 1.0), 3),
            "torque": snapshot["torque"], "recording": snapshot["recording"],
            "read": None if present is None else present.method, **extra, "servos": servos}


def snapshot_age(snapshot: dict, now: float) -> Age:
    """How old the snapshot is at `now` (the loop's clock), and whether that means the loop is
    stuck."""
    published = snapshot.get("now")
    if published is None:
        return Age(None, False)
    age = max(0.0, now - published)
    stalled = age > LIMITS.status_stale_seconds and snapshot.get("state") != "stopped"
    return Age(round(1e3 * age, 1), stalled)


def format_status(snapshot: dict, joints: Sequence, now: float | None = None) -> dict:
    """The status object at `now` (the loop's clock; default the monotonic clock): the body, then
    `age_ms` and `stalled`."""
    age = snapshot_age(snapshot, time.monotonic() if now is None else now)
    return {**format_body(snapshot, joints), "age_ms": age.ms, "stalled": age.stalled}
