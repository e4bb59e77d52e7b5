"""The loop room: fixed-rate streaming, safety states, control socket, sd_notify."""

from robotd.daemon.loop import Daemon

__all__ = ["Daemon"]
