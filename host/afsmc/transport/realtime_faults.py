"""Link faults in a realtime SIL run (`afsmc sil --realtime --fault ...`): a wrapper of the
link, between the host's realtime loop (LinkController, realtime) and the wire.

In realtime the board runs on its own clock and the host paces itself to the wall clock, so
a fault is a matter of time, not of a step: `delay` is in milliseconds here (N, or N:JITTER,
the delay a uniform whole number of ms in N-JITTER..N+JITTER, never below 0), `loss`,
`burst_loss` and `duplicate` act on each sample the host sends and on each reply the board
sends, and `outage` windows (simulation time of the sample being sent) let nothing through
either way. Every decision draws from the same seeded streams as the lockstep injector
(afsmc.transport.faults.Channel), so the faults a run decides are the same for a seed; what
the board does with them depends on the wall clock (a reply delayed past the next period is
late, the host then uses the latest one it has: counted in `late_replies`), so u_sha256 is
not reproducible in realtime, faults or not. The kinds that need the lockstep's exact model
of the board (reorder, corrupt, bus_off, board_reset) are refused with the reason. The host
does not re-arm in realtime: a board that fails safe stays so (`faults.rearm` must be
"never"), which the run reports.
"""

from __future__ import annotations

import heapq
import time
from typing import Any

from afsmc.errors import UserError
from afsmc.faultspec import FaultConfig, LINK_KINDS
from afsmc.transport.base import BoardLink, Sample, StepReply
from afsmc.transport.faults import DIRS, Channel

REALTIME_KINDS = ("loss", "burst_loss", "delay", "duplicate", "outage")


def check_realtime(cfg: FaultConfig, name: str) -> None:
    """Refuses what the realtime injector does not do, naming the keys and the reason."""
    bad = [k for k in LINK_KINDS if k not in REALTIME_KINDS and getattr(cfg, k)]
    if bad:
        raise UserError(f"{name}: faults {', '.join(bad)} are injected in lockstep only (they "
                        f"need the injector's exact model of the board); in realtime: "
                        f"{', '.join(REALTIME_KINDS)}")
    if cfg.sensor_active:
        raise UserError(f"{name}: sensor faults need the sensor mode, which runs in lockstep only")
    if cfg.rearm_after_s is not None and "rearm" in cfg.given:
        raise UserError(f"{name}: faults.rearm: the host does not re-arm in realtime; "
                        f"set \"never\" or leave it out")


class RealtimeFaultyLink:
    """A BoardLink seen through the realtime faults: send_sample and recv_reply are faulted,
    everything else (configuration, commands, reports) passes untouched."""

    def __init__(self, link: BoardLink, cfg: FaultConfig) -> None:
        self.link = link
        self.cfg = cfg
        self.ch = {d: Channel(cfg, d) for d in DIRS}
        self._out: list[tuple[float, int, Sample]] = []      # (due, order, sample)
        self._in: list[tuple[float, int, StepReply]] = []    # (due, order, reply)
        self._order = 0
        self._t_s = 0.0
        self.delay_ms: dict[str, list[int]] = {d: [] for d in DIRS}
        self.sent = 0
        self.replies_seen = 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.link, name)

    def _cut(self) -> bool:
        return any(w.holds(self._t_s) for w in self.cfg.outage)

    def _push(self, q: list, due: float, item: Any) -> None:
        self._order += 1
        heapq.heappush(q, (due, self._order, item))

    def _flush(self) -> None:
        now = time.perf_counter()
        while self._out and self._out[0][0] <= now:
            self.link.send_sample(heapq.heappop(self._out)[2])
            self.sent += 1

    def _fate(self, d: str, q: list, item: Any) -> None:
        ch = self.ch[d]
        if self._cut():
            ch.count["outage"] += 1
            return
        lost, _ = ch.part_fate(1)      # no corrupt in realtime: no bits to flip
        if lost:
            return
        delay, _reo, dup = ch.unit_fate()
        self.delay_ms[d].append(delay)
        due = time.perf_counter() + delay * 1e-3
        self._push(q, due, item)
        if dup:
            self._push(q, due, item)

    def send_sample(self, sample: Sample) -> None:
        self._t_s = sample.time_us / 1e6
        self._fate("to_board", self._out, sample)
        self._flush()

    def recv_reply(self, timeout_s: float) -> StepReply | None:
        deadline = time.perf_counter() + timeout_s
        while True:
            self._flush()
            now = time.perf_counter()
            if self._in and self._in[0][0] <= now:
                return heapq.heappop(self._in)[2]
            if now >= deadline:
                return None
            nxt = min([deadline] + [q[0][0] for q in (self._out, self._in) if q])
            r = self.link.recv_reply(max(nxt - now, 1e-4))
            if r is not None:
                self.replies_seen += 1
                self._fate("from_board", self._in, r)

    def injected(self) -> dict[str, dict[str, int]]:
        out: dict[str, dict[str, int]] = {}
        for kind in REALTIME_KINDS:
            row = {d: self.ch[d].count[kind] for d in DIRS}
            if any(row.values()) or getattr(self.cfg, kind):
                out[kind] = row
        return out

    def delay_stats(self) -> dict[str, dict[str, float]]:
        return {d: {"mean_ms": (sum(v) / len(v)) if v else 0.0, "max_ms": max(v) if v else 0,
                    "units": len(v)} for d, v in self.delay_ms.items()}
