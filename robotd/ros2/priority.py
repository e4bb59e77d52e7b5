"""The bridge's scheduling priority: below the daemon's loop.

The bridge shares the robot's computer with the daemon. Whatever ROS 2 traffic reaches it
(a node flooding targets at 10 kHz, a recorder subscribing to everything) is received by the
middleware's own threads in the bridge's process, and on a small board that CPU time comes out of
the loop's. The bridge therefore runs at a niceness above the daemon's (systemd/robotd.service:
Nice=-10; the bridge's default 10), so the kernel gives the loop the CPU first and the bridge what
is left.

Linux's niceness belongs to each thread and a new thread inherits its creator's, so `lower` sets
every thread there is and must run before rclpy starts the middleware's threads.
"""

from __future__ import annotations

import os
from pathlib import Path

DEFAULT_NICE = 10
TASKS = Path("/proc/self/task")


def threads() -> list[int]:
    """This process's thread ids (the calling thread's alone where /proc is not there)."""
    try:
        return sorted(int(t.name) for t in TASKS.iterdir())
    except OSError:
        return [0]


def lower(nice: int) -> int:
    """Every thread of this process at niceness `nice` at least; a thread already above it is
    left as it is (raising a priority needs privilege, lowering it never does). Returns the
    calling thread's niceness afterwards. Raises PermissionError where setpriority(2) itself is
    refused (a seccomp filter)."""
    for tid in threads():
        try:
            if os.getpriority(os.PRIO_PROCESS, tid) < nice:
                os.setpriority(os.PRIO_PROCESS, tid, nice)
        except ProcessLookupError:  # the thread ended meanwhile
            continue
    return os.getpriority(os.PRIO_PROCESS, 0)
