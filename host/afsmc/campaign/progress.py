"""Progress of a campaign on stderr: a bar on a terminal, else a line at least every 10 % or
every 10 s (as afsmc.sim.Progress), with runs done, wall time, the aggregate real-time factor
and the time left."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class CampaignProgress:
    def __init__(self, label: str, total_runs: int, enabled: bool = True,
                 stream: TextIO | None = None, tty: bool | None = None,
                 every_s: float = 10.0) -> None:
        self.label = label
        self.total = max(1, total_runs)
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)()) if tty is None else tty
        self.every_s = every_s
        self._t0 = time.perf_counter()
        self._last = self._t0
        self._next_pct = 10
        self._done = False

    def text(self, done: int, failed: int, sim_s: float, wall: float) -> str:
        rtf = sim_s / wall if wall > 0 else 0.0
        pct = 100 * done // self.total
        left = (self.total - done) * wall / done if done else float("nan")
        eta = f", ~{left:.0f} s left" if 0 < done < self.total else ""
        return (f"{self.label}: {done}/{self.total} runs ({pct:3d} %), {failed} failed, wall "
                f"{wall:.1f} s, {rtf:.3g}x real time{eta}")

    def update(self, done: int, failed: int, sim_s: float) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        wall = now - self._t0
        pct = 100 * done // self.total
        if self.tty:
            if self._done and done >= self.total:
                return
            self._done = done >= self.total
            bar = "#" * (pct // 4)
            self.stream.write(f"\r[{bar:<25}] {self.text(done, failed, sim_s, wall)}\x1b[K")
            if done >= self.total:
                self.stream.write("\n")
            self.stream.flush()
            return
        if self._done:
            return
        if pct >= self._next_pct or now - self._last >= self.every_s or done >= self.total:
            self._done = done >= self.total
            while self._next_pct <= pct:
                self._next_pct += 10
            self._last = now
            self.stream.write(f"afsmc: {self.text(done, failed, sim_s, wall)}\n")
            self.stream.flush()
