"""The batch engine: N closed loops side by side, one numpy RK4 over arrays of runs.

Run i of a batch is, operation for operation, the single run of afsmc.sim.run_closed_loop
with the same scenario: the same float64 operations in the same order (plant: Eq. 16 and
the RK4 of afsmc.plant; float reference: afsmc.reference; disturbance: afsmc.disturbance;
the firmware's inputs: afsmc.firmware.convert.quantise), only on arrays. So the fixed-point
run's thrust words are bit-identical to the single run's (same u_sha256), and the float run
agrees to rounding of the metrics' sums (their order is not np.mean's). That holds as long as
numpy's sin/cos give libm's results bit for bit, as they do here (numpy 2.x calls libm for
float64); tests/test_campaign_batch.py checks batch = single on random scenarios.

What is vectorised: the state mode (the paper's loop), laws afsmc and smc, sat smoothing,
disturbances made of sine, step and constant components, per-run plant, controller, initial
state and disturbance values; a batch shares the sim rates, duration, reference and the
kinds of its disturbance components (`signature`). Anything else (sensor mode, the PID law,
tanh smoothing, filtered noise) is not: `supports` says why, and the campaign runs it with
the single-run loop instead, so nothing silently differs.

The metrics are those of afsmc.metrics.compute_metrics, accumulated chunk by chunk (a full
trace of 1000 runs would take gigabytes)."""

from __future__ import annotations

import ctypes
import hashlib
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from afsmc.metrics import law_of
from afsmc.scenario import (
    MAX_LENGTH_M,
    MAX_SPEED_M_S,
    ConstantDisturbance,
    Scenario,
    SineDisturbance,
    StepDisturbance,
    reference_at,
)

CHUNK_STEPS = 500          # control steps per metrics chunk: (500, N) buffers of float64
UM = 1e6                   # afsmc.firmware.convert.UM
INT32_MIN = float(-(1 << 31))
INT32_MAX = float((1 << 31) - 1)
IMPLS = ("float", "fixed")


@dataclass
class RunResult:
    """One closed loop's outcome: metrics (compute_metrics' keys), or the error that ended
    it (then metrics holds only what identifies the run)."""

    metrics: dict[str, Any]
    error: str | None = None


def supports(scenario: Scenario, impl: str) -> str | None:
    """None if the batch engine runs this scenario with `impl`, else why not."""
    if impl not in IMPLS:
        return f"controller {impl!r} is not one of {', '.join(IMPLS)}"
    if scenario.sensor_mode:
        return "sensor mode is not vectorised"
    if law_of(scenario) == "pid":
        return "the PID law is not vectorised"
    if scenario.controller.smoothing != "sat":
        return "tanh smoothing is not vectorised"
    for c in scenario.disturbance:
        if not isinstance(c, (SineDisturbance, StepDisturbance, ConstantDisturbance)):
            return f"a {c.kind} disturbance is not vectorised"
    return None


def signature(scenario: Scenario) -> tuple:
    """Runs with equal signatures can share a batch: same time grid, same reference, the same
    kinds of disturbance components in the same order (their values may differ)."""
    s = scenario.sim
    return ((s.duration_s, s.plant_rate_hz, s.control_rate_hz), scenario.reference,
            tuple(type(c).__name__ for c in scenario.disturbance))


def _effective(scenario: Scenario) -> Scenario:
    """The controller that runs: law smc is the AFSMC with gamma = 0 (commands.common)."""
    if scenario.controller.law == "smc":
        return scenario.with_controller(gamma=0.0)
    return scenario


class _DisturbanceBatch:
    """d(t) of every run at a vector of times: afsmc.disturbance.Disturbance's sum, in its
    order (constants, sines, steps), on arrays."""

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        comps = [s.disturbance for s in scenarios]
        self.constant = np.array([sum(c.value_N for c in cs if isinstance(c, ConstantDisturbance))
                                  for cs in comps], dtype=float)
        sines = [[c for c in cs if isinstance(c, SineDisturbance)] for cs in comps]
        steps = [[c for c in cs if isinstance(c, StepDisturbance)] for cs in comps]
        self.sines = [(np.array([r[j].amplitude_N for r in sines]),
                       np.array([2.0 * math.pi * r[j].frequency_hz for r in sines]),
                       np.array([r[j].phase_rad for r in sines])) for j in range(len(sines[0]))]
        self.steps = [(np.array([r[j].time_s for r in steps]),
                       np.array([r[j].amplitude_N for r in steps])) for j in range(len(steps[0]))]

    def at(self, t: np.ndarray) -> np.ndarray:
        """(len(t), N): d of run i at t[k]."""
        tt = t[:, None]
        d = np.broadcast_to(self.constant, (t.size, self.constant.size)).copy()
        for amp, w, ph in self.sines:
            d += amp * np.sin(w * tt + ph)
        for t0, amp in self.steps:
            d += np.where(tt >= t0, amp, 0.0)
        return d


class _FloatBatch:
    """afsmc.reference.FloatController on arrays: each run its own parameters."""

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        ps = [s.controller for s in scenarios]
        arr = lambda f: np.array([f(p) for p in ps], dtype=float)  # noqa: E731
        self.lam = arr(lambda p: p.lambda_)
        self.k0 = arr(lambda p: p.mass_hat_kg * p.mu * p.eta)
        self.drag_bound = arr(lambda p: p.drag_bound)
        self.delta = arr(lambda p: p.delta_N)
        self.m_mu1 = arr(lambda p: p.mass_hat_kg * (p.mu - 1.0))
        self.drag_hat = arr(lambda p: p.drag_hat)
        self.m_hat = arr(lambda p: p.mass_hat_kg)
        self.phi = arr(lambda p: p.phi)
        self.gamma = arr(lambda p: p.gamma)
        self.dt = scenarios[0].sim.control_dt_s
        self.centers = np.array([p.centers for p in ps], dtype=float)
        n, m = self.centers.shape
        # the usual campaign shares one set of centres: one searchsorted instead of an
        # (N, sets) comparison
        self.shared = bool((self.centers == self.centers[0]).all())
        self.c1 = self.centers[0].copy()
        self.D = np.zeros((n, m))
        self.Dflat = self.D.reshape(-1)          # a view: D^ of run i, set r at i * m + r
        self.base = np.arange(n) * m
        self.rows = np.arange(n)
        self.last = m - 1

    def step(self, z: np.ndarray, v: np.ndarray, zd: float, zd_dot: float,
             zd_ddot: float) -> tuple[np.ndarray, np.ndarray]:
        e = z - zd
        e_dot = v - zd_dot
        s = e_dot + self.lam * e
        # memberships (reference.memberships): at most two sets, r and r + 1, are non-zero
        # and every other term of D^ . Psi and of the update is an exact zero
        if self.shared:
            c = self.c1
            r = np.searchsorted(c, s, side="right")        # the number of centres <= s
            r -= 1
            np.maximum(r, 0, out=r)
            np.minimum(r, self.last - 1, out=r)
            lo = c.take(r)
            hi = c.take(r + 1)
            left = s <= c[0]
            right = s >= c[self.last]
        else:
            c = self.centers
            r = np.count_nonzero(s[:, None] >= c, axis=1) - 1
            np.maximum(r, 0, out=r)
            np.minimum(r, self.last - 1, out=r)
            lo = c[self.rows, r]
            hi = c[self.rows, r + 1]
            left = s <= c[:, 0]
            right = s >= c[:, self.last]
        w_lo = (hi - s) / (hi - lo)
        w_hi = 1.0 - w_lo
        # the shoulders: (1, 0) left of the first centre, (0, 1) right of the last
        np.copyto(w_lo, 1.0, where=left)
        np.copyto(w_lo, 0.0, where=right)
        np.copyto(w_hi, 0.0, where=left)
        np.copyto(w_hi, 1.0, where=right)
        i_lo = self.base + r
        i_hi = i_lo + 1
        d_lo = self.Dflat.take(i_lo)
        d_hi = self.Dflat.take(i_hi)
        d_hat = d_lo * w_lo + d_hi * w_hi
        a_r = zd_ddot - self.lam * e_dot
        K = (self.k0 + self.drag_bound * v * v + self.delta + np.abs(d_hat)
             + self.m_mu1 * np.abs(a_r))
        # sat = max(-1, min(1, s / phi))
        sat = s / self.phi
        np.minimum(sat, 1.0, out=sat)
        np.maximum(sat, -1.0, out=sat)
        u = self.drag_hat * v * np.abs(v) + d_hat + self.m_hat * a_r - K * sat
        # gamma = 0 (SMC): g = 0 and D^ - 0 = D^ exactly, as the single run's skipped update
        g = self.gamma * s * self.dt
        self.Dflat.put(i_lo, d_lo - g * w_lo)
        self.Dflat.put(i_hi, d_hi - g * w_hi)
        return u, d_hat


class _FixedBatch:
    """N firmware controllers (build/host/libafsmc.so), one afsmc_step_n per control step."""

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        from afsmc.firmware import convert, lib
        from afsmc.firmware.controller import ConfigureError

        self._lib = lib.load()
        n = len(scenarios)
        self.n = n
        self.cfg = (lib.Config * n)()
        self.state = (lib.State * n)()
        self.refused: dict[int, str] = {}
        done: dict[tuple, int] = {}      # a sample's runs share their configuration
        for i, s in enumerate(scenarios):
            key = (s.controller, s.sim.control_rate_hz)
            if key in done:
                j = done[key]
                if j in self.refused:
                    self.refused[i] = self.refused[j]
                else:
                    ctypes.memmove(ctypes.byref(self.cfg[i]), ctypes.byref(self.cfg[j]),
                                   ctypes.sizeof(lib.Config))
                self._lib.afsmc_reset(ctypes.byref(self.state[i]))
                continue
            done[key] = i
            try:
                raw = convert.to_raw_params(s.controller, s.sim.control_rate_hz)
                p = lib.Params()
                for f, _ in lib.Params._fields_:
                    if f == "centres_q4":
                        for k, c in enumerate(raw.centres_q4):
                            p.centres_q4[k] = c
                    else:
                        setattr(p, f, getattr(raw, f))
                code = self._lib.afsmc_configure(ctypes.byref(self.cfg[i]), ctypes.byref(p))
                if code != 0:
                    raise ConfigureError(code)
            except convert.ConversionError as exc:
                # a refused configuration is that run's error; its slot keeps a zeroed config
                # copied from a good one below, so the batch call stays valid
                self.refused[i] = str(exc)
            self._lib.afsmc_reset(ctypes.byref(self.state[i]))
        good = next((i for i in range(n) if i not in self.refused), None)
        for i in self.refused:
            if good is not None:
                ctypes.memmove(ctypes.byref(self.cfg[i]), ctypes.byref(self.cfg[good]),
                               ctypes.sizeof(lib.Config))
        self.inp = np.zeros((n, 5), dtype=np.int32)
        self.out = np.zeros((n, 7), dtype=np.int32)
        self._args = (ctypes.addressof(self.cfg), ctypes.addressof(self.state),
                      self.inp.ctypes.data, self.out.ctypes.data, n)
        self._quant = convert.quantise

    @staticmethod
    def _words(x: np.ndarray, out: np.ndarray) -> None:
        """convert.quantise on an array, into the int32 column `out`: round half away from
        zero of x * 1e6, saturated to int32 (NaN only in a run that has diverged, whose words
        no longer matter)."""
        y = x * UM
        r = np.abs(y)
        r += 0.5
        np.floor(r, out=r)
        np.copysign(r, y, out=r)
        np.minimum(r, INT32_MAX, out=r)
        np.maximum(r, INT32_MIN, out=r)
        out[...] = r

    def reference_words(self, refs: Sequence[tuple[float, float, float]]) -> np.ndarray:
        """The z_d, z_d', z_d'' words of each step of a chunk (the same for every run)."""
        q = self._quant
        return np.array([(q(a, UM), q(b, UM), q(c, UM)) for a, b, c in refs], dtype=np.int32)

    def step(self, z: np.ndarray, v: np.ndarray,
             ref_words: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        self._words(z, self.inp[:, 0])
        self._words(v, self.inp[:, 1])
        self.inp[:, 2:] = ref_words
        self._lib.afsmc_step_n(*self._args)
        raw = self.out[:, 0]
        return raw / UM, self.out[:, 2] / UM, raw


@dataclass
class _Accumulator:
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


class _Plant:
    """afsmc.plant.rk4_step of (z, v)' = (v, (u - c v|v| - d(t)) / m) for N runs at once: the
    same operations in the same order as HeavePlant (the z stages, which the derivative
    ignores, are left out), into preallocated buffers (numpy's per-call cost, not the
    arithmetic, dominates at these sizes)."""

    def __init__(self, mass: np.ndarray, drag: np.ndarray, z: np.ndarray, v: np.ndarray,
                 h: float) -> None:
        n = mass.size
        self.m, self.c, self.h = mass, drag, h
        self.X = np.array([z, v], dtype=float)          # [z; v]
        self.K = np.empty((4, 2, n))                     # [v_j; a_j] per RK4 stage
        self._k = [(self.K[j, 0], self.K[j, 1]) for j in range(4)]
        self._t1, self._t2, self._s = np.empty(n), np.empty(2 * n).reshape(2, n), np.empty((2, n))

    def _accel(self, v: np.ndarray, u: np.ndarray, d: np.ndarray, out: np.ndarray) -> None:
        # (u - c * v * abs(v) - d) / m, left to right
        np.abs(v, out=self._t1)
        np.multiply(self.c, v, out=out)
        out *= self._t1
        np.subtract(u, out, out=out)
        out -= d
        out /= self.m

    def step(self, u: np.ndarray, d0: np.ndarray, dm: np.ndarray, d1: np.ndarray) -> None:
        h = self.h
        hh = 0.5 * h
        v = self.X[1]
        (v1, a1), (v2, a2), (v3, a3), (v4, a4) = self._k
        np.copyto(v1, v)
        self._accel(v, u, d0, a1)
        for (vp, ap), (vj, aj), cj, dj in (((v1, a1), (v2, a2), hh, dm),
                                           ((v2, a2), (v3, a3), hh, dm),
                                           ((v3, a3), (v4, a4), h, d1)):
            np.multiply(cj, ap, out=vj)
            np.add(v, vj, out=vj)
            self._accel(vj, u, dj, aj)
        # X + h/6 * (K1 + 2 K2 + 2 K3 + K4), z and v rows at once
        K, s, t = self.K, self._s, self._t2
        np.multiply(2.0, K[1], out=s)
        np.add(K[0], s, out=s)
        np.multiply(2.0, K[2], out=t)
        s += t
        s += K[3]
        s *= h / 6.0
        self.X += s


def run_batch(scenarios: Sequence[Scenario], impl: str | Sequence[str],
              on_chunk: Callable[[float], None] | None = None) -> list[RunResult]:
    """Runs every scenario (all of one signature, all supported) side by side, each with its
    controller (`impl`: one for all, or one per scenario: "float" or "fixed"), and returns
    the results in order. One plant for all; the float and the fixed controllers each step
    their runs as one array. `on_chunk(fraction_done)` is called after each chunk."""
    if not scenarios:
        return []
    impls = [impl] * len(scenarios) if isinstance(impl, str) else list(impl)
    sig = signature(scenarios[0])
    for s, im in zip(scenarios, impls):
        why = supports(s, im)
        if why is not None:
            raise ValueError(f"{s.source}: {why}")
        if signature(s) != sig:
            raise ValueError("a batch needs one time grid, reference and disturbance layout")
    # float runs first, then fixed: each controller steps a contiguous slice (views, no copies)
    order = [i for i, im in enumerate(impls) if im == "float"] + \
            [i for i, im in enumerate(impls) if im == "fixed"]
    ordered = [scenarios[i] for i in order]
    nf = sum(1 for im in impls if im == "float")
    res = _run_ordered(ordered, nf, on_chunk)
    out: list[RunResult | None] = [None] * len(scenarios)
    for pos, i in enumerate(order):
        out[i] = res[pos]
    return [r for r in out if r is not None]


def _run_ordered(scenarios: Sequence[Scenario], nf: int,
                 on_chunk: Callable[[float], None] | None) -> list[RunResult]:
    runs = [_effective(s) for s in scenarios]
    n = len(runs)
    sim = runs[0].sim
    h = sim.plant_dt_s
    sub = sim.substeps
    steps = sim.control_steps
    fl = _FloatBatch(runs[:nf]) if nf else None
    fx = _FixedBatch(runs[nf:]) if nf < n else None
    # one d(t) per distinct disturbance (a sample's controllers share theirs): sin is the
    # costliest call of the loop
    keys: dict[tuple, int] = {}
    col = np.array([keys.setdefault(tuple(s.disturbance), len(keys)) for s in runs])
    first = {k: i for i, k in reversed(list(enumerate(col.tolist())))}
    dist = _DisturbanceBatch([runs[first[k]] for k in range(len(keys))])
    plant = _Plant(np.array([s.plant.mass_kg for s in runs]),
                   np.array([s.plant.drag_coeff for s in runs]),
                   np.array([s.initial.depth_m for s in runs]),
                   np.array([s.initial.velocity_m_s for s in runs]), h)
    X = plant.X
    acc = _Accumulator(n, sim.duration_s,
                       np.array([s.controller.phi / s.controller.lambda_ for s in scenarios]),
                       np.array([2.0 * s.controller.phi for s in scenarios]))
    hashes = [hashlib.sha256() for _ in range(n - nf)]
    failed: dict[int, str] = {nf + i: e for i, e in (fx.refused.items() if fx else ())}
    alive = np.ones(n, dtype=bool)
    for i in failed:
        alive[i] = False
    t_start = time.perf_counter()
    ref = runs[0].reference
    plant_steps = 0
    u = np.empty(n)
    with np.errstate(all="ignore"):
        for k0 in range(0, steps, CHUNK_STEPS):
            rows = min(CHUNK_STEPS, steps - k0)
            tc = np.array([k * sim.control_dt_s for k in range(k0, k0 + rows)])
            # the plant's stage times, as HeavePlant computes them: t = steps h, t + h/2, t + h
            tp = np.array([(plant_steps + j) * h for j in range(rows * sub)])
            times = np.concatenate([tc, tp, tp + 0.5 * h, tp + h])
            uniq, inv = np.unique(times, return_inverse=True)
            d_u = dist.at(uniq)
            m = rows * sub
            # C-ordered (steps, runs): each step reads one contiguous row (a[:, idx] would
            # give a strided layout, several times slower to read row by row)
            dc = np.ascontiguousarray(d_u[inv[:rows]].take(col, axis=1))
            d0, dm, d1 = (np.ascontiguousarray(d_u[inv[rows + j * m: rows + (j + 1) * m]].take(col, axis=1))
                          for j in range(3))
            zbuf = np.empty((rows + 1, n))
            vbuf = np.empty((rows + 1, n))
            zbuf[0], vbuf[0] = X[0], X[1]
            ubuf = np.empty((rows, n))
            dhbuf = np.empty((rows, n))
            rawbuf = np.empty((rows, n - nf), dtype="<i4")
            refs = [reference_at(ref, float(t)) for t in tc]
            zf, vf, zx, vx = X[0, :nf], X[1, :nf], X[0, nf:], X[1, nf:]
            rw = fx.reference_words(refs) if fx is not None else None
            for j in range(rows):
                zd, zd_dot, zd_ddot = refs[j]
                if fl is not None:
                    u[:nf], dhbuf[j, :nf] = fl.step(zf, vf, zd, zd_dot, zd_ddot)
                if fx is not None:
                    u[nf:], dhbuf[j, nf:], rawbuf[j] = fx.step(zx, vx, rw[j])
                ubuf[j] = u
                for q in range(sub):
                    p = j * sub + q
                    plant.step(u, d0[p], dm[p], d1[p])
                zbuf[j + 1] = X[0]
                vbuf[j + 1] = X[1]
            plant_steps += rows * sub
            zd_c = np.array([r[0] for r in refs])[:, None]
            zdd_c = np.array([r[1] for r in refs])[:, None]
            err = zbuf[:rows] - zd_c
            edot = vbuf[:rows] - zdd_c
            # run_closed_loop's divergence check: after each control period's plant steps,
            # the new state against that step's z_d, and the thrust
            post_e = zbuf[1:] - zd_c
            post_v = vbuf[1:]
            ok = (np.isfinite(post_e) & np.isfinite(post_v) & np.isfinite(ubuf)
                  & (np.abs(post_v) <= MAX_SPEED_M_S) & (np.abs(post_e) <= MAX_LENGTH_M))
            bad = alive & ~ok.all(axis=0)
            for i in np.flatnonzero(bad):
                r = int(np.argmin(ok[:, i]))
                failed[int(i)] = (
                    f"{scenarios[i].source}: the plant diverged at t = {tc[r]:.3f} s "
                    f"(error {post_e[r, i]:.3g} m, z' = {post_v[r, i]:.3g} m/s, u = "
                    f"{ubuf[r, i]:.3g} N; bounds {MAX_LENGTH_M:g} m, {MAX_SPEED_M_S:g} m/s): "
                    f"check plant.mass_kg, the gains and the rates")
                alive[i] = False
            if bad.any():
                # a diverged run goes on from a harmless state; its rows are never reported
                X[:, ~alive] = 0.0
            acc.add(k0, tc, err, edot, ubuf, dhbuf, dc)
            if hashes:
                cols = np.ascontiguousarray(rawbuf.T)
                for i, hsh in enumerate(hashes):
                    hsh.update(cols[i].tobytes())
            if on_chunk is not None:
                on_chunk((k0 + rows) / steps)
    wall = time.perf_counter() - t_start
    out: list[RunResult] = []
    for i, s in enumerate(scenarios):
        impl = "float" if i < nf else "fixed"
        base = {"scenario": s.name, "controller": impl, "law": law_of(s),
                "gamma": s.controller.gamma, "duration_s": sim.duration_s,
                "batch_size": n, "batch_wall_s": wall}
        if i in failed:
            out.append(RunResult(base, failed[i]))
            continue
        m = dict(base)
        m.update(acc.metrics(i, sim.control_dt_s))
        if i >= nf:
            m["u_sha256"] = hashes[i - nf].hexdigest()
        out.append(RunResult(m))
    return out


def run_single(scenario: Scenario, impl: str) -> RunResult:
    """The single-run loop (afsmc.sim) for what the batch does not vectorise; any refusal or
    divergence is the run's error."""
    from afsmc.commands.common import make_controller
    from afsmc.errors import UserError
    from afsmc.metrics import compute_metrics
    from afsmc.sim import run_closed_loop

    base = {"scenario": scenario.name, "controller": impl, "law": law_of(scenario),
            "gamma": scenario.controller.gamma, "duration_s": scenario.sim.duration_s,
            "batch_size": 1}
    try:
        controller = make_controller(impl, scenario)
        try:
            with np.errstate(all="ignore"):
                trace = run_closed_loop(scenario, controller)
        finally:
            controller.close()
    except UserError as exc:
        return RunResult(base, " ".join(str(exc).split()))
    except (ArithmeticError, ValueError, RuntimeWarning) as exc:
        # a numerical failure of the run itself (the CLI's loop says "the run diverged")
        return RunResult(base, f"{scenario.source}: numerical failure "
                               f"({' '.join(str(exc).split())}): the run diverged")
    m = compute_metrics(trace, scenario, impl, "inprocess")
    for k in ("transport", "wall_s", "realtime_factor"):
        m.pop(k, None)
    m.update({"batch_size": 1, "batch_wall_s": trace.wall_s})
    return RunResult(m)


def run_many(jobs: Sequence[tuple[Scenario, str]],
             on_chunk: Callable[[float], None] | None = None) -> list[RunResult]:
    """Every (scenario, controller) job, results in order: the vectorised ones in one batch
    per signature, the others one by one with the single-run loop (supports() says which)."""
    results: list[RunResult | None] = [None] * len(jobs)
    groups: dict[tuple, list[int]] = {}
    for i, (s, impl) in enumerate(jobs):
        if supports(s, impl) is None:
            groups.setdefault(signature(s), []).append(i)
        else:
            results[i] = run_single(s, impl)
    for idx in groups.values():
        batch = run_batch([jobs[i][0] for i in idx], [jobs[i][1] for i in idx], on_chunk)
        for i, r in zip(idx, batch):
            results[i] = r
    return [r for r in results if r is not None]
