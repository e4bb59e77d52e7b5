"""Every size limit robotd enforces on what a file, a client or a command gives it, in one place.

Leaf module: imports nothing of robotd. The README's "Limits" table is generated from LIMITS
(`robotd limits`), and every loader, the control socket and the daemon read their bounds here.
Each limit says what it bounds and why the figure is what it is: far beyond any real robot or
choreography, small enough that the worst file or client costs bounded time and memory.
"""

from __future__ import annotations

from dataclasses import dataclass, fields


@dataclass(frozen=True)
class Limits:
    # --- files (configs, choreographies, URDF) -------------------------------------------------
    yaml_bytes: int = 4 * 1024 * 1024  # a YAML file (config or choreography)
    yaml_nodes: int = 200_000  # YAML nodes after aliases are expanded (alias bombs)
    yaml_depth: int = 64  # nesting depth of YAML collections
    urdf_bytes: int = 32 * 1024 * 1024  # a URDF file
    urdf_links: int = 1_000  # links in a URDF or an inline tree
    number_digits: int = 100  # digits in one integer literal
    # --- choreography --------------------------------------------------------------------------
    keyframes_per_track: int = 10_000
    keyframes_total: int = 50_000
    tracks: int = 64
    contact_events: int = 1_000
    choreography_seconds: float = 3_600.0  # a keyframe's, an event's or the hold's time
    # --- control socket ------------------------------------------------------------------------
    request_bytes: int = 64 * 1024  # one request line
    json_depth: int = 16  # nesting depth of one request
    connections: int = 32  # open client connections at once
    idle_seconds: float = 300.0  # a connection that sends nothing for this long is closed
    partial_line_seconds: float = 5.0  # an unfinished request line older than this is dropped
    requests_per_second: float = 200.0  # per connection (more are read later, never dropped)
    reply_backlog_bytes: int = 1024 * 1024  # replies a client has not read: above, it is closed
    command_queue: int = 64  # commands waiting for the loop (more: "busy")
    commands_per_tick: int = 8  # commands the loop applies in one tick
    # --- recordings ----------------------------------------------------------------------------
    recording_seconds: float = 3_600.0  # one recording; longer ones stop by themselves
    recording_chunk_ticks: int = 1_000  # ticks held in memory before a chunk goes to disk


LIMITS = Limits()


def reference() -> list[tuple[str, str]]:
    """(name, value) rows for the README."""
    return [(f.name, repr(getattr(LIMITS, f.name))) for f in fields(Limits)]
