"""Journald-friendly logging: `<N>` priority prefixes under systemd, plain levels on a terminal."""

from __future__ import annotations

import logging
import os
import sys

_PRIORITY = {logging.DEBUG: 7, logging.INFO: 6, logging.WARNING: 4, logging.ERROR: 3,
             logging.CRITICAL: 2}


class _Formatter(logging.Formatter):
    def __init__(self, journal: bool):
        super().__init__()
        self.journal = journal

    def format(self, record: logging.LogRecord) -> str:
        msg = record.getMessage()
        prio = _PRIORITY.get(record.levelno, 6)
        out = f"<{prio}>{msg}" if self.journal else f"{record.levelname.lower():7s} {msg}"
        if record.exc_info:  # an internal error keeps its traceback, each line at its priority
            trace = self.formatException(record.exc_info).splitlines()
            out += "".join(f"\n<{prio}>{line}" if self.journal else f"\n{line}" for line in trace)
        return out


def setup(level: int = logging.INFO) -> None:
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_Formatter(journal="JOURNAL_STREAM" in os.environ))
    root = logging.getLogger("robotd")
    root.handlers[:] = [handler]
    root.setLevel(level)
    root.propagate = False
