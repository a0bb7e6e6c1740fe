"""compute_metrics' figures (afsmc.metrics) accumulated chunk by chunk over a batch of runs:
a whole trace of 1000 runs would take gigabytes. The sums are in another order than
np.mean's, so they agree with the single run's to rounding (1e-15 relative), not bit for bit."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class StreamedMetrics:
    """compute_metrics' figures, one chunk of (steps, runs) at a time."""

    n: int
    duration_s: float
    thr_e: np.ndarray
    thr_edot: np.ndarray
    sq_err: np.ndarray = field(init=False)
    max_err: np.ndarray = field(init=False)
    max_late: np.ndarray = field(init=False)
    sq_u: np.ndarray = field(init=False)
    max_u: np.ndarray = field(init=False)
    tv_u: np.ndarray = field(init=False)
    sq_dh: np.ndarray = field(init=False)
    sq_d: np.ndarray = field(init=False)
    n_late: int = 0
    entry: np.ndarray = field(init=False)
    exits: np.ndarray = field(init=False)
    last_u: np.ndarray | None = None
    steps: int = 0

    def __post_init__(self) -> None:
        z = lambda: np.zeros(self.n)  # noqa: E731
        self.sq_err, self.max_err, self.max_late = z(), z(), z()
        self.sq_u, self.max_u, self.tv_u, self.sq_dh, self.sq_d = z(), z(), z(), z(), z()
        self.entry = np.full(self.n, -1, dtype=np.int64)
        self.exits = np.zeros(self.n, dtype=np.int64)

    def add(self, k0: int, t: np.ndarray, err: np.ndarray, edot: np.ndarray, u: np.ndarray,
            dhat: np.ndarray, d: np.ndarray) -> None:
        ae = np.abs(err)
        self.sq_err += np.square(err).sum(axis=0)
        self.max_err = np.maximum(self.max_err, ae.max(axis=0))
        late = t >= 0.5 * self.duration_s
        if late.any():
            self.max_late = np.maximum(self.max_late, ae[late].max(axis=0))
            self.sq_dh += np.square((dhat - d)[late]).sum(axis=0)
            self.sq_d += np.square(d[late]).sum(axis=0)
            self.n_late += int(np.count_nonzero(late))
        self.sq_u += np.square(u).sum(axis=0)
        self.max_u = np.maximum(self.max_u, np.abs(u).max(axis=0))
        du = np.abs(np.diff(u, axis=0)).sum(axis=0)
        if self.last_u is not None:
            du += np.abs(u[0] - self.last_u)
        self.tv_u += du
        self.last_u = u[-1].copy()
        inside = (ae <= self.thr_e) & (np.abs(edot) <= self.thr_edot)
        rows = np.arange(t.size)[:, None]
        new = (self.entry < 0) & inside.any(axis=0)
        first = np.argmax(inside, axis=0)
        self.entry = np.where(new, k0 + first, self.entry)
        start = np.where(self.entry >= 0, self.entry - k0, t.size)   # rows from entry on
        self.exits += np.count_nonzero(~inside & (rows >= start), axis=0)
        self.steps += t.size

    def metrics(self, i: int, control_dt_s: float) -> dict[str, Any]:
        n = self.steps
        rms = lambda x, m: float(math.sqrt(x / m)) if m else 0.0  # noqa: E731
        entered = bool(self.entry[i] >= 0)
        return {
            "control_steps": n,
            "rms_error_m": rms(self.sq_err[i], n),
            "max_error_m": float(self.max_err[i]),
            "max_error_late_m": float(self.max_late[i]),
            "rms_u_N": rms(self.sq_u[i], n),
            "max_abs_u_N": float(self.max_u[i]),
            "u_total_variation_N_per_s": float(self.tv_u[i] / self.duration_s),
            "rms_dhat_error_N": rms(self.sq_dh[i], self.n_late),
            "rms_d_N": rms(self.sq_d[i], self.n_late),
            "remark1_entered": entered,
            "remark1_entry_s": float(self.entry[i] * control_dt_s) if entered else None,
            "remark1_exits": int(self.exits[i]) if entered else 0,
        }
