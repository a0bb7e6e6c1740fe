"""Logging for the package: modules log through `logging.getLogger(__name__)`; a command
line (afsmc, python -m afsmc.vm) calls setup() once, which sends the package's records to
stderr as "<prog>: message" lines. AFSMC_LOG sets the level (debug, info, warning, error;
default info). A program that imports the package and calls no setup() gets only warnings
and errors, through Python's last-resort handler."""

from __future__ import annotations

import logging
import os
import sys

ENV_VAR = "AFSMC_LOG"
_HANDLER_NAME = "afsmc-stderr"


class _Stderr(logging.StreamHandler):
    """Writes to sys.stderr as it is at each record (a test's capture, a reconfigured
    stream), not as it was at setup."""

    def __init__(self) -> None:
        super().__init__(sys.stderr)

    @property  # type: ignore[override]
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, _value) -> None:
        pass


def setup(prog: str = "afsmc") -> None:
    """Idempotent: a second call only updates the prefix and the level."""
    level_name = os.environ.get(ENV_VAR, "info").upper()
    level = logging.getLevelName(level_name)
    if not isinstance(level, int):
        level = logging.INFO
    root = logging.getLogger("afsmc")
    root.setLevel(level)
    root.propagate = False
    handler = next((h for h in root.handlers if h.get_name() == _HANDLER_NAME), None)
    if handler is None:
        handler = _Stderr()
        handler.set_name(_HANDLER_NAME)
        root.addHandler(handler)
    handler.setFormatter(logging.Formatter(f"{prog}: %(message)s"))
